"""Outputs that cannot be written name the output asked for (never the hidden temporary),
and outputs get the mode the umask gives."""

from __future__ import annotations

import os
import stat

import pytest
from probe import digest, run


def test_read_only_folder(example, full_disk):
    disk, db = full_disk("1m", "ro"), example()
    probe = run(["-q", "curate", "drop-video", db, "S01_anger", "-o", disk / "out.h5"], disk)
    probe.assert_clean_failure(1)
    assert probe.lines == [f"Error: {disk / 'out.h5'}: read-only file system"]


def test_folder_is_a_file(example, tmp_path):
    db = example()
    (tmp_path / "plain").write_text("a file")
    out = tmp_path / "plain" / "out.h5"
    probe = run(["-q", "curate", "drop-video", db, "S01_anger", "-o", out], tmp_path)
    probe.assert_clean_failure(1)
    assert probe.lines == [f"Error: {out}: a part of its folder is not a folder"]


@pytest.mark.parametrize("mask", [0o022, 0o027])
def test_outputs_get_the_umasks_mode(example, tmp_path, mask):
    db = example()
    before, out = os.umask(mask), tmp_path / "o.h5"  # the umask: inherited by the commands
    try:
        curated = run(["-q", "curate", "drop-video", db, "S01_anger", "-o", out], tmp_path)
        published = run(["-q", "publish", out, tmp_path / "pub"], tmp_path)
    finally:
        os.umask(before)
    assert curated.code == 0 and published.code == 0, curated.stderr + published.stderr
    assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~mask
    folder = tmp_path / "pub"
    assert stat.S_IMODE(folder.stat().st_mode) == 0o777 & ~mask
    for path in folder.rglob("*"):
        want = 0o777 if path.is_dir() else 0o666
        assert stat.S_IMODE(path.stat().st_mode) == want & ~mask, path
    assert digest(db) == digest(example(name="again.h5"))
