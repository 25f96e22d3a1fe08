"""The lips' inner rims from the texture: the edges of the mouth's dark opening."""

import numpy as np

from gem3d.tools.capture.rig import PinholeIntrinsics
from gem3d.tools.register.mouth_opening import opening_edges

K = PinholeIntrinsics(600.0, 300.0, 319.5, 119.5, 640, 240)  # a field: half the rows
UP = np.array([0.0, -1.0, 0.0])  # the camera's y points down: the head's up is -y
RIGHT = np.array([1.0, 0.0, 0.0])
DEPTH = 600.0


def face_image(
    bands: list[tuple[float, float, float]], noise: float = 0.0, smile: float = 0.0
) -> np.ndarray:
    """The plane Z = DEPTH seen by K as skin (200), with (low, high, brightness) bands of
    head heights (mm along UP) drawn over it in turn, 52 mm wide like a mouth (x in -26,
    26), raised by `smile` x^2 toward the corners."""
    v, u = np.mgrid[0 : K.height, 0 : K.width].astype(np.float64)
    rays = K.pixel_rays(np.column_stack([u.ravel(), v.ravel()]))
    points = (rays * (DEPTH / rays[:, 2:])).reshape(K.height, K.width, 3)
    lateral = points[..., 0]
    height = points @ UP - smile * lateral**2
    image = np.full(height.shape, 200.0)
    for low, high, brightness in bands:
        image[(height > low) & (height < high) & (np.abs(lateral) < 26.0)] = brightness
    image += noise * np.random.default_rng(0).standard_normal(image.shape)
    return np.clip(image, 0, 255).astype(np.uint8)[..., None].repeat(3, axis=2)


def closed_lips() -> tuple[np.ndarray, np.ndarray]:
    """Three lip pairs across the mouth, closed at head height 0, on the plane."""
    V = np.zeros((6, 3))
    V[:3, 0] = V[3:, 0] = [-10.0, 0.0, 10.0]
    V[:, 2] = DEPTH
    return V, np.column_stack([np.arange(3), np.arange(3, 6)])


def heights(points: np.ndarray) -> np.ndarray:
    return points @ UP


def test_the_opening_edges_are_the_lips_inner_rims_wherever_the_mouth_parted():
    """Lips (110) from -10 to +12 mm, parted from -4 to +6 mm (20): each pair's upper rim
    is the opening's top, its lower rim its bottom, though the closed mesh's lip line sits
    off the opening's middle."""
    vertices, pairs = closed_lips()
    image = face_image([(-10.0, 12.0, 110.0), (-4.0, 6.0, 20.0)], noise=3.0)
    edges = opening_edges(image, K, vertices, pairs, UP, RIGHT)
    np.testing.assert_allclose(heights(edges.points[:, 0]), 6.0, atol=0.3)
    np.testing.assert_allclose(heights(edges.points[:, 1]), -4.0, atol=0.3)
    np.testing.assert_allclose(edges.points[..., 0], vertices[pairs][..., 0])  # on its line
    # each plane holds the camera centre, the edge's line of sight and the lip line
    np.testing.assert_allclose((edges.normals * edges.points).sum(axis=2), 0.0, atol=1e-9)
    np.testing.assert_allclose(edges.normals @ RIGHT, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(edges.normals, axis=2), 1.0)
    # the outer edges: the lips' borders with the skin
    np.testing.assert_allclose(heights(edges.outer_points[:, 0]), 12.0, atol=0.3)
    np.testing.assert_allclose(heights(edges.outer_points[:, 1]), -10.0, atol=0.3)
    np.testing.assert_allclose(
        (edges.outer_normals * edges.outer_points).sum(axis=2), 0.0, atol=1e-9
    )


def test_the_opening_ends_are_the_mouth_corners_though_a_smile_curves_it_up():
    """An opening 52 mm wide whose middle rises 0.02 x^2 toward the corners (13.5 mm at
    them): a straight line along the lips leaves it at 16 mm from the middle, its ends lie
    at the corners, x = -26 and +26 (-along first)."""
    vertices, pairs = closed_lips()
    image = face_image([(-10.0, 12.0, 110.0), (-3.0, 3.0, 20.0)], noise=3.0, smile=0.02)
    edges = opening_edges(image, K, vertices, pairs, UP, RIGHT)
    at_depth = edges.ends * (DEPTH / edges.ends[:, 2:])
    np.testing.assert_allclose(at_depth[:, 0], [-26.0, 26.0], atol=1.0)
    np.testing.assert_allclose(heights(at_depth), 0.02 * 26.0**2, atol=3.0)  # up at them
    np.testing.assert_allclose(np.linalg.norm(edges.ends, axis=1), 1.0)


def test_closed_lips_and_a_dark_spot_far_from_them_give_nothing():
    vertices, pairs = closed_lips()
    for bands in (
        [(-10.0, 12.0, 110.0)],  # closed: the lips are darker than skin, not dark
        [(-10.0, 12.0, 110.0), (24.0, 28.0, 20.0)],  # a nostril's shadow 24 mm above
    ):
        edges = opening_edges(face_image(bands), K, vertices, pairs, UP, RIGHT)
        assert np.isnan(edges.points).all() and np.isnan(edges.normals).all()
        assert np.isnan(edges.ends).all()
        np.testing.assert_allclose(heights(edges.outer_points[:, 0]), 12.0, atol=0.3)  # lips
