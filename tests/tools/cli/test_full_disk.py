"""A full disk (a size-limited tmpfs): one line naming the output and "no space left", exit 1,
no native crash, no temporary file left, the input unchanged."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from probe import digest, run

NO_SPACE = "no space left on device"


def assert_no_space(probe, output: Path, *, new: set[str] = frozenset()) -> None:
    probe.assert_clean_failure(1, new=new)  # (a segmentation fault is -11 or 139)
    (line,) = probe.lines
    assert line.startswith(f"Error: {output}: {NO_SPACE}"), line
    assert ".partial" not in line and not any(".partial" in p for p in probe.after)


def test_capture_simulate(mini, full_disk):
    disk = full_disk("2m")  # part-way through the first video
    subjects, before = mini / "subjects.h5", digest(mini / "subjects.h5")
    probe = run(["-q", "capture", "simulate", subjects, "-o", disk / "cap.h5"], disk)
    assert_no_space(probe, disk / "cap.h5")
    assert digest(subjects) == before


@pytest.mark.parametrize("size", ["100k", "400k"])
def test_curate(example, full_disk, size):
    disk, db = full_disk(size), example()
    before = digest(db)
    probe = run(["-q", "curate", "drop-video", db, "S01_anger", "-o", disk / "out.h5"], disk)
    assert_no_space(probe, disk / "out.h5")
    assert digest(db) == before


def test_curate_in_place_keeps_the_input(example, full_disk):
    disk = full_disk("1m")
    db = Path(shutil.copy(example(), disk / "db.h5"))
    before = digest(db)
    probe = run(["-q", "curate", "drop-video", db, "S01_anger", "--in-place"], disk)
    assert_no_space(probe, db)
    assert digest(db) == before


def test_merge(example, full_disk):
    disk, a, b = full_disk("500k"), example(), example(name="b.h5")
    probe = run(["-q", "curate", "merge", a, b, "-o", disk / "merged.h5"], disk)
    assert probe.code == 1 and len(probe.lines) == 1, probe.stderr  # same subjects: refused,
    assert "Traceback" not in probe.stderr and not probe.left_behind  # or no space: one line


def test_build_shards_in_two_workers(mini, full_disk):
    """No shard fits (they are written in the worker processes, where this crashed with a
    segmentation fault, leaving a partial shard): nothing kept, the shards folder removed."""
    disk, captures = full_disk("2m"), mini / "captures.h5"
    before = digest(captures)
    probe = run(["-q", "build", captures, "-o", disk / "db.h5", "--workers", "2"], disk)
    assert_no_space(probe, disk / "db.h5")
    assert probe.lines == [f"Error: {disk / 'db.h5'}: {NO_SPACE}"]
    assert not probe.left_behind and digest(captures) == before
