"""Texture images stabilized by the head's rigid motion: closed-form cases on a plane."""

import numpy as np

from gem3d.tools.capture.rig import PinholeIntrinsics
from gem3d.tools.register.stabilized import FIELD_ROW, STRIDE, StabilizedVideo, Stabilizer

K = PinholeIntrinsics(600.0, 300.0, 319.5, 119.5, 640, 240)
SHAPE = (240, 640)


class PlaneAt600:
    """A plane facing the camera at 600 mm, seen only where |x| < 100 mm (elsewhere NaN)."""

    def point_at(self, pixels: np.ndarray) -> np.ndarray:
        rays = K.pixel_rays(np.asarray(pixels, np.float64))
        points = rays * (600.0 / rays[:, 2:3])
        points[np.abs(points[:, 0]) >= 100.0] = np.nan
        return points


def motion(
    shift_mm: tuple[float, float, float] = (0.0, 0.0, 0.0), turn_deg: float = 0.0
) -> np.ndarray:
    """A rigid motion (4, 4): turned about the camera's optical axis, then shifted."""
    a = np.radians(turn_deg)
    m = np.eye(4)
    m[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    m[:3, 3] = shift_mm
    return m


def test_a_shift_of_the_plane_displaces_every_pixel_alike_even_off_the_surface():
    stabilizer = Stabilizer.at_reference(PlaneAt600(), K, SHAPE)
    shifts = stabilizer.displacement(motion((6.0, 3.0, 0.0)))
    # 6 mm at 600 mm: 6 px across (fx = 600), 1.5 px down (fy = 300)
    np.testing.assert_allclose(shifts[..., 0], 6.0, atol=1e-6)
    np.testing.assert_allclose(shifts[..., 1], 1.5, atol=1e-6)


def test_a_track_is_carried_to_where_the_moved_surface_point_projects():
    """Exact at the lifted pixels (every STRIDE-th), interpolated between them."""
    stabilizer = Stabilizer.at_reference(PlaneAt600(), K, SHAPE)
    m = motion((2.0, -1.0, 10.0), turn_deg=5.0)
    shift = stabilizer.displacement(m)
    for (row, col), tolerance in [((STRIDE * 33, STRIDE * 100), 1e-4), ((100, 301), 0.02)]:
        pixel = np.array([col, row + FIELD_ROW], np.float64)
        point = PlaneAt600().point_at(pixel[None])[0]
        expected = K.project((m[:3, :3] @ point + m[:3, 3])[None])[0]
        np.testing.assert_allclose(
            Stabilizer.to_frame(pixel[None], shift)[0], expected, atol=tolerance
        )


def test_a_shifted_image_seen_from_the_reference_pose_is_the_reference_image():
    rng = np.random.default_rng(0)
    first = rng.integers(0, 255, (*SHAPE, 3), dtype=np.uint8)
    later = np.roll(first, 6, axis=1)  # the plane moved 6 mm right: its image 6 px right
    video = StabilizedVideo.of(
        [first, later, None], Stabilizer.at_reference(PlaneAt600(), K, SHAPE),
        np.stack([motion(), motion((6.0, 0.0, 0.0)), motion((6.0, 0.0, 0.0))]),
    )  # fmt: skip
    np.testing.assert_array_equal(video.images[0][:, 10:-10], first[:, 10:-10])
    np.testing.assert_array_equal(video.images[1][:, 10:-10], first[:, 10:-10])
    assert video.images[2] is None


def test_other_images_of_the_frames_are_stabilized_by_the_same_displacements():
    rng = np.random.default_rng(1)
    stabilizer = Stabilizer.at_reference(PlaneAt600(), K, SHAPE)
    moves = np.stack([motion(), motion((6.0, 0.0, 0.0)), np.full((4, 4), np.nan)])
    first, other = (rng.integers(0, 255, (3, *SHAPE, 3), dtype=np.uint8) for _ in range(2))
    video = StabilizedVideo.of(list(first), stabilizer, moves)
    others = video.of_others(list(other), stabilizer)
    alone = StabilizedVideo.of(list(other), stabilizer, moves)
    assert others.shifts is video.shifts and others.images[2] is None
    for mine, theirs in zip(others.images[:2], alone.images[:2], strict=True):
        np.testing.assert_array_equal(mine, theirs)


def test_tracks_on_the_stabilized_images_are_carried_back_into_each_frame():
    """A tracker that sees still skin (the stabilized images show no motion) gives points
    that move with the plane in the frames' own images; a lost point stays lost."""
    video = StabilizedVideo.of(
        [np.zeros((*SHAPE, 3), np.uint8)] * 2, Stabilizer.at_reference(PlaneAt600(), K, SHAPE),
        np.stack([motion(), motion((-12.0, 6.0, 0.0))]),
    )  # fmt: skip
    pixels = np.array([[300.0, 100.25], [350.5, 80.75], [10.0, 10.25]])

    def still_tracker(images, p):
        out = np.repeat(p[None], len(images), axis=0)
        out[1, 2] = np.nan
        return out

    tracks = video.track(still_tracker, pixels)
    np.testing.assert_allclose(tracks[0], pixels, atol=1e-6)
    np.testing.assert_allclose(tracks[1, :2], pixels[:2] + [-12.0, 3.0], atol=1e-5)
    assert np.isnan(tracks[1, 2]).all()


def test_a_frame_whose_motion_is_unknown_gets_no_image_and_no_tracks():
    """The fit skips it; left unwarped it would jump by the head's whole motion."""
    video = StabilizedVideo.of(
        [np.zeros((*SHAPE, 3), np.uint8)] * 3, Stabilizer.at_reference(PlaneAt600(), K, SHAPE),
        np.stack([motion(), np.full((4, 4), np.nan), motion((3.0, 0.0, 0.0))]),
    )  # fmt: skip
    assert video.images[1] is None and video.images[2] is not None
    tracks = video.track(
        lambda images, p: np.repeat(p[None], 3, axis=0), np.array([[300.0, 99.25]])
    )
    assert np.isnan(tracks[1]).all()
    np.testing.assert_allclose(tracks[2], [[303.0, 99.25]], atol=1e-5)


def test_no_stabilizer_where_no_pixel_lies_on_the_surface():
    class Nowhere:
        def point_at(self, pixels):
            return np.full((len(pixels), 3), np.nan)

    assert Stabilizer.at_reference(Nowhere(), K, SHAPE) is None
