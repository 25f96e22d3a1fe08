"""Tests of the RBF range surface (gem3d.tools.register.range_surface) on tiny exact stripe data."""

from __future__ import annotations

import numpy as np
import pytest

from gem3d.tools.capture.rig import default_rig
from gem3d.tools.register.range_surface import (
    RangeSurfaceParams,
    along_stripe_residuals,
    fit_range_surface,
)

INTR = default_rig().camera_field(0)
COLUMNS = np.arange(150.0, 491.0, 11.0)  # 32 stripes ~5 mm apart at 700 mm (fx = 1500)
ROWS = np.arange(20, 221) + 0.25  # field-0 rows, as decoded
PLANE_NORMAL, PLANE_D = np.array([0.3, -0.2, 1.0]), 700.0  # n . P = d, turned ~20 deg
SPHERE_CENTER, SPHERE_RADIUS = np.array([0.0, 0.0, 700.0]), 150.0


def _plane_depth(pixels: np.ndarray) -> np.ndarray:
    rays = INTR.pixel_rays(pixels)
    return PLANE_D / (rays @ PLANE_NORMAL)


def _sphere_depth(pixels: np.ndarray) -> np.ndarray:
    """Z of the near intersection of each pixel's ray with the sphere (NaN if it misses)."""
    rays = INTR.pixel_rays(pixels)
    a = np.sum(rays**2, axis=1)
    b = rays @ SPHERE_CENTER
    c = SPHERE_CENTER @ SPHERE_CENTER - SPHERE_RADIUS**2
    disc = b**2 - a * c
    with np.errstate(invalid="ignore"):
        return (b - np.sqrt(disc)) / a  # rays have Z = 1, so t is the depth


def _stripes(depth_fn, columns=COLUMNS, rows=ROWS):
    """Exact range points on vertical stripes: points (n, 3), pixels (n, 2), boundary (n,)."""
    x, y = np.meshgrid(columns, rows)
    boundary = np.broadcast_to(np.arange(len(columns)), x.shape).ravel()
    pixels = np.stack([x.ravel(), y.ravel()], axis=1)
    z = depth_fn(pixels)
    hit = np.isfinite(z)
    points = INTR.pixel_rays(pixels[hit]) * z[hit, None]
    return points, pixels[hit], boundary[hit]


def _between_stripes(columns=COLUMNS, rows=ROWS[10:-10:3]):
    """Queries half-way between neighbouring stripes, away from the stripe ends."""
    x, y = np.meshgrid(0.5 * (columns[1:] + columns[:-1]), rows)
    return np.stack([x.ravel(), y.ravel()], axis=1)


def test_a_plane_is_reproduced_between_stripes() -> None:
    points, pixels, boundary = _stripes(_plane_depth)
    surface = fit_range_surface(points, pixels, INTR, boundary=boundary)
    assert surface.inliers.all()
    query = _between_stripes()
    error = surface.depth_at(query) - _plane_depth(query)
    assert np.all(np.isfinite(error))
    assert np.max(np.abs(error)) < 0.1


def test_a_sphere_is_reproduced_between_stripes() -> None:
    points, pixels, boundary = _stripes(_sphere_depth)
    surface = fit_range_surface(points, pixels, INTR, boundary=boundary)
    query = _between_stripes()
    truth = _sphere_depth(query)
    # away from the limb (where the surface turns away and the stripes end)
    inner = np.hypot(*(INTR.pixel_rays(query)[:, :2] * 700.0).T) < 0.7 * SPHERE_RADIUS
    error = surface.depth_at(query[inner]) - truth[inner]
    assert inner.sum() > 200 and np.all(np.isfinite(error))
    assert np.sqrt(np.mean(error**2)) < 0.05 and np.max(np.abs(error)) < 0.1


def test_point_at_and_project_onto_give_points_on_the_rays() -> None:
    points, pixels, boundary = _stripes(_plane_depth)
    surface = fit_range_surface(points, pixels, INTR, boundary=boundary)
    query = _between_stripes()[:50]
    on_surface = surface.point_at(query)
    assert on_surface.shape == (50, 3)
    assert np.allclose(INTR.project(on_surface), query, atol=1e-6)
    assert np.allclose(on_surface @ PLANE_NORMAL, PLANE_D, atol=0.1)
    # a vertex off the surface, anywhere on the ray, is brought back to the surface point
    vertices = on_surface * np.linspace(0.97, 1.03, 50)[:, None]
    assert np.allclose(surface.project_onto(vertices), on_surface, atol=1e-6)


def test_outliers_are_rejected_and_do_not_bias_the_surface() -> None:
    points, pixels, boundary = _stripes(_sphere_depth)
    rng = np.random.default_rng(3)
    bad = rng.choice(len(points), len(points) // 100, replace=False)
    moved = points.copy()
    moved[bad] *= (1.0 + rng.choice([-20.0, 20.0], len(bad)) / points[bad, 2])[:, None]
    surface = fit_range_surface(moved, pixels, INTR, boundary=boundary)
    assert not surface.inliers[bad].any()
    assert np.count_nonzero(~surface.inliers) <= 2 * len(bad)  # few good points lost
    clean = fit_range_surface(points, pixels, INTR, boundary=boundary)
    query = _between_stripes()
    query = query[np.isfinite(clean.depth_at(query))]
    assert np.max(np.abs(surface.depth_at(query) - clean.depth_at(query))) < 0.1


def test_without_rejection_outliers_do_bias_it() -> None:
    points, pixels, boundary = _stripes(_plane_depth)
    moved = points.copy()
    moved[::40] *= 1.03  # 2.5 % of the points ~21 mm farther
    params = RangeSurfaceParams(reject_outliers=False, node_spacing_mm=2.0)
    surface = fit_range_surface(moved, pixels, INTR, params, boundary=boundary)
    assert surface.inliers.all()
    on_points = surface.depth_at(pixels[::40]) - points[::40, 2]
    assert np.max(np.abs(on_points)) > 0.1


def test_queries_far_from_data_are_nan() -> None:
    points, pixels, boundary = _stripes(_plane_depth)
    surface = fit_range_surface(points, pixels, INTR, boundary=boundary)
    spacing = COLUMNS[1] - COLUMNS[0]
    far = np.array([
        [10.0, 120.25],  # far left of the stripes
        [COLUMNS[-1] + 1.0 * spacing, 120.25],  # a spacing beyond the last stripe
        [320.0, ROWS[-1] + 6.0],  # 6 rows (5.6 mm) below the stripe ends
    ])  # fmt: skip
    near = np.array([[COLUMNS[-1] + 0.3 * spacing, 120.25], [320.0, ROWS[-1] + 2.0]])
    assert np.all(np.isnan(surface.depth_at(far)))
    assert np.all(np.isnan(surface.point_at(far)))
    assert np.all(np.isfinite(surface.depth_at(near)))
    behind = np.array([[0.0, 0.0, -700.0]])
    assert np.all(np.isnan(surface.project_onto(behind)))


def test_a_hole_of_two_stripes_is_not_bridged() -> None:
    columns = np.delete(COLUMNS, [15, 16])  # a gap of 3 spacings
    points, pixels, boundary = _stripes(_plane_depth, columns)
    surface = fit_range_surface(points, pixels, INTR, boundary=boundary)
    gap_centre = np.array([[0.5 * (COLUMNS[15] + COLUMNS[16]), 120.25]])
    assert np.isnan(surface.depth_at(gap_centre)).all()


def test_along_stripe_residuals_are_exact_on_lines_and_flag_a_spike() -> None:
    y = np.tile(np.arange(20.0), 2)
    stripe = np.repeat([0, 1], 20)
    z = 700.0 + 0.8 * y + 5.0 * stripe
    z[7] += 20.0
    r = along_stripe_residuals(y, z, stripe, np.ones(40, bool))
    assert r[7] == pytest.approx(20.0)
    assert np.allclose(np.delete(r, 7), 0.0, atol=1e-9)


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="disagree"):
        fit_range_surface(np.zeros((5, 3)), np.zeros((4, 2)), INTR)
    with pytest.raises(ValueError, match="at least 10"):
        fit_range_surface(np.full((20, 3), np.nan), np.zeros((20, 2)), INTR)


def test_depth_image_exact_and_coarse_agree_on_a_plane() -> None:
    points, pixels, boundary = _stripes(_plane_depth, COLUMNS[12:22], ROWS[60:140])
    surface = fit_range_surface(points, pixels, INTR, boundary=boundary)
    exact, coarse = surface.depth_image(), surface.depth_image(step=4)
    assert exact.shape == coarse.shape == (240, 640)
    assert np.array_equal(np.isnan(exact), np.isnan(coarse))
    assert np.nanmax(np.abs(coarse - exact)) < 0.05
    r, c = 120, 320
    assert exact[r, c] == pytest.approx(_plane_depth(np.array([[c, r + 0.25]]))[0], abs=0.01)
    assert np.isnan(exact[120, 10]) and np.isnan(exact[10, 320])


def test_local_rbf_neighbourhoods_also_reproduce_the_plane() -> None:
    points, pixels, boundary = _stripes(_plane_depth)
    params = RangeSurfaceParams(neighbors=40)
    surface = fit_range_surface(points, pixels, INTR, params, boundary=boundary)
    query = _between_stripes()[::10]
    assert np.max(np.abs(surface.depth_at(query) - _plane_depth(query))) < 0.1
