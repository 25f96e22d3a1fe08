"""Rigid ICP onto a surface: closed-form cases on an analytic, non-symmetric surface."""

import numpy as np
import pytest
from analytic_bowl import Bowl, skin_on_bowl
from scipy.spatial.transform import Rotation

from gem3d.tools.register.surface_icp import surface_icp, surface_misfit


def _angle(a, b):
    return np.degrees(np.arccos(np.clip((np.trace(a @ b.T) - 1) / 2, -1, 1)))


@pytest.mark.parametrize("outliers", [0.0, 0.2])
def test_recovers_a_known_rigid_motion(outliers):
    rng = np.random.default_rng(3)
    bowl = Bowl()
    on_surface = skin_on_bowl(rng)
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
    far = skin_on_bowl(rng, 50) + [500.0, 0.0, 0.0]  # outside what the scanner saw
    R0 = Rotation.from_rotvec([0.0, 0.01, 0.0]).as_matrix()
    R, t = surface_icp(far, np.tile([0, 0, 1.0], (50, 1)), Bowl(), R0, np.ones(3))
    assert np.allclose(R, R0) and np.allclose(t, 1.0)


def test_misfit_is_the_median_plane_distance_over_the_share_matched():
    rng = np.random.default_rng(7)
    bowl = Bowl()
    skin = skin_on_bowl(rng)
    normals = bowl.normals(skin)
    assert surface_misfit(skin, normals, bowl, np.eye(3), np.zeros(3)) < 1e-6
    lifted = surface_misfit(skin, normals, bowl, np.eye(3), [0.0, 0.0, 2.0])
    assert lifted == pytest.approx(2.0, rel=0.05)  # along the normals, nearly z
    far = skin + [500.0, 0.0, 0.0]  # outside what the scanner saw
    assert surface_misfit(far, normals, bowl, np.eye(3), np.zeros(3)) == np.inf
