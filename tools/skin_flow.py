"""Skin followed by dense optical flow, where Lucas-Kanade loses it.

A laugh stretches the lips and the skin around them within a few frames: LK's window no longer
looks like the skin it came from, and most mouth tracks are lost by the apex (a third survive
in the quick preset's laugh, and the survivors had slid 12 mm). A dense variational flow
(DeepFlow, from OpenCV's contrib modules) follows the whole image's motion at once, smooth
where the skin is, and carries each point from frame to frame. Chained so, it drifts slowly
(a median 1.8 px, 1 mm, at a laugh's apex), which is why it only fills in where LK has
nothing.

There is no forward-backward check: a smooth flow is as smooth backwards, and a patch of the
image replaced outright passed it; with a 1 px check the fit measured the same or slightly
worse (coarse RMS 1.540 and 1.647 mm against 1.540 and 1.638 without, on two sets of videos)
at twice the time. A point carried into the mouth's hole finds no range data there and is
dropped when lifted.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from .tracking import TrackerParams, contrast_gain, from_tracking, to_tracking, tracking_image


@dataclass(frozen=True)
class FlowParams:
    """Where the flow is computed."""

    margin_px: float = 32.0  # the flow's box: the points' bounding box grown by this, field-0 px


def _box(points: np.ndarray, shape: tuple[int, int], margin: tuple[float, float]) -> tuple:
    """Rows and columns (slices) of the image `shape` around `points` (n, 2), grown by
    `margin` (x, y) pixels."""
    low = np.floor(points.min(axis=0) - margin).astype(int)
    high = np.ceil(points.max(axis=0) + margin).astype(int)
    x0, y0 = np.maximum(low, 0)
    x1, y1 = min(high[0], shape[1]), min(high[1], shape[0])
    return slice(y0, y1), slice(x0, x1)


def _sampled(flow: np.ndarray, points: np.ndarray, box: tuple) -> np.ndarray:
    """The flow (h, w, 2) of the image cropped to `box`, at full-image `points` (n, 2)."""
    local = (points - [box[1].start, box[0].start]).astype(np.float32).reshape(-1, 1, 2)
    return cv2.remap(flow, local, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)[:, 0]


def _inside(points: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Which `points` (n, 2) lie on an image of `shape` (rows, columns)."""
    return ((points >= 0) & (points <= [shape[1] - 1, shape[0] - 1])).all(axis=1)


def flow_tracks(
    textures: Sequence[np.ndarray | None],
    start: np.ndarray,
    params: FlowParams = FlowParams(),
    tracker: TrackerParams | None = None,
) -> np.ndarray:
    """Points `start` (m, 2), field-0 pixels of the first texture, carried through the later
    ones by the flow between consecutive images: (T, m, 2), NaN where the frame has no
    texture (None) or the point has left the image.

    The images are the tracker's (`tracking_image`, in the first frame's gain), so LK and the
    flow see the same detail."""
    tracker = tracker or TrackerParams()
    out = np.full((len(textures), len(start), 2), np.nan)
    if textures[0] is None or not len(start):
        return out
    gain = contrast_gain(textures[0])
    flow = cv2.optflow.createOptFlow_DeepFlow()
    margin = (params.margin_px, params.margin_px * tracker.y_scale)
    points = to_tracking(start, tracker).astype(np.float64)
    out[0] = start
    before = tracking_image(textures[0], gain, tracker)
    on = _inside(points, before.shape)  # a point that leaves the image is lost for good
    for t in range(1, len(textures)):
        if textures[t] is None:
            continue
        now = tracking_image(textures[t], gain, tracker)
        if not on.any():
            break
        box = _box(points[on], now.shape, margin)
        a, b = np.ascontiguousarray(before[box]), np.ascontiguousarray(now[box])
        points += _sampled(flow.calc(a, b, None), points, box)
        on &= _inside(points, now.shape)
        out[t, on] = from_tracking(points[on], tracker)
        before = now
    return out
