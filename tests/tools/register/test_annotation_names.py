"""Annotation files are named by a video or subject id of the schema's one grammar
(hypothesis-generated names): a bad name is one error naming the file, before it is parsed."""

import re
import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gem3d.dataset import GemFileError
from gem3d.tools.register.annotations import Annotations

STEMS = st.one_of(
    st.text(st.characters(blacklist_characters="/\0", blacklist_categories=("Cs",)), max_size=10),
    st.sampled_from(["a b", ".hidden", "S01 ", "-S01"]),
).filter(lambda n: n not in ("", ".", ".."))


@settings(max_examples=40, deadline=None)
@given(stem=STEMS, suffix=st.sampled_from([".json", ".obj", ".ply"]))
def test_an_annotation_file_is_named_by_an_id(stem, suffix):
    root = Path(tempfile.mkdtemp())
    try:
        file = root / f"{stem}{suffix}"
        file.write_text("not an annotation")
        with pytest.raises(GemFileError) as caught:
            Annotations.read(root)
        named_by_id = "an annotation file is named by an id" in str(caught.value)
        ok = re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", Path(file.name).stem) is not None
        assert named_by_id != ok, caught.value
        assert str(caught.value).startswith(str(file))
    finally:
        shutil.rmtree(root)
