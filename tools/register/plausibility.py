"""Are a scan's landmarks a face's feature points, in the right order? Checked before the fit.

Each frame's landmarks are aligned to the generic model's feature points (its coarse feature
vertices, head frame, mm) by a similarity (rotation, uniform scale, translation; no
reflection, so a set with left and right swapped does not align). Wrong sets align badly: the
residual (RMS over the points found, in the model's mm) of a correct set is about the spread
of real faces around the generic one, that of a set in another order several times more. And
the similarity's scale is the face's size against the model's, which does not change in one
video: a frame whose scale leaves the video's median is a landmark file of another scan, or of
another unit.

Calibration (tests/tools/register/test_plausibility.py checks it again). Correct sets: the
real head scan of the tests (its iBUG-68 LJSON mapped to the 22) 8.3 mm; 354 frames of
synthetic landmarks-layout scans (three subjects, six expressions, their peaks included)
2.5-10.2 mm, median 4.2. Wrong sets: the real set shuffled (1000 permutations) 41.0 mm at the
fewest, 48.2 median; read in its LJSON file's order as if iBUG's 37.5; off by one index 36.8;
left and right swapped 19.7; one pair swapped 9-26 (mouth corners 16.8, a brow's ends 15.9,
an eye's corners 12.1, the lips 9.2: the last two lie within what correct sets vary by and
are not told apart). `RESIDUAL_MM` lies between the worst correct set (10.2) and the nearest
wrong whole-set mistake (the mirror, 19.7). Scales: a synthetic frame's departs from its
neighbours' median by 1.9% at most (expressions move the points); `SCALE_JUMP` is five times
that, below the spread of head sizes between people.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gem3d.tools.face.pose import umeyama
from gem3d.tools.face.topology import FaceModel

RESIDUAL_MM = 14.0  # similarity residual (RMS, mm) above which a landmark set is implausible
SCALE_JUMP = 0.10  # relative departure from the neighbour frames' median scale that flags one
NEIGHBOURS = 2  # plausible frames on each side whose median scale a frame is compared with
MIN_POINTS = 6  # fewer landmarks found than this: nothing to judge (the fit flags the frame)


@dataclass(frozen=True)
class Alignment:
    """A landmark set's similarity onto the model's feature points."""

    residual_mm: float  # RMS over the points found, in the model's mm (NaN: too few)
    scale: float  # model size / landmark size (1 for a face of the model's size in mm)
    n_points: int


def align(landmarks: np.ndarray, model: FaceModel) -> Alignment:
    """The similarity of one frame's feature points (L, 3), NaN where missing, onto the
    model's feature vertices (`FaceModel.coarse_features`, same order)."""
    target = np.asarray(model.coarse_vertices, np.float64)[model.coarse_features]
    points = np.asarray(landmarks, np.float64)
    found = np.isfinite(points).all(axis=1)
    if found.sum() < MIN_POINTS:
        return Alignment(float("nan"), float("nan"), int(found.sum()))
    scale, R, t = umeyama(points[found], target[found])
    moved = scale * points[found] @ R.T + t
    rms = float(np.sqrt(((moved - target[found]) ** 2).sum(axis=1).mean()))
    return Alignment(rms, scale, int(found.sum()))


def implausible_frames(
    landmarks: np.ndarray,
    model: FaceModel,
    residual_mm: float = RESIDUAL_MM,
    scale_jump: float = SCALE_JUMP,
) -> dict[int, str]:
    """Frames whose landmarks (T, L, 3) are not a plausible face: {frame: why}. A residual
    above `residual_mm`, or a scale more than `scale_jump` from the median of its
    `NEIGHBOURS` plausible frames on each side (expressions change the scale slowly)."""
    alignments = [align(frame, model) for frame in np.asarray(landmarks)]
    out: dict[int, str] = {}
    for t, a in enumerate(alignments):
        if a.residual_mm > residual_mm:
            out[t] = (
                f"landmarks {a.residual_mm:.1f} mm RMS from the generic model's feature points "
                f"after a similarity (plausible: up to {residual_mm:g}): wrong order or "
                "convention?"
            )
    scales = np.array([a.scale for a in alignments])
    usable = np.flatnonzero(np.isfinite(scales) & ~np.isin(np.arange(len(scales)), list(out)))
    for k, t in enumerate(usable):
        near = np.delete(usable[max(0, k - NEIGHBOURS) : k + NEIGHBOURS + 1], min(k, NEIGHBOURS))
        if len(near) == 0:
            continue
        jump = scales[t] / float(np.median(scales[near])) - 1.0
        if abs(jump) > scale_jump:
            out[int(t)] = (
                f"landmarks' scale {100 * jump:+.0f}% from their neighbour frames' (plausible: "
                f"within {100 * scale_jump:g}%): another scan's landmarks, or another unit?"
            )
    return dict(sorted(out.items()))
