"""Skin found again on stretched skin: LK from the reference patch warped by the local affine."""

import cv2
import numpy as np

from gem3d.tools.register.skin_reacquire import local_affines, reacquire
from gem3d.tools.synth.surfaces import blotchy_texture

STRETCH = np.array([[1.0, 0.25], [0.0, 1.6]])  # the skin stretched 1.6x down and sheared


def stretched_pair(seed: int = 0):
    """A smooth grey skin image and the same skin stretched about the image centre and moved
    by (6, 9) px: (reference, image, map from reference pixels to image pixels)."""
    grey = cv2.cvtColor(blotchy_texture(320, 60, seed, grain=0.0), cv2.COLOR_RGB2GRAY)
    reference = cv2.GaussianBlur(grey, (0, 0), 1.5)
    centre, move = np.array([160.0, 160.0]), np.array([6.0, 9.0])
    shift = centre + move - STRETCH @ centre

    def to_image(p: np.ndarray) -> np.ndarray:
        return p @ STRETCH.T + shift

    image = cv2.warpAffine(reference, np.column_stack([STRETCH, shift]), (320, 320))
    return reference, image, to_image


def test_local_affines_recover_the_map_of_the_neighbours():
    points = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [-10.0, -5.0]])
    rings = [np.array([1, 2, 3]), np.array([0, 2]), np.array([0, 1, 2])]
    affines = local_affines(points, points @ STRETCH.T + 3.0, np.array([0, 1, 3]), rings)
    assert affines.shape == (3, 2, 2)
    np.testing.assert_allclose(affines, np.broadcast_to(STRETCH, affines.shape), atol=1e-9)


def test_the_warped_patch_finds_stretched_skin_the_plain_patch_misses():
    reference, image, to_image = stretched_pair()
    points = np.array([[140.0, 130.0], [170.0, 150.0], [150.0, 175.0], [185.0, 140.0]])
    truth = to_image(points)
    guess = truth + np.array([4.0, -5.0])  # where a prediction 5 px off puts them
    warped = reacquire(reference, image, points, guess, np.tile(STRETCH, (4, 1, 1)))
    plain = reacquire(reference, image, points, guess, np.tile(np.eye(2), (4, 1, 1)))
    found = np.isfinite(warped).all(axis=1)
    assert found.sum() >= 3
    assert np.linalg.norm(warped[found] - truth[found], axis=1).max() < 0.5
    plain_error = np.linalg.norm(plain - truth, axis=1)
    assert np.all(np.isnan(plain_error) | (plain_error > 1.0))  # lost or rejected


def test_a_folded_warp_or_a_missing_point_finds_nothing():
    reference, image, _ = stretched_pair()
    points = np.array([[150.0, 150.0], [np.nan, np.nan]])
    folded = np.array([[[1.0, 0.0], [0.0, 0.01]], [[1.0, 0.0], [0.0, 1.0]]])
    assert np.isnan(reacquire(reference, image, points, points, folded)).all()
