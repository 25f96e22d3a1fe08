"""A non-editable wheel: only gem3d.* lands in site-packages, schemas included, validate works."""

import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    cmd = [
        sys.executable,
        "-m",
        "pip",
        "wheel",
        "--no-deps",
        "--no-build-isolation",
        "-q",
        "-w",
        str(out),
        str(ROOT),
    ]
    subprocess.run(cmd, check=True, capture_output=True, cwd=out)
    return next(out.glob("gem3d-*.whl"))


def test_wheel_holds_only_the_gem3d_namespace(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == {"gem3d"}
    assert "gem3d/schemas/gem3d-1.yaml" in names
    assert {"gem3d/dataset/validate.py", "gem3d/tools/cli/main.py", "gem3d/eval/cli.py"} <= set(
        names
    )


def test_installed_wheel_validates_a_file(wheel, example, tmp_path):
    target = tmp_path / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "-q",
            "--no-deps",
            "--target",
            str(target),
            str(wheel),
        ],
        check=True,
        capture_output=True,
    )
    # The wheel's copy first, then the dependencies; .pth files (the editable hook) are not
    # processed for PYTHONPATH entries, so nothing resolves to the source tree.
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(target), sysconfig.get_paths()["purelib"]])
    )
    code = (
        "import sys, gem3d.dataset as d; from gem3d.tools.cli.main import cli;"
        "assert d.__file__.startswith(sys.argv[1]), d.__file__;"
        "cli(['validate', sys.argv[2]])"
    )
    result = subprocess.run(
        [sys.executable, "-S", "-c", code, str(target), str(example())],
        env=env,
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    assert "valid (0 errors" in result.stderr
