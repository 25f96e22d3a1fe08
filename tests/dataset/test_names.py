"""The one id grammar (schema data) at every library entry point of a name, by hypothesis:
a name it refuses is one GemFileError naming the file and writes nothing; one it accepts
gives a valid file."""

import re
import shutil

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gem3d.dataset import GemFileError, curate, validate
from gem3d.dataset.schema import check_id, current_schema, shipped_schema

SETTINGS = settings(
    deadline=None, max_examples=12, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
#: anything a user might type as a name (file names can hold all but '/' and NUL)
NAMES = st.one_of(
    st.text(max_size=12),
    st.from_regex(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,8}", fullmatch=True),
    st.sampled_from(["", ".", "..", "a/b", "/abs", "S01\n", " S01", "S01 ", "ä", "a\0b", "-x"]),
)


def is_id(name: str) -> bool:
    return re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", name) is not None


def test_the_grammar_is_schema_data_for_every_shipped_version():
    assert current_schema().document["ids"]["pattern"] == current_schema().id_pattern
    for version in ("1.0.0", "1.1.0", "1.2.0"):  # older documents: the same rule, in code
        assert shipped_schema(version).id_pattern == current_schema().id_pattern


@settings(max_examples=300, deadline=None)
@given(name=NAMES)
def test_grammar(name):
    problem = current_schema().id_problem(name)
    assert (problem is None) == is_id(name), (name, problem)
    if problem is None:  # an id is a safe HDF5 member and file name
        assert "/" not in name and name not in (".", "..") and "\0" not in name
        assert check_id(name, "subject") == name
    else:
        with pytest.raises(ValueError, match="bad subject id"):
            check_id(name, "subject")


@SETTINGS
@given(name=NAMES)
def test_rename_subject(example, tmp_path_factory, name):
    src = example()
    out = tmp_path_factory.mktemp("rename") / "out.h5"
    before = src.read_bytes()
    if is_id(name) and name != "S02":
        curate.rename_subject(str(src), str(out), "S01", name)
        assert not [i for i in validate(out) if i.severity == "error"]
    else:
        with pytest.raises(GemFileError) as caught:
            curate.rename_subject(str(src), str(out), "S01", name)
        assert str(caught.value).startswith(f"{src}:/subjects")
        assert list(out.parent.iterdir()) == []
    assert src.read_bytes() == before
    shutil.rmtree(out.parent)


@SETTINGS
@given(name=NAMES, fold=NAMES)
def test_split_and_fold_names(example, tmp_path_factory, name, fold):
    src = example()
    out = tmp_path_factory.mktemp("split") / "out.h5"
    folds = {fold: (["S01"], ["S02"])}
    if is_id(name) and is_id(fold):
        curate.add_split(str(src), str(out), name, "holdout", folds)
        assert not [i for i in validate(out) if i.severity == "error"]
    else:
        with pytest.raises(GemFileError, match=r"bad (split|fold) id"):
            curate.add_split(str(src), str(out), name, "holdout", folds)
        assert list(out.parent.iterdir()) == []
    shutil.rmtree(out.parent)


def test_merge_refuses_a_file_with_a_bad_id(example, tmp_path):
    import h5py

    a, b = example(name="a.h5"), example(name="b.h5")
    with h5py.File(b, "r+") as f:
        f.move("subjects/S01", "subjects/bad name")
    with pytest.raises(GemFileError, match=r"b\.h5:/subjects/bad name: bad subject id"):
        curate.merge(str(a), str(b), str(tmp_path / "m.h5"))
    assert not (tmp_path / "m.h5").exists()


def test_a_cached_grammar_that_is_not_a_regular_expression_is_refused():
    """A version gem3d does not ship is read from its cache: a broken pattern there is an
    unreadable schema (one issue), not a crash."""
    from gem3d.dataset.schema import Schema

    doc = current_schema().document | {"ids": {"pattern": "(["}}
    with pytest.raises(ValueError, match="ids.pattern is not a regular expression"):
        Schema.from_document(doc)
