"""Atomic outputs: the umask's mode, no temporary left on any failure, errors naming the
destination (never the hidden temporary)."""

from __future__ import annotations

import os
import pickle
import stat
from pathlib import Path

import h5py
import pytest

from gem3d.dataset import atomic
from gem3d.dataset.atomic import OutputError, atomic_dir, atomic_path
from gem3d.dataset.writer import create


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.fixture
def umask():
    """set(mask): this test's umask (the one before, restored after)."""
    before = os.umask(0o022)
    yield os.umask
    os.umask(before)


def hidden(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize("mask", [0o022, 0o002, 0o077, 0o027])
def test_outputs_get_the_umasks_mode(tmp_path, umask, mask):
    umask(mask)
    with atomic_path(tmp_path / "a.txt") as tmp:
        tmp.write_text("a")
    with atomic_dir(tmp_path / "folder") as tmp:
        (tmp / "x.txt").write_text("x")
    with create(tmp_path / "db.h5", "database") as out:
        out.require_splits()
    assert mode(tmp_path / "a.txt") == 0o666 & ~mask
    assert mode(tmp_path / "db.h5") == 0o666 & ~mask
    assert mode(tmp_path / "folder") == 0o777 & ~mask
    assert mode(tmp_path / "folder" / "x.txt") == 0o666 & ~mask


def test_a_replaced_file_keeps_its_mode(tmp_path, umask):
    umask(0o077)
    dst = tmp_path / "db.h5"
    dst.write_bytes(b"old")
    os.chmod(dst, 0o640)
    with create(dst, "database", overwrite=True) as out:
        out.require_splits()
    assert mode(dst) == 0o640


def test_a_failure_inside_leaves_nothing(tmp_path):
    with pytest.raises(ZeroDivisionError), atomic_path(tmp_path / "a.txt") as tmp:
        tmp.write_text("half")
        1 / 0  # noqa: B018
    with pytest.raises(KeyboardInterrupt), atomic_dir(tmp_path / "f") as tmp:
        (tmp / "x").write_text("half")
        raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt), create(tmp_path / "db.h5", "database") as out:
        out.require_splits()
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == [] and not atomic._LIVE


def test_an_exception_while_closing_still_removes_the_temporary(tmp_path, monkeypatch):
    """The abort path closed the file again, that raised, and the unlink was never reached."""
    out = create(tmp_path / "db.h5", "database")
    out.require_splits()

    def failing_close(self):
        raise OSError("close failed")

    monkeypatch.setattr(h5py.File, "close", failing_close)
    with pytest.raises(OSError, match="close failed"):
        out.close()
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == []
    out.h5.close()  # (kept open by the failed close; this process can close it)


def test_errors_name_the_destination_not_the_temporary(tmp_path):
    (tmp_path / "file").write_text("not a folder")
    dst = tmp_path / "file" / "db.h5"
    with pytest.raises(OutputError) as caught:
        create(dst, "database")
    assert str(caught.value) == f"{dst}: a part of its folder is not a folder"
    with pytest.raises(OutputError) as caught, atomic_path(tmp_path / "a.txt") as tmp:
        tmp.unlink()
        tmp.mkdir()
        tmp.open("w")  # IsADirectoryError, naming the temporary
    assert str(caught.value) == f"{tmp_path / 'a.txt'}: is a folder"
    assert list(tmp_path.iterdir()) == [tmp_path / "file"]


def test_error_reasons():
    err = atomic.output_error("out.h5", OSError(28, "No space left on device", "/x/.out.partial"))
    assert str(err) == "out.h5: no space left on device" and err.no_space
    hdf5 = RuntimeError("Can't decrement id ref count (file write failed: errno = 28, ...)")
    assert str(atomic.output_error("db.h5", hdf5)) == "db.h5: no space left on device"
    assert str(atomic.output_error("db.h5", PermissionError(13, "x"))) == (
        "db.h5: permission denied"
    )
    back = pickle.loads(pickle.dumps(err))  # sent back from worker processes
    assert isinstance(back, OutputError) and str(back) == str(err) and back.errno == 28
