"""A full disk while writing with the library (no CLI): an OutputError naming the output, no
temporary left, and no segmentation fault, though HDF5 crashes closing a file whose write
failed (the process ends without HDF5's shutdown, with status 1)."""

from __future__ import annotations

import subprocess
import sys

import pytest
from probe import MountRefused, tmpfs

WRITE = """
import sys
import numpy as np
from gem3d.dataset.atomic import OutputError
from gem3d.dataset.writer import create

out = sys.argv[1]
try:
    with create(out, "database") as f:
        rng = np.random.default_rng(0)
        for i in range(40):  # big, incompressible: fills the disk
            f.write(f"/model/x{i}", rng.random((256, 256)).astype(np.float32))
except OutputError as exc:
    print(exc, exc.no_space)
"""


@pytest.mark.parametrize("size", ["64k", "1m"])
def test_full_disk_in_the_library(tmp_path, size):
    try:
        with tmpfs(tmp_path / "disk", size) as disk:
            done = subprocess.run(
                [sys.executable, "-c", WRITE, str(disk / "db.h5")],
                capture_output=True, text=True, timeout=120,
            )  # fmt: skip
            left = sorted(p.name for p in disk.iterdir())
    except MountRefused as exc:
        pytest.skip(f"mounting a tmpfs refused ({exc})")
    assert done.stdout == f"{disk / 'db.h5'}: no space left on device True\n", done.stderr
    assert done.returncode in (0, 1), done.returncode  # never -11 (SIGSEGV)
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr
    assert left == []
