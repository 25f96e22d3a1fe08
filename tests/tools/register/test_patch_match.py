"""Which track still looks like its skin: patches compared by normalised cross-correlation."""

import cv2
import numpy as np

from gem3d.tools.register.patch_match import patch_correlation


def _skin(seed: int = 0) -> np.ndarray:
    """A textured grey image (detail around mid-grey, as the tracker's)."""
    noise = np.random.default_rng(seed).normal(0.0, 1.0, (120, 160)).astype(np.float32)
    return np.clip(128.0 + 40.0 * cv2.GaussianBlur(noise, (0, 0), 2.0), 0, 255).astype(np.uint8)


def test_the_patch_where_the_skin_moved_correlates_better_than_one_beside_it():
    first = _skin()
    moved = np.roll(first, (3, 7), axis=(0, 1))  # the skin moved 7 px right, 3 down
    at = np.array([[60.0, 50.0], [90.0, 70.0]])
    right = at + (7.0, 3.0)
    slid = right + (8.0, 0.0)  # a track slid along an even lip: 8 px on
    kept, lost = (patch_correlation(first, at, moved, x) for x in (right, slid))
    np.testing.assert_allclose(kept, 1.0, atol=1e-5)
    assert (lost < 0.5).all(), lost
    # the same with the image's own brightness changed (shading under a turned head)
    np.testing.assert_allclose(
        patch_correlation(first, at, np.clip(moved * 0.8 + 20, 0, 255), right), 1.0, atol=1e-3
    )


def test_a_flat_patch_or_an_unknown_point_correlates_minus_one():
    first = _skin()
    flat = np.full_like(first, 128)
    at = np.array([[60.0, 50.0], [60.0, 50.0]])
    points = np.array([[60.0, 50.0], [np.nan, 50.0]])
    assert patch_correlation(first, at, flat, points).tolist() == [-1.0, -1.0]
