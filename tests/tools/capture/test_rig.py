"""Tests of the camera/projector rig: intrinsics, fields, default rig, calibration import."""

import json

import numpy as np
import pytest

from gem3d.tools.capture.calibration_import import load_calibration
from gem3d.tools.capture.rig import PinholeIntrinsics, Rig, default_rig

DISTORTED = PinholeIntrinsics(
    1600.0, 1590.0, 322.0, 236.0, 640, 480, k1=-0.25, k2=0.12, p1=1e-3, p2=-6e-4, k3=-0.02
)


def _grid(intr: PinholeIntrinsics, n: int = 15) -> np.ndarray:
    xs = np.linspace(-0.5, intr.width - 0.5, n)
    ys = np.linspace(-0.5, intr.height - 0.5, n)
    return np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)


def test_project_matches_opencv_model_by_hand():
    x, y = 0.1, -0.05
    r2 = x * x + y * y
    radial = 1 - 0.25 * r2 + 0.12 * r2**2 - 0.02 * r2**3
    xd = x * radial + 2 * 1e-3 * x * y + -6e-4 * (r2 + 2 * x * x)
    yd = y * radial + 1e-3 * (r2 + 2 * y * y) + 2 * -6e-4 * x * y
    px = DISTORTED.project(np.array([[x * 700, y * 700, 700.0]]))
    assert np.allclose(px, [[1600 * xd + 322, 1590 * yd + 236]], atol=1e-12)


def test_projection_undistortion_round_trip():
    pixels = _grid(DISTORTED)
    rays = DISTORTED.pixel_rays(pixels)
    assert rays.shape == (len(pixels), 3) and np.all(rays[:, 2] == 1)
    assert np.allclose(DISTORTED.project(rays * 650.0), pixels, atol=1e-8)
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-120, 120, 50), rng.uniform(-90, 90, 50), np.full(50, 700)])
    xy = DISTORTED.undistort_points(DISTORTED.project(pts))
    assert np.allclose(xy, pts[:, :2] / pts[:, 2:], atol=1e-12)


def test_project_behind_camera_is_nan():
    px = DISTORTED.project(np.array([[0.0, 0.0, -5.0], [0.0, 0.0, 0.0]]))
    assert np.all(np.isnan(px))


@pytest.mark.parametrize("parity", [0, 1])
def test_field_intrinsics_consistent_with_frame(parity):
    field = DISTORTED.field(parity)
    assert (field.width, field.height) == (640, 240)
    assert field.fy == DISTORTED.fy / 2 and field.fx == DISTORTED.fx
    assert np.array_equal(field.dist_coeffs, DISTORTED.dist_coeffs)
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(-100, 100, 40), rng.uniform(-80, 80, 40), np.full(40, 700)])
    frame_px, field_px = DISTORTED.project(pts), field.project(pts)
    assert np.allclose(frame_px[:, 0], field_px[:, 0])
    assert np.allclose(frame_px[:, 1], 2 * field_px[:, 1] + parity)  # frame row = 2 r + parity
    # field row r is frame row 2 r + parity: same ray
    rows = np.arange(240.0)
    field_rays = field.pixel_rays(np.column_stack([np.full(240, 100.0), rows]))
    frame_rays = DISTORTED.pixel_rays(np.column_stack([np.full(240, 100.0), 2 * rows + parity]))
    assert np.allclose(field_rays, frame_rays, atol=1e-12)
    with pytest.raises(ValueError):
        DISTORTED.field(2)


def test_default_rig_geometry():
    rig = default_rig()
    assert (rig.camera.width, rig.camera.height) == (640, 480)
    assert (rig.projector.width, rig.projector.height) == (1024, 768)
    assert np.allclose(rig.R @ rig.R.T, np.eye(3)) and np.isclose(np.linalg.det(rig.R), 1)
    baseline = np.linalg.norm(rig.t)
    assert 200 <= baseline <= 300 and rig.t[0] > 0
    # the projector's optical axis passes through the working point
    assert np.allclose(rig.project_to_projector(np.array([0.0, 0.0, 700.0])), [511.5, 383.5])
    # 25-35 stripes across a 150 mm face over the working range
    for z in (600.0, 700.0, 800.0):
        x = rig.project_to_projector(np.array([[-75.0, 0.0, z], [75.0, 0.0, z]]))[:, 0]
        n = (x[1] - x[0]) / rig.stripe_width_px
        assert 25 <= n <= 35, (z, n)
        # the face is lit by the window and seen by the camera
        assert 0 < x[0] and x[1] < rig.window_count * rig.stripe_width_px
        cam = rig.camera.project(np.array([[-75.0, -95.0, z], [75.0, 95.0, z]]))
        assert np.all(cam >= 0) and np.all(cam < [640, 480])
    n700 = np.diff(rig.project_to_projector(np.array([[-75.0, 0, 700], [75.0, 0, 700]]))[:, 0])
    assert n700[0] / rig.stripe_width_px == pytest.approx(28.41, abs=0.01)
    win = rig.window()
    assert win.count == 85 and rig.code().n_boundaries == 900
    assert rig.boundary_column(np.array(rig.window_start)) == pytest.approx(11.5)


def test_rig_rejects_non_rotation():
    rig = default_rig()
    with pytest.raises(ValueError, match="rotation"):
        Rig(rig.camera, rig.projector, 2 * np.eye(3), rig.t)
    with pytest.raises(ValueError, match="window"):
        Rig(rig.camera, rig.projector, rig.R, rig.t, window_start=880, window_count=85)
    with pytest.raises(ValueError, match="do not fit"):
        Rig(rig.camera, rig.projector, rig.R, rig.t, window_count=86)


def test_to_dict_from_dict_round_trip():
    rig = default_rig()
    rig.camera = DISTORTED
    data = rig.to_dict()
    for value in data.values():
        assert isinstance(value, np.ndarray | int | float)
    back = Rig.from_dict({k: np.asarray(v) for k, v in data.items()})
    assert back.camera == rig.camera and back.projector == rig.projector
    assert np.array_equal(back.R, rig.R) and np.array_equal(back.t, rig.t)
    assert back.to_dict().keys() == data.keys()
    assert (back.window_start, back.window_count, back.stripe_width_px) == (408, 85, 12.0)
    del data["R"]
    with pytest.raises(ValueError, match="'R'"):
        Rig.from_dict(data)


OPENCV_YAML = """%YAML:1.0
---
image_width: 640
image_height: 480
projector_width: 1024
projector_height: 768
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1.6012e+03, 0., 3.2105e+02, 0., 1.5987e+03,
       2.3841e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -1.2e-01, 5.0e-02, 1.0e-04, -2.0e-04, 0. ]
projector_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1790., 0., 512., 0., 1795., 700., 0., 0., 1. ]
projector_dist_coeffs: !!opencv-matrix
   rows: 5
   cols: 1
   dt: f
   data: [ 0.01, 0., 0., 0., 0. ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 9.4174191e-01, 0., -3.363364e-01, 0., 1., 0.,
       3.363364e-01, 0., 9.4174191e-01 ]
T: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 250., 0., 0. ]
window_start: 300
"""


def test_load_opencv_yaml(tmp_path):
    path = tmp_path / "calib.yml"
    path.write_text(OPENCV_YAML)
    rig = load_calibration(path)
    assert rig.camera.fx == pytest.approx(1601.2) and rig.camera.cy == pytest.approx(238.41)
    assert rig.camera.k1 == pytest.approx(-0.12) and rig.camera.p2 == pytest.approx(-2e-4)
    assert rig.projector.cy == 700 and rig.projector.k1 == pytest.approx(0.01)
    assert (rig.projector.width, rig.projector.height) == (1024, 768)
    assert np.allclose(rig.t, [250, 0, 0]) and rig.R[0, 2] == pytest.approx(-0.3363364)
    assert rig.window_start == 300 and rig.window_count == 85  # file value and default


def test_load_yaml_camera_to_projector_direction(tmp_path):
    path = tmp_path / "calib.yaml"
    path.write_text(OPENCV_YAML)
    a = load_calibration(path)
    b = load_calibration(path, transform="camera_to_projector")
    assert np.allclose(b.R, a.R.T) and np.allclose(b.t, -a.R.T @ a.t)


def test_load_json(tmp_path):
    rig = default_rig()
    data = {
        "K": rig.camera.matrix.tolist(),
        "dist_coeffs": [0.1, -0.01, 0.0, 0.0],  # 4 coefficients: k3 = 0
        "projector_matrix": {
            "type_id": "opencv-matrix",
            "rows": 3,
            "cols": 3,
            "dt": "d",
            "data": rig.projector.matrix.ravel().tolist(),
        },
        "R": rig.R.tolist(),
        "T": rig.t.tolist(),
        "stripe_width_px": 10,
    }
    path = tmp_path / "calib.json"
    path.write_text(json.dumps(data))
    loaded = load_calibration(path)
    assert loaded.camera.k1 == 0.1 and loaded.camera.k3 == 0.0
    assert loaded.projector == rig.projector
    assert np.allclose(loaded.R, rig.R) and np.allclose(loaded.t, rig.t)
    assert loaded.stripe_width_px == 10.0
    assert load_calibration(path, window_count=40).window_count == 40


@pytest.mark.parametrize("key", ["camera_matrix", "projector_matrix", "R", "T"])
def test_missing_key_is_named(tmp_path, key):
    rig = default_rig()
    data = {
        "camera_matrix": rig.camera.matrix.tolist(),
        "projector_matrix": rig.projector.matrix.tolist(),
        "R": rig.R.tolist(),
        "T": rig.t.tolist(),
    }
    del data[key]
    path = tmp_path / "calib.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=f"missing calibration key '{key}'"):
        load_calibration(path)


def test_bad_values_raise_value_error(tmp_path):
    path = tmp_path / "calib.yml"
    path.write_text(OPENCV_YAML.replace("rows: 3\n   cols: 1", "rows: 2\n   cols: 1"))
    with pytest.raises(ValueError, match="calib.yml"):
        load_calibration(path)
    path.write_text("camera_matrix: [1, 2\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        load_calibration(path)
    rig = default_rig()
    bad = {
        "K": rig.camera.matrix.tolist(),
        "D": [0, 0, 0, 0, 0, 0.3, 0, 0],  # rational model
        "projector_matrix": rig.projector.matrix.tolist(),
        "R": rig.R.tolist(),
        "T": rig.t.tolist(),
    }
    path = tmp_path / "calib.json"
    path.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match="5-coefficient"):
        load_calibration(path)
