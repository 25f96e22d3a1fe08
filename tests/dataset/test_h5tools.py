"""Written files stay readable by the HDF5 1.10 command-line tools (Debian's hdf5-tools)."""

import shutil
import subprocess

import pytest

from gem3d.dataset.schema import current_schema

pytestmark = pytest.mark.skipif(shutil.which("h5ls") is None, reason="hdf5-tools not installed")


@pytest.mark.parametrize("kind", ["subjects", "captures", "database"])
def test_h5ls_and_h5dump_read_every_kind(example_dir, kind):
    path = example_dir / f"{kind}.h5"
    listing = subprocess.run(
        ["h5ls", "-r", str(path)], capture_output=True, text=True, check=True
    ).stdout
    assert (
        "/videos/S01_anger" in listing
        and f"/specifications/gem3d/{current_schema().version}" in listing
    )
    dump = subprocess.run(["h5dump", "-H", str(path)], capture_output=True, text=True)
    assert dump.returncode == 0 and "gem3d_kind" in dump.stdout
