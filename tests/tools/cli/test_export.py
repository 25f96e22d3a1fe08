"""`gem3d export fit`: a registered frame drawn over its texture, from captures and scans."""

import shutil

import h5py
import numpy as np
from click.testing import CliRunner
from PIL import Image

from gem3d.dataset import open_file
from gem3d.tools.cli.main import cli
from gem3d.tools.face.overlay import FEATURE_COLOUR, FIELD, MESH_COLOUR


def run(*args, code=0):
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code == code, result.output
    return result


def _drawn(path, colour) -> np.ndarray:
    """Where a PNG has pixels of `colour` (within a small tolerance), (H, W) bool."""
    image = np.asarray(Image.open(path).convert("RGB")).astype(int)
    return np.abs(image - colour).sum(axis=2) < 60


def test_fit_of_a_captured_frame(tiny_database, tmp_path):
    out = tmp_path / "fit.png"
    result = run("export", "fit", tiny_database, "--video", "S01_happiness", "--frame", "5",
                 "-o", out)  # fmt: skip
    with open_file(tiny_database) as f:
        texture = f.video("S01_happiness")["texture"][5]
    h, w = texture.shape[:2]
    assert Image.open(out).size == (2 * w, 4 * h)  # field rows doubled, then 2x
    assert "frame 5" in result.stderr
    mesh = _drawn(out, MESH_COLOUR)
    assert 0.005 < mesh.mean() < 0.5 and _drawn(out, FEATURE_COLOUR).any()
    grey = FIELD.enlarge(texture, 2).mean(axis=2)
    assert grey[mesh].mean() > 2 * grey[~mesh].mean()  # drawn on the face, not beside it
    dense = tmp_path / "dense.png"
    run("export", "fit", tiny_database, "--video", "S01_happiness", "--resolution", "dense",
        "--scale", "1", "-o", dense)  # fmt: skip
    assert Image.open(dense).size == (w, 2 * h)


def test_fit_of_a_scanned_frame(scan_builds, tmp_path):
    db = scan_builds("textured").output
    with open_file(db) as f:
        video = sorted(f.videos)[0]
        h, w = f.video(video)["texture"].shape[1:3]
    out = tmp_path / "scan.png"
    run("export", "fit", db, "--video", video, "--scale", "1", "-o", out)
    assert Image.open(out).size == (w, h)  # square pixels: rows not doubled
    assert _drawn(out, MESH_COLOUR).mean() > 0.005


def test_fit_bad_input_is_one_line(tiny_database, scan_builds, tiny_captures, tmp_path):
    out = tmp_path / "x.png"
    landmarks = tmp_path / "no_range.h5"  # a scan without texture, camera or range points
    shutil.copy(scan_builds("landmarks").output, landmarks)
    with h5py.File(landmarks, "a") as f:
        scanned = sorted(f["videos"])[0]
        del f[f"videos/{scanned}/range"]
    for args, text in [
        ((tiny_database, "--video", "S01_happiness", "--frame", "999"), "no frame 999"),
        ((tiny_database, "--video", "S09_anger"), "S09_anger"),
        ((landmarks, "--video", scanned), "nothing to draw on"),
        ((tiny_captures(3, ["S01_anger", "S01_happiness"]) / "captures.h5", "--video",
          "S01_anger"), "database"),
    ]:  # fmt: skip
        result = run("export", "fit", *args, "-o", out, code=1)
        lines = [line for line in result.stderr.strip().splitlines() if line]
        assert len(lines) == 1 and lines[0].startswith("Error: ") and text in lines[0], lines
    assert not out.exists()
