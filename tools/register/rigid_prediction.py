"""Where a lost feature point is, from the head's rigid motion seen in 3D.

The tracker re-tests a lost point at a predicted position. An affine map of the image points
tracked then and now is planar: when the head turns, the nose tip, which stands 30 mm in front
of the eyes, moves apart from them in the image (a 15 degree turn puts it 15 px off), and the
test fails there. With range data the points are lifted onto each frame's surface, the rigid
motion of the points tracked in both frames is fitted robustly (expressions move some of them),
and the lost point's 3D position when it was last found is moved by it and projected.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from gem3d.tools.capture.rig import PinholeIntrinsics
from gem3d.tools.face.pose import robust_rigid_fit

MIN_POINTS = 6  # points found in 3D in both frames for a rigid motion


class LiftingSurface(Protocol):
    def point_at(self, pixels: np.ndarray) -> np.ndarray: ...


def rigid_predictor(surfaces: Sequence[LiftingSurface | None], intrinsics: PinholeIntrinsics):
    """A `tracking.Predictor` for a video whose frame t has range surface ``surfaces[t]``
    (None: no geometry) seen by the camera `intrinsics` (the pixels the points are in)."""
    lifted: dict[int, np.ndarray] = {}  # each earlier frame's points in 3D, lifted once

    def lift(k: int, points: np.ndarray) -> np.ndarray:
        if k not in lifted:
            found = np.isfinite(points).all(axis=1)
            lifted[k] = np.full((len(points), 3), np.nan)
            if found.any():
                lifted[k][found] = surfaces[k].point_at(points[found])
        return lifted[k]

    def predict(history: list[np.ndarray], now: np.ndarray) -> np.ndarray:
        t = len(history)
        out = np.full(now.shape, np.nan)
        if t >= len(surfaces) or surfaces[t] is None:
            return out
        found = np.isfinite(now).all(axis=1)
        current = np.full((len(now), 3), np.nan)
        current[found] = surfaces[t].point_at(now[found])
        motions: dict[int, tuple[np.ndarray, np.ndarray] | None] = {}
        for j in np.flatnonzero(~found):
            k = _last_found_with_geometry(history, surfaces, j)
            if k is None:
                continue
            then = lift(k, history[k])
            if k not in motions:
                motions[k] = _rigid_motion(then, current)
            if motions[k] is not None and np.isfinite(then[j]).all():
                R, tr = motions[k]
                out[j] = intrinsics.project((R @ then[j] + tr)[None])[0]
        return out

    return predict


def _last_found_with_geometry(history, surfaces, j: int) -> int | None:
    for k in range(len(history) - 1, -1, -1):
        if surfaces[k] is not None and np.isfinite(history[k][j]).all():
            return k
    return None


def _rigid_motion(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Robust rigid motion (R, t) of the points (n, 3) found in both frames; None if too few."""
    both = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    if both.sum() < MIN_POINTS:
        return None
    return robust_rigid_fit(a[both], b[both])
