"""Skin followed by dense optical flow, where Lucas-Kanade loses it.

A laugh stretches the lips and the skin around them within a few frames: LK's window no longer
looks like the skin it came from, and most mouth tracks are lost by the apex (a third survive
in the quick preset's laugh, and the survivors had slid 12 mm). A dense optical flow follows
the whole image's motion at once, smooth where the skin is, and carries each point from frame
to frame. Chained so, it drifts, and a frame smeared by fast motion (a disgust's upper lip
moves 8 px a frame) puts the chain off by several pixels for good; so it only fills in where LK
has nothing, and the chain is pulled back onto the first image every frame: the chained
displacement field from the first image is refined against the first image itself by a
variational flow started from it (OpenCV's `VariationalRefinement`), at half the image's scale
and then at its own. The chain keeps the large motion, the refinement keeps it on the skin it
started on, so the frame-to-frame step need only be roughly right: OpenCV's DIS flow (medium
preset), 6 times faster than the DeepFlow it replaces.

Measured against the simulator's truth on the quick preset's mouth skin (px, mean / 95th
percentile over frames and the six eval videos): DeepFlow chained 1.78 / 6.09; refined at one
scale 1.33 / 4.85, at two 1.00 / 3.53 (seed 1's 12 videos: 1.22 / 3.77 chained, 0.78 / 2.66
refined); DIS refined at two 1.03 / 3.78 (seed 1's: 0.88 / 3.03), at three 1.15 / 4.45; LK's
surviving tracks 1.18 / 3.65 (a third lost). The fit's mouth 95th percentile (mm, the six / 12
other videos of seed 0 / seed 1's 12) went from 3.04 / 4.30 / 3.06 with DeepFlow chained to
2.94 / 4.17 / 2.97 refined, and 2.77 / 4.13 / 2.95 with DIS refined; the flow's share of a
frame in `gem3d eval bench registration` from 102 to 14 ms. A smear of 25 px in one frame is
beyond the refinement's reach with DIS (DeepFlow's step recovered it, at 6 times the time). A
flow from the first image to the current one at once, with no chain, lost the large motion
(12.3 mm).

The refinement's smoothness is 10, half OpenCV's 20. At 20 the field over a fast, large lip
motion stayed near the still skin around it: a disgust's upper lip rising 20-30 mm and a
laugh's corners moving 17 mm out and 14 up were followed by a half to two thirds, and the fit
left them 8-15 mm behind (development paper seed 272's S06_happiness, coarse mouth p95 12.25
mm; 4.73 at 10, 3.46 at 5). Over every video of the development seeds quick 261-265 and paper
271-272, 10 gave a lower coarse and dense mouth p95 on six of seven and a better worst video
on six (quick 261 8.05 -> 6.55 mm, paper 271 5.79 -> 4.05); on quick 263 the laugh whose
lower lip carries the coloured bands a motion between the fields leaves (`motion_residue`,
which the refill does not reach there) slid further with them, 10.88 -> 13.59. At 5 quick
261's videos measured worse than at 10 (coarse mouth p95 3.01 against 2.90); with 20 kept at
the halved scale the five worst videos stayed as at 20, and more iterations at 20 changed
nothing. The price: after a smeared frame the tracks come back less far (0.9 px against 0.6
in the test).

There is no forward-backward check: a smooth flow is as smooth backwards, and a patch of the
image replaced outright passed it; with a 1 px check DeepFlow's chain measured the same or
slightly worse (coarse RMS 1.540 and 1.647 mm against 1.540 and 1.638 without, on two sets of
videos) at twice the time. A point carried into the mouth's hole finds no range data there and
is dropped when lifted.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from .tracking import TrackerParams, contrast_gain, from_tracking, to_tracking, tracking_image

#: where the flow fills what LK lost, chosen on quick seeds 1 and 2 (development): the mouth
#: alone -> these, with the dense detail, coarse RMS 1.72 -> 1.67 and 1.60 -> 1.56 mm (seed 1's
#: brows 1.75 -> 1.33, eyes 1.22 -> 1.06); every region measured worse on seed 1 (1.85: the
#: forehead 1.37 -> 1.99, weak texture where the flow drifts); without the chin 1.70
FILL = ("mouth", "features", "brows", "eyes", "chin")

#: the fill regions flowed on the images with the head's motion undone, where the flow on the
#: images themselves still follows the skin. A turning head (the paper preset turns up to 28
#: degrees) carries the chin along the jaw's silhouette, and the flow slid with it: 18 mm
#: sideways at the end of development paper seed 152's S05_sadness, whose chin hardly moved.
#: Stabilized, that video's coarse RMS went 2.51 -> 1.71 mm (jaw 4.46 -> 2.93) and S04_anger's
#: 2.42 -> 1.88; before the guard below, six of eight of that seed's videos tried gained
#: 0.01-0.79, one lost 0.11, of paper seed 151's five four gained (3.03 -> 2.76 the most) and
#: one lost 0.35, and quick seed 142 (every video) went 1.519 -> 1.513 pooled; with it, quick
#: seed 124's every video 1.437 -> 1.435 (mean of the videos' RMS). Where the flow on
#: the images lost the skin, a chin opened below the reference's surface, the stabilized warp
#: is a guess and its tracks ran 16-35 mm off (quick 124's S04_happiness_transition_surprise
#: 1.90 -> 2.40 with them, 1.84 without). The mouth stays on the images themselves: stabilized
#: too, paper 152's S03_happiness went 5.06 -> 7.39 mm in coarse mouth p95. Both flows follow
#: every fill point, so the flow's box, and the mouth's tracks, are as without this (on a box
#: of the mouth's points alone they moved by up to 14 mm).
STEADY = ("chin", "brows", "eyes")


@dataclass(frozen=True)
class FlowParams:
    """Where the flow is computed, and how it is refined."""

    margin_px: float = 32.0  # the flow's box: the points' bounding box grown by this, field-0 px
    refine_alpha: float | None = 10.0  # smoothness, refined against the first image (None: off)
    refine_levels: int = 2  # scales of that refinement: halved, then the image's own
    fill: tuple[str, ...] = FILL  # the regions whose lost skin it fills; "features": the
    # feature vertices, a lost feature point then followed as skin
    steady: tuple[str, ...] = STEADY  # fill regions flowed on the images with the head's
    # motion undone (`RegistrationParams.stabilized`), whatever that says of the flow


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
    ones by the flow between consecutive images, refined against the first image: (T, m, 2),
    NaN where the frame has no texture (None) or the point has left the image.

    The images are the tracker's (`tracking_image`, in the first frame's gain), so LK and the
    flow see the same detail."""
    tracker = tracker or TrackerParams()
    out = np.full((len(textures), len(start), 2), np.nan)
    if textures[0] is None or not len(start):
        return out
    gain = contrast_gain(textures[0])
    flow = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
    margin = (params.margin_px, params.margin_px * tracker.y_scale)
    points = to_tracking(start, tracker).astype(np.float64)
    out[0] = start
    before = tracking_image(textures[0], gain, tracker)
    field = (
        None if params.refine_alpha is None else _FirstImageField(before, points, margin, params)
    )
    on = _inside(points, before.shape)  # a point that leaves the image is lost for good
    for t in range(1, len(textures)):
        if textures[t] is None:
            continue
        now = tracking_image(textures[t], gain, tracker)
        if not on.any():
            break
        box = _box(points[on], now.shape, margin)
        step = flow.calc(np.ascontiguousarray(before[box]), np.ascontiguousarray(now[box]), None)
        if field is None:
            points += _sampled(step, points, box)
        else:
            points = field.moved(step, box, now)
        on &= _inside(points, now.shape)
        out[t, on] = from_tracking(points[on], tracker)
        before = now
    return out


class _FirstImageField:
    """The displacement field (h, w, 2) from the first image to the current one over a fixed
    box around the starting points, grown by twice the flow's margin: each frame's flow is
    composed onto it, then it is refined against the first image, coarse to fine (a wrong
    chain, smeared by fast motion, is several pixels off), on the current image's box moved
    by the points' median motion (the head may carry them off the first one's)."""

    def __init__(
        self, first: np.ndarray, start: np.ndarray, margin: tuple[float, float], params: FlowParams
    ):
        self.start = start
        self.box = _box(start, first.shape, (2 * margin[0], 2 * margin[1]))
        self.first = np.ascontiguousarray(first[self.box], np.float32)
        h, w = self.first.shape
        self.grid = np.stack(np.meshgrid(np.arange(w), np.arange(h)), axis=2).astype(np.float32)
        self.field = np.zeros((h, w, 2), np.float32)
        self.scales = [2**k for k in reversed(range(params.refine_levels))]
        self.variational = cv2.VariationalRefinement_create()
        self.variational.setAlpha(params.refine_alpha)

    def moved(self, step: np.ndarray, box: tuple, now: np.ndarray) -> np.ndarray:
        """The starting points (m, 2) in the current image `now`, after the flow `step` from
        the last image, computed over `box`."""
        offset = np.float32([self.box[1].start - box[1].start, self.box[0].start - box[0].start])
        at = self.grid + self.field + offset  # the field's pixels in the last image, box coords
        self.field += cv2.remap(step, at, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        shift = np.round(np.median(_sampled(self.field, self.start, self.box), axis=0))
        h, w = self.first.shape
        centre = (
            self.box[1].start + (w - 1) / 2 + shift[0],
            self.box[0].start + (h - 1) / 2 + shift[1],
        )
        current = cv2.getRectSubPix(now, (w, h), centre).astype(np.float32)  # edges replicated
        self.field -= shift.astype(np.float32)
        for scale in self.scales:
            self.field = self._refined(current, scale)
        self.field += shift.astype(np.float32)
        return self.start + _sampled(self.field, self.start, self.box)

    def _refined(self, current: np.ndarray, scale: int) -> np.ndarray:
        """The field refined on the first and `current` images shrunk by `scale`."""
        h, w = self.first.shape
        if scale == 1:
            first, field = self.first, self.field
        else:
            size = (max(w // scale, 8), max(h // scale, 8))
            first = cv2.resize(self.first, size, interpolation=cv2.INTER_AREA)
            current = cv2.resize(current, size, interpolation=cv2.INTER_AREA)
            shrink = np.float32([size[0] / w, size[1] / h])
            field = cv2.resize(self.field, size, interpolation=cv2.INTER_LINEAR) * shrink
        u, v = self.variational.calcUV(
            first, current, np.ascontiguousarray(field[..., 0]), np.ascontiguousarray(field[..., 1])
        )
        field = np.dstack([u, v])
        if scale == 1:
            return field
        return cv2.resize(field, (w, h), interpolation=cv2.INTER_LINEAR) / shrink
