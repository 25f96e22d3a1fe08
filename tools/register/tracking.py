"""Tracking the 22 feature points through a video's texture images (paper Sec. 3.2).

The first frame's hand-annotated positions are followed from image to image with pyramidal
Lucas-Kanade optical flow (``cv2.calcOpticalFlowPyrLK``) and a forward-backward check; every
later frame is measured from images only, never from ground truth.

Coordinates in and out are field-0 pixel coordinates ``(x, y)``: texture row ``r`` sits at
``y = r + 0.25``. A field pixel is twice as tall as wide, so by default the tracker works on
the texture upsampled 2x vertically (square pixels, round LK windows); with
``cv2.resize``'s pixel-centre convention upsampled row ``i`` sits at ``y = i / 2``.

Each frame and point gets a status code (:data:`STATUS`). Positions are NaN wherever the
status is not ``ok``: a lost point is never filled in silently. A lost point is re-tested on
every later good frame at the position its neighbours predict, from its last good appearance
and from the first frame's, and comes back (``ok``) only if it passes the same
forward-backward check.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import cv2
import numpy as np

__all__ = [
    "STATUS",
    "TrackerParams",
    "flow_texture",
    "frame_texture",
    "track_points",
    "tracking_drift",
]

#: Per-point, per-frame status codes.
STATUS: dict[str, int] = {
    "ok": 0,
    "lost": 1,  # failed the forward-backward check (or the flow did not converge)
    "missing_frame": 2,  # no usable image this frame
    "outside": 3,  # tracked to (or predicted at) a position outside the image
}

#: Decoder statuses whose texture is not usable (zeros or absent).
UNUSABLE_FRAMES = ("missing_frame", "bad_field")


@dataclass(frozen=True)
class TrackerParams:
    """Settings of the feature-point tracker.

    Attributes
    ----------
    window : int
        Side of the square LK window, tracking-image pixels (after upsampling).
    levels : int
        Pyramid levels above the full image (``maxLevel``).
    fb_threshold_px : float
        Largest forward-backward error accepted, field-0 pixels.
    max_error : float
        Largest LK residual accepted (mean absolute difference in the window of the
        tracking image: the detail, after the contrast gain).
    upsample : bool
        Track on the texture upsampled 2x vertically (square pixels).
    detail_sigma_px : float
        LK follows the texture's detail: the grey image minus its Gaussian blur of this
        width, field-0 pixels (0: the grey image itself). The shading, which changes as the
        head turns under the fixed light, is what the blur keeps; on weakly textured skin
        (the forehead, the jaw) it drew the tracks along with it.
    border_px : float
        Points closer than this to the image edge count as outside, field-0 pixels.
    refine_to_first : bool
        After frame-to-frame tracking, refine each point against its first-frame
        appearance (limits drift), keeping the refinement only if it is consistent.
    refine_max_shift_px : float
        Largest correction the first-frame refinement may make, field-0 pixels.
    reacquire_radius_px : float
        A re-acquired point must land within this distance of its prediction.
    reacquire_levels : int
        Pyramid levels when re-acquiring from a prediction: it must land near it anyway, and
        the coarser levels of a detail image carry little texture and lead LK astray.
    min_neighbours : int
        Tracked points needed to predict a lost point's position.
    iterations : int
        LK iterations per pyramid level.
    """

    window: int = 21
    levels: int = 3
    fb_threshold_px: float = 0.5
    max_error: float = 25.0
    upsample: bool = True
    detail_sigma_px: float = 3.0
    border_px: float = 4.0
    refine_to_first: bool = True
    refine_max_shift_px: float = 1.5
    reacquire_radius_px: float = 4.0
    reacquire_levels: int = 1
    min_neighbours: int = 4
    iterations: int = 30

    @property
    def y_scale(self) -> float:
        """Tracking-image rows per field-0 pixel."""
        return 2.0 if self.upsample else 1.0


#: ``predict(history, now) -> guesses``: where the lost points (NaN rows of `now`, the frame
#: being tracked, (N, 2) field-0 pixels) are, from the earlier frames' points `history`
#: (a list of (N, 2), NaN where lost); (N, 2) with NaN rows where it cannot tell.
Predictor = Callable[[list[np.ndarray], np.ndarray], np.ndarray]


@dataclass
class _Memory:
    """A point's last good appearance: the image and its position there (tracking coords)."""

    image: np.ndarray
    position: np.ndarray  # (2,)
    others: np.ndarray  # (N, 2) all points at that frame, NaN where not ok


@dataclass
class _State:
    """What the tracker carries from frame to frame."""

    first: np.ndarray  # (H', W) uint8 first tracking image
    first_points: np.ndarray  # (N, 2) tracking coords
    previous: np.ndarray  # (H', W) uint8 last good tracking image
    points: np.ndarray  # (N, 2) tracking coords on `previous`, NaN where not ok
    memory: dict[int, _Memory] = field(default_factory=dict)


# ---------------------------------------------------------------- coordinates and images


def to_tracking(points: np.ndarray, params: TrackerParams) -> np.ndarray:
    """Field-0 pixel coordinates to tracking-image coordinates.

    Parameters
    ----------
    points : ndarray of shape (..., 2)
        ``(x, y)`` field-0 pixels.

    Returns
    -------
    ndarray of shape (..., 2), float32
        ``(x, 2 y)`` when upsampling, else ``(x, y - 0.25)`` (texture column, row).
    """
    out = np.asarray(points, np.float32).copy()
    out[..., 1] = out[..., 1] * 2.0 if params.upsample else out[..., 1] - 0.25
    return out


def from_tracking(points: np.ndarray, params: TrackerParams) -> np.ndarray:
    """Inverse of :func:`to_tracking`; shapes (..., 2) -> (..., 2) float32."""
    out = np.asarray(points, np.float32).copy()
    out[..., 1] = out[..., 1] / 2.0 if params.upsample else out[..., 1] + 0.25
    return out


def contrast_gain(texture: np.ndarray) -> float:
    """A grey-level gain that puts the bright face near 220 (textures are dark).

    Parameters
    ----------
    texture : ndarray of shape (H, W, 3), uint8

    Returns
    -------
    float
        Gain, between 1 and 8, applied to every frame of the video alike (so brightness
        constancy between frames is kept).
    """
    grey = cv2.cvtColor(texture, cv2.COLOR_RGB2GRAY)
    bright = float(np.percentile(grey, 99.5))
    return float(np.clip(220.0 / max(bright, 1.0), 1.0, 8.0))


def tracking_image(texture: np.ndarray, gain: float, params: TrackerParams) -> np.ndarray:
    """The grey image LK runs on.

    Parameters
    ----------
    texture : ndarray of shape (H, W, 3), uint8
    gain : float
        From :func:`contrast_gain`.

    Returns
    -------
    ndarray of shape (2 H, W) (upsampling) or (H, W), uint8
        The detail (see :class:`TrackerParams`) doubled around mid-grey.
    """
    grey = cv2.convertScaleAbs(cv2.cvtColor(texture, cv2.COLOR_RGB2GRAY), alpha=gain)
    if params.upsample:
        height, width = grey.shape
        grey = cv2.resize(grey, (width, 2 * height), interpolation=cv2.INTER_LINEAR)
    if params.detail_sigma_px <= 0:
        return grey
    grey = grey.astype(np.float32)
    sigma = params.detail_sigma_px
    shading = cv2.GaussianBlur(grey, (0, 0), sigma, sigmaY=sigma * params.y_scale)
    return np.clip(2.0 * (grey - shading) + 128.0, 0, 255).astype(np.uint8)


def frame_texture(frame) -> np.ndarray | None:
    """A decoded frame's texture, or None when it is not usable.

    Parameters
    ----------
    frame : DecodedFrame or None

    Returns
    -------
    ndarray of shape (H, W, 3), uint8, or None
        None for missing frames, unreadable fields and all-black textures. Frames whose
        geometry failed (``decode_failed``, ``no_pattern``) still have a usable texture.
    """
    if frame is None or frame.status in UNUSABLE_FRAMES or not frame.texture.any():
        return None
    return frame.texture


def flow_texture(frame, wide: bool = False) -> np.ndarray | None:
    """A decoded frame's texture for dense optical flow: `frame_texture`, with the bands a
    motion between its fields left at the stripe boundaries refilled where the decoder did
    (``DecodedFrame.refilled``, or with `wide` its further-reaching ``refilled_wide``)."""
    texture = frame_texture(frame)
    refilled = frame.refilled_wide if wide else frame.refilled
    return texture if texture is None or refilled is None else refilled


# ---------------------------------------------------------------- the LK step


def _inside(points: np.ndarray, shape: tuple[int, int], params: TrackerParams) -> np.ndarray:
    """(N, 2) tracking coords -> (N,) bool: finite and clear of the image border."""
    margin_x, margin_y = params.border_px, params.border_px * params.y_scale
    x, y = points[:, 0], points[:, 1]
    with np.errstate(invalid="ignore"):
        return (
            np.isfinite(x)
            & np.isfinite(y)
            & (x >= margin_x)
            & (x <= shape[1] - 1 - margin_x)
            & (y >= margin_y)
            & (y <= shape[0] - 1 - margin_y)
        )


def _fb_distance(a: np.ndarray, b: np.ndarray, params: TrackerParams) -> np.ndarray:
    """Distance in field-0 pixels between (N, 2) tracking-coordinate point sets."""
    d = from_tracking(a, params) - from_tracking(b, params)
    return np.hypot(d[:, 0], d[:, 1])


def lk_forward_backward(
    image0: np.ndarray,
    image1: np.ndarray,
    points0: np.ndarray,
    params: TrackerParams,
    guess: np.ndarray | None = None,
    levels: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Track points from image0 to image1 and back; keep those that return.

    Parameters
    ----------
    image0, image1 : ndarray of shape (H', W), uint8
        Tracking images.
    points0 : ndarray of shape (N, 2), float32
        Tracking coordinates on image0 (all finite).
    guess : ndarray of shape (N, 2), optional
        Initial positions on image1 (default: points0).
    levels : int, optional
        Pyramid levels (default ``params.levels``).

    Returns
    -------
    points1 : ndarray of shape (N, 2), float32
        Positions on image1.
    status : ndarray of shape (N,), uint8
        :data:`STATUS` codes: ok, lost or outside.
    """
    size = (params.window, params.window)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, params.iterations, 0.01)
    lk = dict(
        winSize=size,
        maxLevel=params.levels if levels is None else levels,
        criteria=criteria,
    )
    p0 = np.ascontiguousarray(points0, np.float32).reshape(-1, 1, 2)
    init = p0 if guess is None else np.ascontiguousarray(guess, np.float32).reshape(-1, 1, 2)
    p1, st1, err1 = cv2.calcOpticalFlowPyrLK(
        image0, image1, p0, init.copy(), flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **lk
    )
    back, st2, _ = cv2.calcOpticalFlowPyrLK(
        image1, image0, p1, p0.copy(), flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **lk
    )
    p1, back = p1.reshape(-1, 2), back.reshape(-1, 2)
    good = (
        (st1.ravel() == 1)
        & (st2.ravel() == 1)
        & (err1.ravel() <= params.max_error)
        & (_fb_distance(back, points0, params) <= params.fb_threshold_px)
    )
    status = np.where(good, STATUS["ok"], STATUS["lost"]).astype(np.uint8)
    status[~_inside(p1, image1.shape, params)] = STATUS["outside"]
    return p1.astype(np.float32), status


# ---------------------------------------------------------------- predicting lost points


def predict_from_neighbours(
    before: np.ndarray, after: np.ndarray, target: np.ndarray, min_neighbours: int
) -> np.ndarray | None:
    """Where a point went, from how its tracked neighbours moved (least-squares affine map).

    Parameters
    ----------
    before, after : ndarray of shape (N, 2)
        Other points at the reference frame and now; NaN where not known in either.
    target : ndarray of shape (2,)
        The point at the reference frame.
    min_neighbours : int
        Fewer shared points give no prediction.

    Returns
    -------
    ndarray of shape (2,), float32, or None
    """
    common = np.isfinite(before).all(axis=1) & np.isfinite(after).all(axis=1)
    if common.sum() < max(min_neighbours, 3):
        return None
    a, b = before[common].astype(np.float64), after[common].astype(np.float64)
    design = np.hstack([a, np.ones((len(a), 1))])
    affine, *_ = np.linalg.lstsq(design, b, rcond=None)
    return (np.append(target, 1.0) @ affine).astype(np.float32)


# ---------------------------------------------------------------- per-frame steps


def _follow(state: _State, image: np.ndarray, params: TrackerParams):
    """Frame-to-frame LK of the points that were ok on the previous good image."""
    n = len(state.points)
    points = np.full((n, 2), np.nan, np.float32)
    status = np.full(n, STATUS["lost"], np.uint8)
    alive = np.isfinite(state.points).all(axis=1)
    if alive.any():
        p1, st = lk_forward_backward(state.previous, image, state.points[alive], params)
        points[alive], status[alive] = p1, st
    points[status != STATUS["ok"]] = np.nan
    return points, status


def _refine_to_first(state: _State, image: np.ndarray, points: np.ndarray, params):
    """Pull tracked points onto their first-frame appearance where that is consistent."""
    ok = np.isfinite(points).all(axis=1)
    if not ok.any():
        return points
    refined, st = lk_forward_backward(
        state.first, image, state.first_points[ok], params, guess=points[ok], levels=0
    )
    shift = _fb_distance(refined, points[ok], params)
    accept = (st == STATUS["ok"]) & (shift <= params.refine_max_shift_px)
    out = points.copy()
    idx = np.flatnonzero(ok)[accept]
    out[idx] = refined[accept]
    return out


def _reacquire(
    state: _State,
    image: np.ndarray,
    points,
    status,
    params: TrackerParams,
    predicted: np.ndarray | None = None,
):
    """Re-test lost points at the position their neighbours predict (or `predicted`, (N, 2)
    tracking coords, where finite): from their last good appearance, then from the first
    frame's (the face comes back to its neutral look). Points sharing a view are tested in
    one LK call."""
    pending = {int(j): [] for j in np.flatnonzero(status != STATUS["ok"])}
    for j, views in pending.items():
        memory = state.memory.get(j)
        if memory:
            views.append((memory.image, memory.position, memory.others))
        views.append((state.first, state.first_points[j], state.first_points))
    for stage in range(2):
        batches: dict[int, tuple[np.ndarray, list]] = {}
        for j, views in pending.items():
            if len(views) <= stage:
                continue
            view_image, position, others = views[stage]
            others = others.copy()
            others[j] = np.nan
            if predicted is not None and np.isfinite(predicted[j]).all():
                guess = predicted[j]
            else:
                guess = predict_from_neighbours(others, points, position, params.min_neighbours)
            if guess is None:
                continue
            if not _inside(guess[None], image.shape, params)[0]:
                status[j] = STATUS["outside"]
                views.clear()  # not tested further
                continue
            batches.setdefault(id(view_image), (view_image, []))[1].append((j, position, guess))
        for view_image, tests in batches.values():
            idx = np.array([j for j, _, _ in tests])
            guesses = np.array([g for _, _, g in tests], np.float32)
            positions = np.array([p for _, p, _ in tests], np.float32)
            p1, st = lk_forward_backward(
                view_image, image, positions, params, guess=guesses, levels=params.reacquire_levels
            )
            near = _fb_distance(p1, guesses, params) <= params.reacquire_radius_px
            found = (st == STATUS["ok"]) & near
            points[idx[found]], status[idx[found]] = p1[found], STATUS["ok"]
            for j in idx[found]:
                pending[int(j)].clear()
    return points, status


def _remember(state: _State, image: np.ndarray, points: np.ndarray, status: np.ndarray):
    """Move the state to this frame; keep the last good appearance of newly lost points."""
    for j in np.flatnonzero(status != STATUS["ok"]):
        if j not in state.memory and np.isfinite(state.points[j]).all():
            state.memory[int(j)] = _Memory(state.previous, state.points[j].copy(), state.points)
    for j in np.flatnonzero(status == STATUS["ok"]):
        state.memory.pop(int(j), None)
    state.previous, state.points = image, points


# ---------------------------------------------------------------- the tracker


def track_points(
    textures: Iterable[np.ndarray | None],
    initial: np.ndarray,
    params: TrackerParams = TrackerParams(),
    predict: Predictor | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Track feature points through a video's texture images.

    Parameters
    ----------
    textures : iterable of ndarray of shape (H, W, 3) uint8, or None
        One per frame; None where the frame is missing or its texture unusable (see
        :func:`frame_texture`). The first must be present.
    initial : ndarray of shape (N, 2)
        The points on the first frame, field-0 pixel coordinates ``(x, y)`` (the hand
        annotation).
    params : TrackerParams
    predict : where lost points are, for re-testing them (:data:`Predictor`; default, and
        where it cannot tell: an affine map of the points tracked both then and now)

    Returns
    -------
    points : ndarray of shape (T, N, 2), float32
        Field-0 pixel coordinates; NaN wherever status is not ok. Frame 0 is ``initial``.
    status : ndarray of shape (T, N), uint8
        :data:`STATUS` codes.

    Raises
    ------
    ValueError
        If there are no frames, the first is missing, or ``initial`` is not (N, 2).
    """
    initial = np.asarray(initial, np.float64)
    if initial.ndim != 2 or initial.shape[1] != 2:
        raise ValueError(f"initial points must be (N, 2), got {initial.shape}")
    frames = iter(textures)
    first = next(frames, None)
    if first is None:
        raise ValueError("the first frame (the annotated one) must be present")
    gain = contrast_gain(first)
    image0 = tracking_image(first, gain, params)
    start = to_tracking(initial, params)
    state = _State(image0, start, image0, start.copy())
    status0 = np.where(_inside(start, image0.shape, params), STATUS["ok"], STATUS["outside"])
    state.points[status0 != STATUS["ok"]] = np.nan
    history = [from_tracking(state.points, params)]  # field-0 coordinates, frame by frame
    all_status = [status0.astype(np.uint8)]
    for texture in frames:
        if texture is None:
            history.append(np.full_like(history[0], np.nan))
            all_status.append(np.full(len(start), STATUS["missing_frame"], np.uint8))
            continue
        image = tracking_image(texture, gain, params)
        points, status = _follow(state, image, params)
        if params.refine_to_first:
            points = _refine_to_first(state, image, points, params)
        predicted = None
        if predict is not None and (status != STATUS["ok"]).any():
            predicted = to_tracking(predict(history, from_tracking(points, params)), params)
        points, status = _reacquire(state, image, points, status, params, predicted)
        _remember(state, image, points, status)
        history.append(from_tracking(points, params))
        all_status.append(status)
    out = np.stack(history)
    return out, np.stack(all_status)


# ---------------------------------------------------------------- accuracy


def tracking_drift(tracked: np.ndarray, truth: np.ndarray) -> dict:
    """How far tracking wanders from the truth, relative to the first frame's error.

    Parameters
    ----------
    tracked : ndarray of shape (T, N, 2)
        Tracked positions, NaN where lost.
    truth : ndarray of shape (T, N, 2)
        True positions (evaluation only).

    Returns
    -------
    dict
        ``error`` (T,) mean error per frame over tracked points (px, NaN if none);
        ``initial_error`` (px, frame 0, i.e. the annotation error); ``drift`` mean over
        frames of ``error_t - error_0`` over the points tracked at t (px); ``max_drift``;
        ``lost`` share of (frame, point) entries without a position.
    """
    tracked, truth = np.asarray(tracked, np.float64), np.asarray(truth, np.float64)
    if tracked.shape != truth.shape:
        raise ValueError(f"shapes differ: {tracked.shape} vs {truth.shape}")
    distance = np.linalg.norm(tracked - truth, axis=2)  # (T, N), NaN where lost
    growth = distance - distance[0]
    found = np.isfinite(distance)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # frames with no tracked point
        error = np.nanmean(distance, axis=1)
        per_frame = np.nanmean(growth, axis=1)
    return {
        "error": error,
        "initial_error": float(error[0]),
        "drift": float(np.nanmean(per_frame)) if np.isfinite(per_frame).any() else float("nan"),
        "max_drift": float(np.nanmax(per_frame)) if np.isfinite(per_frame).any() else float("nan"),
        "lost": float(1.0 - found.mean()),
    }
