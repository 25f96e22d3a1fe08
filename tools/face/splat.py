"""A point cloud (a scan's range points, its triangles not kept) as a shaded splat: each
point a small square in its tangent plane, to render with `render.render`."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .render import Camera, render

SCAN_GREY = 0.8  # albedo of a splatted scan
BACKGROUND = 0.0


def surfels(points: np.ndarray, k: int = 10, size: float = 0.75) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (4n, 3) and quads (n, 4) of squares, one per point (n, 3): centred on it, in
    the plane of its `k` nearest neighbours (PCA normal), of half-side `size` x the mean
    distance to them, so neighbours' squares overlap into a closed surface."""
    p = np.asarray(points, np.float64).reshape(-1, 3)
    k = min(k, len(p) - 1)
    if k < 2:
        return np.zeros((0, 3)), np.zeros((0, 4), np.int32)
    distance, near = cKDTree(p).query(p, k=k + 1)
    local = p[near] - p[near].mean(axis=1, keepdims=True)  # (n, k + 1, 3)
    _, _, axes = np.linalg.svd(local, full_matrices=False)  # rows: principal directions
    u, v = axes[:, 0], axes[:, 1]  # the tangent plane; axes[:, 2] is the normal
    half = (size * distance[:, 1:].mean(axis=1))[:, None]
    corners = [p - half * u - half * v, p + half * u - half * v,
               p + half * u + half * v, p - half * u + half * v]  # fmt: skip
    vertices = np.stack(corners, axis=1).reshape(-1, 3)
    return vertices, np.arange(4 * len(p), dtype=np.int32).reshape(-1, 4)


def splat_image(points: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """A camera-frame point cloud (n, 3) rendered as a Lambert-shaded grey splat: the image
    (H, W, 3) uint8 and where the cloud covers it (H, W) bool."""
    vertices, quads = surfels(points)
    r = render(vertices, quads, camera, vertex_colors=np.full((len(vertices), 3), SCAN_GREY),
               background=BACKGROUND)  # fmt: skip
    return np.clip(np.round(r.image * 255), 0, 255).astype(np.uint8), r.mask
