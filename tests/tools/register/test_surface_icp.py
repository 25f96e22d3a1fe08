"""Rigid ICP onto a surface: closed-form cases on an analytic, non-symmetric surface."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gem3d.tools.register.surface_icp import surface_icp


class Bowl:
    """z = f(x, y), an asymmetric bowl 700 mm in front of the camera, matched along rays."""

    @staticmethod
    def height(x, y):
        return 700 + x**2 / 150 + y**2 / 300 + x * y / 500 + x**3 / 2e4

    def project_onto(self, points: np.ndarray) -> np.ndarray:
        d = points / points[:, 2:]  # the ray through each point, z = 1
        z = points[:, 2].copy()
        with np.errstate(over="ignore", invalid="ignore"):  # rays that miss the bowl
            for _ in range(50):  # fixed point z = f(z d_x, z d_y) along the ray
                z = self.height(z * d[:, 0], z * d[:, 1])
        out = z[:, None] * d
        out[np.hypot(out[:, 0], out[:, 1]) > 80] = np.nan  # the scanner saw this much
        return out

    def normals(self, points: np.ndarray) -> np.ndarray:
        x, y = points[:, 0], points[:, 1]
        fx = 2 * x / 150 + y / 500 + 3 * x**2 / 2e4
        fy = 2 * y / 300 + x / 500
        n = np.column_stack([-fx, -fy, np.ones_like(x)])
        return n / np.linalg.norm(n, axis=1, keepdims=True)


def _skin(rng, n=400):
    xy = rng.uniform(-50, 50, (n, 2))
    return np.column_stack([xy, Bowl.height(xy[:, 0], xy[:, 1])])


def _angle(a, b):
    return np.degrees(np.arccos(np.clip((np.trace(a @ b.T) - 1) / 2, -1, 1)))


@pytest.mark.parametrize("outliers", [0.0, 0.2])
def test_recovers_a_known_rigid_motion(outliers):
    rng = np.random.default_rng(3)
    bowl = Bowl()
    on_surface = _skin(rng)
    normals = bowl.normals(on_surface)
    R = Rotation.from_rotvec(np.radians(2.0) * np.array([0.3, -0.8, 0.5])).as_matrix()
    t = np.array([2.0, -3.0, 1.5])
    # the skin as it was before the head moved by (R, t)
    before, before_normals = (on_surface - t) @ R, normals @ R
    moved = rng.random(len(before)) < outliers  # expression: skin off the rigid surface
    before[moved] += 6.0 * before_normals[moved]
    R_fit, t_fit = surface_icp(before, before_normals, bowl, np.eye(3), np.zeros(3))
    assert _angle(R_fit, R) < 0.02
    assert np.linalg.norm(t_fit - t) < 0.05


def test_too_few_matches_leave_the_start_unchanged():
    rng = np.random.default_rng(4)
    far = _skin(rng, 50) + [500.0, 0.0, 0.0]  # outside what the scanner saw
    R0 = Rotation.from_rotvec([0.0, 0.01, 0.0]).as_matrix()
    R, t = surface_icp(far, np.tile([0, 0, 1.0], (50, 1)), Bowl(), R0, np.ones(3))
    assert np.allclose(R, R0) and np.allclose(t, 1.0)
