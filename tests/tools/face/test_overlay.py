"""Pictures over the texture: pixel geometry, the facing test, the fit drawn where it is."""

import numpy as np

from gem3d.tools.face.overlay import (
    FEATURE_COLOUR,
    FIELD,
    LANDMARK_COLOUR,
    MESH_COLOUR,
    SQUARE,
    depth_overlay,
    facing_camera,
    fit_overlay,
)

# One quad in the plane z = 500 mm, wound counter-clockwise as the camera sees it (x right,
# y down): its normal points back at the camera.
QUAD = np.array(
    [[-10.0, -10.0, 500.0], [-10.0, 10.0, 500.0], [10.0, 10.0, 500.0], [10.0, -10.0, 500.0]]
)
FACES = np.array([[0, 1, 2, 3]])


def test_pixel_centres_map_to_block_centres():
    # texture pixel (column 3, row 5) of a field is at (3, 5.25); enlarged 2x (4x rows) its
    # block spans columns 6-7 and rows 20-23
    np.testing.assert_allclose(FIELD.to_image(np.array([[3.0, 5.25]]), 2), [[6.5, 21.5]])
    np.testing.assert_allclose(SQUARE.to_image(np.array([[3.0, 5.0]]), 2), [[6.5, 10.5]])
    texture = np.arange(6, dtype=np.uint8).reshape(2, 3, 1).repeat(3, axis=2)
    assert FIELD.enlarge(texture, 2).shape == (8, 6, 3)
    assert SQUARE.enlarge(texture, 3).shape == (6, 9, 3)


def test_facing_camera_follows_the_winding():
    assert facing_camera(QUAD, FACES).tolist() == [True]
    assert facing_camera(QUAD, FACES[:, ::-1]).tolist() == [False]


def _colour_near(image, point, colour, radius=1):
    """Some pixel within `radius` of `point` is at least halfway from the background (32)
    to `colour` (lines are antialiased)."""
    x, y = np.round(point).astype(int)
    patch = image[y - radius : y + radius + 1, x - radius : x + radius + 1].reshape(-1, 3)
    towards = (patch.astype(float) - 32) @ (np.array(colour) - 32.0)
    return towards.max() / ((np.array(colour) - 32.0) ** 2).sum() > 0.5


def test_fit_overlay_draws_facing_quads_and_found_features():
    texture = np.full((60, 80, 3), 40, np.uint8)
    pixels = np.array([[20.0, 10.25], [20.0, 40.25], [60.0, 40.25], [60.0, 10.25]])
    features = np.array([[40.0, 25.25], [np.nan, np.nan]])
    image = fit_overlay(texture, pixels, FACES, np.array([True]), features, scale=2)
    assert image.shape == (240, 160, 3) and image.dtype == np.uint8
    corners = FIELD.to_image(pixels, 2)
    middle_of_edge = (corners[0] + corners[1]) / 2
    assert _colour_near(image, middle_of_edge, MESH_COLOUR)
    assert _colour_near(image, FIELD.to_image(features[:1], 2)[0], FEATURE_COLOUR)
    assert not _colour_near(image, (corners[0] + corners[2]) / 2 + [10, 0], MESH_COLOUR, 3)
    hidden = fit_overlay(texture, pixels, FACES, np.array([False]), features[1:], scale=2)
    np.testing.assert_array_equal(hidden, np.full_like(hidden, 32))  # the dimmed texture only


def test_fit_overlay_draws_given_landmarks_as_circles_sized_by_marker():
    texture = np.full((60, 80, 3), 40, np.uint8)
    no_quads = np.zeros((0, 4), int)
    marks = np.array([[40.0, 30.0], [np.nan, np.nan]])
    image = fit_overlay(texture, np.zeros((0, 2)), no_quads, np.zeros(0, bool), np.zeros((0, 2)),
                        geometry=SQUARE, scale=1, landmarks=marks, marker=4)  # fmt: skip
    assert image.shape == (60, 80, 3)
    assert _colour_near(image, (48.0, 30.0), LANDMARK_COLOUR)  # on the circle, radius 8
    assert not _colour_near(image, (40.0, 30.0), LANDMARK_COLOUR, 1)  # not filled


def test_depth_overlay_colours_points_by_depth():
    texture = np.zeros((30, 40, 3), np.uint8)
    pixels = np.array([[5.0, 5.25], [30.0, 20.25]])
    image = depth_overlay(texture, pixels, np.array([400.0, 600.0]), scale=2)
    near, far = (image[int(y), int(x)] for x, y in np.round(FIELD.to_image(pixels, 2)))
    assert near.any() and far.any() and not np.array_equal(near, far)
