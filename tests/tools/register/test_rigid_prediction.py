"""Predicting a lost feature point from the head's rigid motion in 3D."""

import numpy as np
from scipy.spatial.transform import Rotation

from gem3d.tools.capture.rig import PinholeIntrinsics
from gem3d.tools.register.rigid_prediction import rigid_predictor
from gem3d.tools.register.tracking import predict_from_neighbours

CAMERA = PinholeIntrinsics(fx=1000.0, fy=500.0, cx=320.0, cy=120.0, width=640, height=240)


class KnownPoints:
    """A surface that knows the 3D point behind each of some pixels."""

    def __init__(self, points: np.ndarray):
        self.points = points
        self.pixels = CAMERA.project(points)

    def point_at(self, pixels: np.ndarray) -> np.ndarray:
        d = np.linalg.norm(pixels[:, None] - self.pixels[None], axis=2)
        out = self.points[np.argmin(d, axis=1)].copy()
        out[d.min(axis=1) > 1e-6] = np.nan
        return out


def face_points(rng: np.random.Generator) -> np.ndarray:
    """20 points about a face's plane 600 mm away, the last one a nose tip 30 mm in front."""
    X = np.column_stack([rng.uniform(-50, 50, 20), rng.uniform(-60, 40, 20), np.full(20, 600.0)])
    X[-1] = [0.0, -20.0, 570.0]
    return X


def test_a_turned_head_puts_the_lost_nose_tip_where_it_went():
    rng = np.random.default_rng(0)
    X = face_points(rng)
    centre = np.array([0.0, 0.0, 680.0])  # the head turns about its neck
    R = Rotation.from_euler("y", 15, degrees=True).as_matrix()
    Y = (X - centre) @ R.T + centre
    before, after = KnownPoints(X), KnownPoints(Y)
    now = after.pixels.copy()
    now[-1] = np.nan  # the nose tip is lost in the second frame
    predict = rigid_predictor([before, after], CAMERA)
    guess = predict([before.pixels], now)
    np.testing.assert_allclose(guess[-1], after.pixels[-1], atol=1e-6)
    assert np.isnan(guess[:-1]).all()  # only lost points are predicted
    planar = predict_from_neighbours(before.pixels[:-1], now[:-1], before.pixels[-1], 4)
    assert np.linalg.norm(planar - after.pixels[-1]) > 10.0  # what the affine map gives


def test_no_geometry_or_too_few_points_tells_nothing():
    rng = np.random.default_rng(1)
    X = face_points(rng)
    surface = KnownPoints(X)
    now = surface.pixels.copy()
    now[-1] = np.nan
    assert np.isnan(rigid_predictor([surface, None], CAMERA)([surface.pixels], now)).all()
    few = np.full_like(now, np.nan)
    few[:4] = surface.pixels[:4]
    assert np.isnan(rigid_predictor([surface, surface], CAMERA)([surface.pixels], few)).all()
