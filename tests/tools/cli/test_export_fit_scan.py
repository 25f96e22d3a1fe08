"""`gem3d export fit` of a scan without texture or camera (the real scan's `landmarks`-layout
build): the fit drawn from the default camera over the scan's range points, shaded."""

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image
from realscan import VIDEO, james_database

from gem3d.dataset import open_file
from gem3d.tools.capture.video_camera import DEFAULT_CAMERA, video_view
from gem3d.tools.cli.main import cli
from gem3d.tools.face.overlay import FEATURE_COLOUR, LANDMARK_COLOUR, MESH_COLOUR
from gem3d.tools.face.splat import splat_image


@pytest.fixture(scope="module")
def james_db(tmp_path_factory):
    return james_database(tmp_path_factory.mktemp("james"))


def _drawn(image: np.ndarray, colour) -> np.ndarray:
    return np.abs(image.astype(int) - colour).sum(axis=2) < 60


def test_the_real_scans_fit_is_drawn_over_its_shaded_scan(james_db, tmp_path):
    out = tmp_path / "fit.png"
    result = CliRunner().invoke(
        cli, ["export", "fit", str(james_db), "--video", VIDEO, "--scale", "1", "-o", str(out)]
    )
    assert result.exit_code == 0, result.output
    assert "default camera" in result.stderr and "shaded scan" in result.stderr
    image = np.asarray(Image.open(out).convert("RGB"))
    assert image.shape[:2] == (DEFAULT_CAMERA.height, DEFAULT_CAMERA.width)
    assert image.any(axis=2).mean() > 0.3  # the head fills a good part of the view
    with open_file(james_db) as f:
        view = video_view(f, VIDEO)
        scan, _ = splat_image(view(f.video(VIDEO).range(0)["points"]), view.camera)
        coarse = view(f.video(VIDEO)["coarse"][0].astype(np.float64))
        index = np.asarray(f["model/feature_points/coarse_index"])
    on_scan = scan.any(axis=2)
    x, y = np.round(view.camera.project(coarse[index])).astype(int).T
    inside = (0 <= x) & (x < DEFAULT_CAMERA.width) & (0 <= y) & (y < DEFAULT_CAMERA.height)
    assert inside.all() and on_scan[y, x].all()  # every feature vertex falls on the scan
    mesh = _drawn(image, MESH_COLOUR)
    assert 0.02 < mesh.mean() < 0.5 and on_scan[mesh].mean() > 0.98  # the fit lies on it
    assert _drawn(image, FEATURE_COLOUR).any() and _drawn(image, LANDMARK_COLOUR).any()
    grey = image[on_scan & ~mesh]
    assert grey.std() > 10  # shaded, not flat
