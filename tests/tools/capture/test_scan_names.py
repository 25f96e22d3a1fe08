"""Scan subject folders are named by the schema's one id grammar (hypothesis-generated names)."""

import re
import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gem3d.dataset import GemFileError
from gem3d.tools.capture.scans import ScanFolder

#: names a folder can have (all but '/' and NUL; at most 255 bytes)
FOLDER_NAMES = st.one_of(
    st.text(st.characters(blacklist_characters="/\0", blacklist_categories=("Cs",)), max_size=10),
    st.sampled_from(["a b", "S01\n", "-x", "S.01", "F001"]),
).filter(lambda n: n not in ("", ".", ".."))


@settings(max_examples=60, deadline=None)
@given(name=FOLDER_NAMES)
def test_a_subject_folder_name_must_be_an_id(name):
    root = Path(tempfile.mkdtemp())
    try:
        (root / name / "Angry").mkdir(parents=True)
        if name.startswith("."):  # hidden folders are not subjects
            with pytest.raises(GemFileError, match="not a scan layout"):
                ScanFolder(root)
        elif re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", name):
            assert ScanFolder(root).subjects == [name]
        else:
            with pytest.raises(GemFileError, match="a subject folder's name must be an id"):
                ScanFolder(root)
    finally:
        shutil.rmtree(root)
