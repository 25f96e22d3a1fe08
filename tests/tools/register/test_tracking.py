"""Feature-point tracking: known shifts, a simulated video, missing frames, points leaving."""

import cv2
import numpy as np
import pytest

from gem3d.dataset import open_file
from gem3d.tools.capture.captures_file import decode_video
from gem3d.tools.register.tracking import (
    STATUS,
    TrackerParams,
    frame_texture,
    from_tracking,
    to_tracking,
    track_points,
    tracking_drift,
)

VIDEO = "S01_happiness"
SHAPE = (240, 640)


def random_texture(seed: int = 0) -> np.ndarray:
    """A (480, 640, 3) uint8 smooth random pattern at twice the field's row density."""
    rng = np.random.default_rng(seed)
    noise = rng.uniform(0, 255, (2 * SHAPE[0], SHAPE[1])).astype(np.float32)
    smooth = cv2.GaussianBlur(noise, (0, 0), 3.0)
    smooth = (smooth - smooth.min()) / np.ptp(smooth) * 200 + 20
    return np.repeat(smooth[:, :, None], 3, axis=2).astype(np.uint8)


def field_image(pattern: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """The field (240, 640, 3) of `pattern` moved by (dx, dy) field-0 pixels.

    The pattern is sampled at field-0 coordinates y = 2 i / 2 (its row i sits at y = i / 2),
    so texture row r (y = r + 0.25) reads pattern row 2 (y - dy) = 2 r + 0.5 - 2 dy.
    """
    rows = np.arange(SHAPE[0], dtype=np.float32)[:, None] * 2 + 0.5 - 2 * dy
    cols = np.arange(SHAPE[1], dtype=np.float32)[None, :] - dx
    map_x = np.broadcast_to(cols, SHAPE).astype(np.float32)
    map_y = np.broadcast_to(rows, SHAPE).astype(np.float32)
    return cv2.remap(pattern, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)


def grid_points() -> np.ndarray:
    """22 points (x, y) spread over the middle of the field."""
    xs, ys = np.meshgrid(np.linspace(150, 490, 11), np.linspace(80, 160, 2))
    return np.stack([xs.ravel(), ys.ravel()], axis=1)


@pytest.fixture(scope="module")
def simulated(tiny_captures):
    folder = tiny_captures(2, [VIDEO])
    with open_file(folder / "captures.h5") as f:
        video = f.video(VIDEO)
        textures = [frame_texture(frame) for frame in decode_video(f, VIDEO)]
        return (
            textures,
            video["annotation/feature_points"][()],
            video["ground_truth/feature_points"][()],
        )


@pytest.mark.parametrize("upsample", [True, False])
def test_coordinates_round_trip(upsample):
    params = TrackerParams(upsample=upsample)
    p = grid_points()
    np.testing.assert_allclose(from_tracking(to_tracking(p, params), params), p, atol=1e-4)
    assert to_tracking(np.array([[3.0, 10.25]]), TrackerParams(upsample=False))[0, 1] == 10.0


@pytest.mark.parametrize("upsample", [True, False])
def test_translated_texture_recovers_the_shift(upsample):
    pattern = random_texture()
    shifts = [(0.0, 0.0), (1.3, 0.4), (2.9, -0.7), (4.2, -1.6)]
    textures = [field_image(pattern, dx, dy) for dx, dy in shifts]
    start = grid_points()
    points, status = track_points(textures, start, TrackerParams(upsample=upsample))
    assert points.shape == (4, 22, 2) and points.dtype == np.float32
    assert (status == STATUS["ok"]).all()
    expected = start[None] + np.array(shifts)[:, None]
    assert np.abs(points - expected).max() < 0.15


def test_missing_frame_is_marked_and_tracking_resumes():
    pattern = random_texture(1)
    shifts = [(0.0, 0.0), (1.0, 0.5), (2.0, 1.0), (3.0, 1.5)]
    textures = [field_image(pattern, dx, dy) for dx, dy in shifts]
    textures[2] = None
    start = grid_points()
    points, status = track_points(textures, start)
    assert (status[2] == STATUS["missing_frame"]).all() and np.isnan(points[2]).all()
    assert (status[[0, 1, 3]] == STATUS["ok"]).all()
    np.testing.assert_allclose(points[3], start + [3.0, 1.5], atol=0.15)


def test_first_frame_must_be_present():
    with pytest.raises(ValueError):
        track_points([None, random_texture()[::2]], grid_points())
    with pytest.raises(ValueError):
        track_points([random_texture()[::2]], np.zeros((22, 3)))


def test_point_driven_off_the_image_is_lost_not_made_up():
    pattern = random_texture(2)
    shifts = [(-8.0 * k, 0.0) for k in range(25)]  # everything slides left, 8 px a frame
    textures = [field_image(pattern, dx, dy) for dx, dy in shifts]
    start = grid_points()
    points, status = track_points(textures, start)
    last = status[-1]
    # the leftmost column (x = 150) has left the image after 19 frames
    left = start[:, 0] < 160
    assert (last[left] == STATUS["outside"]).all() and np.isnan(points[-1, left]).all()
    ok = status == STATUS["ok"]
    assert np.isfinite(points[ok]).all() and np.isnan(points[~ok]).all()
    assert (points[ok][:, 0] >= 0).all()  # nothing reported outside the image
    truth = start[None] + np.array(shifts)[:, None]
    assert np.abs(points[ok] - truth[ok]).max() < 0.3


def test_changing_shading_does_not_drag_the_points():
    """Weak skin texture moving 1 px a frame under a light ramp that steepens as the head
    turns: LK on the detail image follows the skin, on the grey image it drifts or loses it."""
    rng = np.random.default_rng(5)
    noise = cv2.GaussianBlur(
        rng.uniform(0, 1, (2 * SHAPE[0], SHAPE[1])).astype(np.float32), (0, 0), 2.0
    )
    albedo = 0.8 + 0.05 * (noise - noise.mean()) / noise.std()
    skin = np.clip(np.repeat(albedo[:, :, None], 3, axis=2) * 200, 0, 255).astype(np.uint8)
    columns = np.arange(SHAPE[1], dtype=np.float32)[None, :, None]
    textures = []
    for k in range(6):
        shading = 1.0 + 0.0003 * k * (columns - 320)
        moved = field_image(skin, float(k), 0.0).astype(np.float32)
        textures.append(np.clip(moved * shading, 0, 255).astype(np.uint8))
    start = grid_points()
    truth = start + [5.0, 0.0]
    detail, status = track_points(textures, start)
    assert (status[-1] == STATUS["ok"]).all()
    assert np.linalg.norm(detail[-1] - truth, axis=1).max() < 0.3
    grey, status = track_points(textures, start, TrackerParams(detail_sigma_px=0))
    error = np.linalg.norm(grey[-1] - truth, axis=1)
    assert (status[-1] != STATUS["ok"]).sum() >= 5 and np.nanmedian(error) > 0.3


def test_lost_point_is_reacquired():
    pattern = random_texture(3)
    shifts = [(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (3.0, 0.0), (4.0, 0.0)]
    textures = [field_image(pattern, dx, dy) for dx, dy in shifts]
    start = grid_points()
    occluder = textures[2].copy()  # a blob hides point 5 for one frame
    x, y = start[5] + shifts[2]
    cv2.circle(occluder, (int(x), int(y - 0.25)), 12, (255, 255, 255), -1)
    textures[2] = occluder
    points, status = track_points(textures, start)
    assert status[2, 5] != STATUS["ok"] and np.isnan(points[2, 5]).all()
    assert (status[3:, 5] == STATUS["ok"]).all()
    np.testing.assert_allclose(points[4, 5], start[5] + [4.0, 0.0], atol=0.2)


def test_a_lost_point_is_looked_for_where_the_predictor_puts_it():
    pattern = random_texture(4)
    start = grid_points()
    extra = [0.0, 0.0, 0.0, 9.0, 9.0]  # point 5's skin jumps 9 px while hidden (a nose, turning)
    textures = []
    for k, jump in enumerate(extra):
        frame = field_image(pattern, float(k), 0.0)
        x, y = start[5] + [k, 0.0]
        mask = np.zeros(SHAPE, np.uint8)
        cv2.circle(mask, (int(x + jump), int(y)), 18, 1, -1)
        moved = field_image(pattern, k + jump, 0.0)
        frame[mask == 1] = moved[mask == 1]
        textures.append(frame)
    cv2.circle(textures[2], (int(start[5, 0] + 2), int(start[5, 1])), 12, (255, 255, 255), -1)
    truth = start[5] + [4.0 + extra[4], 0.0]

    def predict(history, now):
        out = np.full(now.shape, np.nan)
        out[5] = start[5] + [len(history) + extra[len(history)], 0.0]
        return out

    _, planar = track_points(textures, start)
    points, status = track_points(textures, start, predict=predict)
    assert (planar[3:, 5] != STATUS["ok"]).all()  # the neighbours' affine map looks 9 px off
    assert (status[3:, 5] == STATUS["ok"]).all()
    np.testing.assert_allclose(points[4, 5], truth, atol=0.3)


def test_drift_on_a_simulated_video(simulated):
    textures, annotation, truth = simulated
    assert len(textures) == len(truth) and all(t is not None for t in textures)
    points, status = track_points(textures, annotation)
    result = tracking_drift(points, truth)
    assert result["drift"] <= 1.0
    assert result["lost"] < 0.2
    assert 0.5 < result["initial_error"] < 4.5  # the annotation noise, not the tracker's


def test_tracking_drift_measures_error_growth():
    truth = np.zeros((3, 2, 2))
    tracked = truth.copy()
    tracked[:, :, 0] = [[1.0, 1.0], [2.0, np.nan], [3.0, 1.0]]
    result = tracking_drift(tracked, truth)
    np.testing.assert_allclose(result["error"], [1.0, 2.0, 2.0])
    assert result["initial_error"] == 1.0
    assert result["drift"] == pytest.approx((0.0 + 1.0 + 1.0) / 3)
    assert result["lost"] == pytest.approx(1 / 6)
