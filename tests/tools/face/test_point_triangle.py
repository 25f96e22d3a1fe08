"""Point-to-triangle distance: closed-form cases of each region, and dense sampling."""

from __future__ import annotations

import numpy as np

from gem3d.tools.face.point_triangle import point_triangle_distance


def test_point_triangle_distance_in_each_region():
    tri = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]] * 4)
    p = np.array([[0.2, 0.2, 3.0], [-1, -1, 0], [2, 0, 1], [0.5, -2, 0]])
    d = point_triangle_distance(p, tri)
    assert np.allclose(d, [3.0, np.sqrt(2), np.sqrt(2), 2.0])


def test_it_is_the_nearest_of_the_triangles_points():
    """Oracle: the minimum over a dense barycentric sampling of each triangle (never below
    the exact distance, and within the sampling's spacing of it)."""
    rng = np.random.default_rng(0)
    tri, p = rng.normal(size=(200, 3, 3)), 2 * rng.normal(size=(200, 3))
    u, v = np.meshgrid(np.linspace(0, 1, 201), np.linspace(0, 1, 201))
    keep = u + v <= 1
    w = np.stack([1 - u[keep] - v[keep], u[keep], v[keep]], axis=1)  # (s, 3) barycentric
    samples = np.einsum("sk,nkd->nsd", w, tri)
    sampled = np.linalg.norm(samples - p[:, None], axis=2).min(axis=1)
    exact = point_triangle_distance(p, tri)
    spacing = np.linalg.norm(tri - tri[:, [1, 2, 0]], axis=2).max(axis=1) / 200
    assert (exact <= sampled + 1e-12).all() and (sampled - exact <= spacing).all()
