"""A point cloud splatted as squares in its tangent planes and rendered shaded."""

import numpy as np

from gem3d.tools.face.render import Camera
from gem3d.tools.face.splat import splat_image, surfels


def _plane(z: float = 500.0) -> np.ndarray:
    x, y = np.meshgrid(np.arange(-20.0, 21.0, 2.0), np.arange(-20.0, 21.0, 2.0))
    return np.column_stack([x.ravel(), y.ravel(), np.full(x.size, z)])


def test_surfels_lie_in_the_points_plane_and_overlap():
    points = _plane()
    vertices, quads = surfels(points)
    assert quads.shape == (len(points), 4) and vertices.shape == (4 * len(points), 3)
    assert np.allclose(vertices[:, 2], 500.0)  # in the tangent plane
    half = np.abs(vertices[quads[:, 0], :2] - points[:, :2]).max(axis=1)
    assert (half >= 1.0).all()  # at least half the spacing: neighbours' squares meet


def test_splat_covers_the_cloud_and_is_shaded():
    camera = Camera(fx=500.0, fy=500.0, cx=49.5, cy=49.5, width=100, height=100)
    image, mask = splat_image(_plane(), camera)
    assert image.shape == (100, 100, 3) and image.dtype == np.uint8
    assert mask[35:65, 35:65].all() and not mask[:20].any()  # the square, closed, nothing else
    assert image[mask].min() > 0 and not image[~mask].any()


def test_too_few_points_draw_nothing():
    vertices, quads = surfels(np.zeros((2, 3)))
    assert len(vertices) == 0 and len(quads) == 0
