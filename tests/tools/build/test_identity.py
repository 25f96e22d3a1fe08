"""The build record a resume is checked against (`gem3d.tools.build.identity`)."""

from __future__ import annotations

import functools
from pathlib import Path

import pytest

from gem3d.dataset import GemFileError
from gem3d.tools.build.identity import (
    FILE,
    check_resume,
    folder_digest,
    read_record,
    record_of,
    registration_name,
    write_record,
)


def _record(source: str = "a.h5", source_id: str = "sha256:" + "a" * 64, **options):
    kwargs = dict(register=None, params=None, annotations=None, consensus=True) | options
    return record_of(source, source_id, **kwargs)


def test_a_record_round_trips_and_the_same_build_resumes(tmp_path):
    record = _record()
    write_record(tmp_path, record)
    assert read_record(tmp_path) == record
    check_resume(tmp_path, _record())  # nothing raised
    assert [p.name for p in tmp_path.iterdir()] == [FILE]  # no temporary file left


def test_shards_without_a_record_are_not_resumed(tmp_path):
    with pytest.raises(GemFileError, match="do not record the source") as err:
        check_resume(tmp_path, _record())
    assert "\n" not in str(err.value)
    (tmp_path / FILE).write_text("{not json")
    with pytest.raises(GemFileError, match="not a build record"):
        read_record(tmp_path)


def test_each_difference_is_one_line_naming_both(tmp_path):
    write_record(tmp_path, _record())
    cases = {
        "not of b.h5 (sha256:bbbbbbbbbbbb)": _record("b.h5", "sha256:" + "b" * 64),
        "a.h5 has changed since": _record(source_id="sha256:" + "c" * 64),
        "consensus on, not off": _record(consensus=False),
        "registration parameters defaults, not {'iterations': 3}": _record(
            params={"iterations": 3}
        ),
    }
    for expected, current in cases.items():
        with pytest.raises(GemFileError) as err:
            check_resume(tmp_path, current)
        assert expected in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_annotations_are_recorded_by_content(tmp_path):
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "S01_anger.json").write_text('{"frame": 0}')
    shards = tmp_path / "shards"
    shards.mkdir()
    write_record(shards, _record(annotations=notes))
    before = folder_digest(notes)
    (notes / "S01_anger.json").write_text('{"frame": 0, "source": "hand"}')
    assert folder_digest(notes) != before
    with pytest.raises(GemFileError, match=f"annotations {notes} \\(sha256:[0-9a-f]{{12}}\\), not"):
        check_resume(shards, _record(annotations=notes))


def _register(handle, video_id, params=None, *, fail=None):
    raise AssertionError("never called")


def test_a_registration_is_named_by_its_function():
    assert registration_name(None) == "default"
    name = registration_name(_register)
    assert name.endswith("._register") and registration_name(functools.partial(_register)) == name
    assert Path(__file__).stem in name
