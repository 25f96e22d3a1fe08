import cv2
import numpy as np

from gem3d.tools.register.skin_flow import FlowParams, flow_tracks

CENTRE = np.array([320.0, 120.0])


def stretched(t: int) -> tuple[float, np.ndarray]:
    """Frame t's motion of a field: a stretch about CENTRE (a mouth opening) and a shift."""
    return 1.0 + 0.04 * t, np.array([1.5 * t, -0.5 * t])


def textures(n: int, seed: int = 0, motion=stretched) -> list[np.ndarray]:
    """A smooth random pattern stretched and moved by `motion`, RGB uint8 fields."""
    rng = np.random.default_rng(seed)
    base = cv2.GaussianBlur(rng.uniform(0, 255, (240, 640)).astype(np.float32), (0, 0), 2.0)
    base = cv2.normalize(base, None, 20, 235, cv2.NORM_MINMAX)
    out = []
    for t in range(n):
        scale, shift = motion(t)
        offset = CENTRE + shift - scale * CENTRE
        warp = np.float32([[scale, 0, offset[0]], [0, scale, offset[1]]])
        moved = cv2.warpAffine(base, warp, (640, 240), flags=cv2.INTER_CUBIC)
        out.append(np.repeat(moved.astype(np.uint8)[..., None], 3, axis=2))
    return out


def truth(points: np.ndarray, n: int, motion=stretched) -> np.ndarray:
    """Where `motion` takes `points` (m, 2) in frames 0..n-1: (n, m, 2)."""
    return np.stack([CENTRE + s * (points - CENTRE) + d for s, d in map(motion, range(n))])


def start_points() -> np.ndarray:
    x, y = np.meshgrid(np.linspace(280, 360, 5), np.linspace(100, 140, 3))
    return np.column_stack([x.ravel(), y.ravel()])


def test_flow_follows_skin_that_stretches():
    images, start = textures(8), start_points()
    chained = flow_tracks(images, start, FlowParams(refine_alpha=None))
    error = np.linalg.norm(chained - truth(start, 8), axis=2)
    assert np.isfinite(chained).all()
    assert error[-1].mean() < 0.3 and error.max() < 0.6  # stretched 28% in all, 4% a frame
    refined = np.linalg.norm(flow_tracks(images, start) - truth(start, 8), axis=2)
    assert refined[-1].mean() < 0.4 and refined.max() < 1.0  # the refinement's own bias


def test_the_refinement_finds_the_skin_again_after_a_smeared_frame():
    images, start = textures(8), start_points()
    images[3] = cv2.blur(images[3], (1, 15))  # fast motion smears a frame along y
    true = truth(start, 8)
    chained = np.linalg.norm(
        flow_tracks(images, start, FlowParams(refine_alpha=None)) - true, axis=2
    )
    refined = np.linalg.norm(flow_tracks(images, start) - true, axis=2).mean(axis=1)
    assert chained[-1].mean() > 2.0  # the chain carries the smeared frame's error on
    assert refined[-1] < 0.4 * chained[-1].mean() and refined[-1] < 1.0
    assert refined[-1] < 0.5 * refined[3]  # pulled back after the smeared frame
    single = FlowParams(refine_levels=1)  # at the image's scale only, it recovers less
    once = np.linalg.norm(flow_tracks(images, start, single) - true, axis=2)[-1].mean()
    assert once > 1.5 * refined[-1]
    # a smoother refinement pulls back further (the default follows a fast lip instead)
    smoother = flow_tracks(images, start, FlowParams(refine_alpha=20.0))
    assert np.linalg.norm(smoother - true, axis=2)[-1].mean() < refined[-1]


def carried(t: int) -> tuple[float, np.ndarray]:
    """A head moving fast: 12 px a frame, 96 px in 8 frames, while the skin stretches."""
    return 1.0 + 0.02 * t, np.array([12.0 * t, 3.0 * t])


def test_the_refinement_follows_points_the_head_carries_off_the_first_box():
    images, start = textures(9, motion=carried), start_points()
    refined = np.linalg.norm(flow_tracks(images, start) - truth(start, 9, carried), axis=2)
    assert np.isfinite(refined).all() and refined[-1].mean() < 0.25 and refined.max() < 0.7


def test_a_frame_without_texture_is_skipped_and_tracking_goes_on():
    images, start = textures(5), start_points()
    images[2] = None
    flowed = flow_tracks(images, start)
    assert np.isnan(flowed[2]).all()
    assert np.linalg.norm(flowed[[0, 1, 3, 4]] - truth(start, 5)[[0, 1, 3, 4]], axis=2).max() < 0.6


def test_the_flow_is_computed_only_around_the_points():
    images, start = textures(4), start_points()
    for image in images[1:]:
        image[:, :150] = 0  # far outside the points' box: changes nothing
    far = flow_tracks(images, start, FlowParams(margin_px=32.0))
    np.testing.assert_array_equal(far, flow_tracks(textures(4), start, FlowParams(margin_px=32.0)))


def test_points_that_leave_the_image_are_off_it_and_the_others_go_on():
    images, start = textures(6), np.array([[634.0, 120.0], [320.0, 120.0]])
    flowed = flow_tracks(images, start)  # the first moves out at 1.5 px a frame, and more
    true = truth(start, 6)
    off = true[:, 0, 0] > 639
    assert off.any() and np.isnan(flowed[off, 0]).all()
    assert np.linalg.norm(flowed[:, 1] - true[:, 1], axis=1).max() < 0.5
    assert np.isnan(flow_tracks(images, np.array([[700.0, 120.0]]))[1:]).all()


def test_no_first_texture_or_no_points_gives_nothing_tracked():
    images = textures(3)
    assert np.isnan(flow_tracks([None, *images[1:]], start_points())).all()
    assert flow_tracks(images, np.zeros((0, 2))).shape == (3, 0, 2)
