"""Tests of the range surface's bias between stripes (gem3d.tools.register.stripe_bias)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.interpolate import LinearNDInterpolator

from gem3d.tools.capture.rig import default_rig
from gem3d.tools.face.topology import generic_model
from gem3d.tools.register.frame_fit import vertex_normals
from gem3d.tools.register.params import RegistrationParams
from gem3d.tools.register.range_surface import fit_range_surface
from gem3d.tools.register.sequence_fit import fit_reference, frame_fit
from gem3d.tools.register.stripe_bias import DebiasedSurface, stripe_bias
from gem3d.tools.synth import population

INTR = default_rig().camera_field(0)
COLUMNS = np.arange(150.0, 491.0, 11.0)  # stripes ~5 mm apart at 700 mm
ROWS = np.arange(20, 221) + 0.25
RIDGE_MM, RIDGE_WIDTH_MM = 8.0, 3.0  # a nose-like ridge along the stripes, narrower than them


def _ridge(x: np.ndarray) -> np.ndarray:
    """Depth (mm) of a face-like sheet at 700 mm with a vertical ridge at x = 5 mm."""
    return 700.0 - RIDGE_MM * np.exp(-(((x - 5.0) / RIDGE_WIDTH_MM) ** 2))


def _depth_on_rays(uv: np.ndarray) -> np.ndarray:
    """Z where rays (X / Z, Y / Z) meet the ridge sheet (fixed-point on Z = f(u Z))."""
    z = np.full(len(uv), 700.0)
    for _ in range(50):
        z = _ridge(uv[:, 0] * z)
    return z


def _capture():
    """Exact range points on vertical stripes of the ridge sheet, and its surface."""
    x, y = np.meshgrid(COLUMNS, ROWS)
    boundary = np.broadcast_to(np.arange(len(COLUMNS)), x.shape).ravel()
    pixels = np.stack([x.ravel(), y.ravel()], axis=1)
    uv = INTR.undistort_points(pixels)
    z = _depth_on_rays(uv)
    points = np.column_stack([uv, np.ones(len(uv))]) * z[:, None]
    return fit_range_surface(points, pixels, INTR, boundary=boundary)


def _mesh(depth=_ridge, step: float = 0.5, half: tuple[float, float] = (40.0, 30.0)):
    """A quad grid mesh of the sheet (camera frame), x right, y down, facing the camera."""
    xs = np.arange(-half[0], half[0] + 1e-9, step)
    ys = np.arange(-half[1], half[1] + 1e-9, step)
    x, y = np.meshgrid(xs, ys)
    vertices = np.column_stack([x.ravel(), y.ravel(), depth(x.ravel())])
    n = len(xs)
    i, j = np.meshgrid(np.arange(len(ys) - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    faces = np.column_stack([a, a + n, a + n + 1, a + 1])  # wound to face the camera
    return vertices, faces


def _queries() -> np.ndarray:
    """Rays across the ridge, between the stripes and on them, away from the sheet's edges."""
    x, y = np.meshgrid(np.linspace(-15.0, 25.0, 81), np.linspace(-20.0, 20.0, 9))
    return np.column_stack([x.ravel(), y.ravel()]) / 700.0


def test_a_ridge_between_the_stripes_is_cut_across_and_the_bias_taken_out() -> None:
    surface = _capture()
    uv = _queries()
    truth = _depth_on_rays(uv)
    raw = surface.depth_on_rays(uv) - truth
    assert np.all(np.isfinite(raw))
    assert np.max(raw) > 1.0  # the ridge's crest is read deeper than it is
    vertices, faces = _mesh()
    debiased = DebiasedSurface.of(surface, vertices, faces)
    error = debiased.depth_on_rays(uv) - truth
    assert np.sqrt(np.mean(error**2)) < 0.1 * np.sqrt(np.mean(raw**2))
    assert np.max(np.abs(error)) < 0.15


def test_a_flat_face_has_no_bias_and_none_is_added_off_the_face() -> None:
    surface = _capture()
    flat, faces = _mesh(depth=lambda x: np.full_like(x, 700.0), step=1.0, half=(150.0, 150.0))
    bias = stripe_bias(surface, flat, faces)  # beyond every node: no stand-ins
    on_face = _queries() * surface.z_ref
    assert np.max(np.abs(bias(on_face))) < 0.01
    small, small_faces = _mesh(half=(10.0, 10.0))
    off_face = np.array([[30.0, 0.0], [-30.0, 5.0], [0.0, 25.0]]) / 700.0
    debiased = DebiasedSurface.of(surface, small, small_faces)
    np.testing.assert_array_equal(debiased.depth_on_rays(off_face), surface.depth_on_rays(off_face))


def test_project_onto_meets_the_rays_on_the_debiased_depth() -> None:
    surface = _capture()
    vertices, faces = _mesh()
    debiased = DebiasedSurface.of(surface, vertices, faces)
    points = np.column_stack([_queries()[:40], np.ones(40)]) * 650.0
    on = debiased.project_onto(points)
    uv = points[:, :2] / points[:, 2:]
    np.testing.assert_allclose(on[:, :2] / on[:, 2:], uv, atol=1e-12)
    np.testing.assert_allclose(on[:, 2], debiased.depth_on_rays(uv))


def _stripe_capture_of(face: np.ndarray, faces: np.ndarray):
    """Exact range points of a posed face mesh on vertical stripes 5 mm apart at its depth
    (each ray's depth interpolated on the mesh's seen side), and their range surface."""
    seen = (vertex_normals(face, faces) * face).sum(axis=1) < 0
    depth = LinearNDInterpolator(face[seen, :2] / face[seen, 2:], face[seen, 2])
    lo, hi = INTR.project(face[seen]).min(axis=0), INTR.project(face[seen]).max(axis=0)
    step = 5.0 / np.median(face[:, 2]) * INTR.matrix[0, 0]
    x, y = np.meshgrid(np.arange(lo[0], hi[0], step), np.arange(lo[1], hi[1], 0.5))
    pixels = np.column_stack([x.ravel(), y.ravel()])
    boundary = np.broadcast_to(np.arange(x.shape[1]), x.shape).ravel()
    uv = INTR.undistort_points(pixels)
    z = depth(uv)
    hit = np.isfinite(z)
    points = np.column_stack([uv, np.ones(len(uv))])[hit] * z[hit, None]
    return fit_range_surface(points, pixels[hit], INTR, boundary=boundary[hit])


@pytest.mark.parametrize("subject", ["S01", "S02"])
def test_a_reference_placed_again_without_the_bias_is_nearer_the_face(subject: str) -> None:
    """Synthetic neutrals facing the camera at 650 mm, their true feature points given: the
    reference fitted on the stripes' surface as it is, and with its bias taken out."""
    model = generic_model()
    plan = population.Plan(population.PRESETS["quick"], 7)
    neutral = population.subject(plan, subject, model).neutral.astype(np.float64)
    face = neutral @ np.diag([1.0, -1.0, -1.0]) + (0.0, 0.0, 650.0)
    surface = _stripe_capture_of(face, model.dense_faces)
    coarse = face[model.coarse_to_dense]
    points = coarse[model.coarse_features]
    error = {}
    for rounds in (0, 2):
        fit = frame_fit(model, replace(RegistrationParams(), stripe_bias_rounds=rounds))
        fitted, _ = fit_reference(model, fit, surface, points)
        error[rounds] = np.sqrt(np.mean(np.sum((fitted - coarse) ** 2, axis=1)))
    assert error[2] < 0.8 * error[0]
