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

from .pose import robust_rigid_fit
from .rig import PinholeIntrinsics

MIN_POINTS = 6  # points found in 3D in both frames for a rigid motion


class LiftingSurface(Protocol):
    def point_at(self, pixels: np.ndarray) -> np.ndarray: ...


def rigid_predictor(surfaces: Sequence[LiftingSurface | None], intrinsics: PinholeIntrinsics):
    """A `tracking.Predictor` for a video whose frame t has range surface ``surfaces[t]``
    (None: no geometry) seen by the camera `intrinsics` (field-0 pixels)."""

    def predict(history: list[np.ndarray], now: np.ndarray) -> np.ndarray:
        t = len(history)
        out = np.full(now.shape, np.nan)
        if t >= len(surfaces) or surfaces[t] is None:
            return out
        lost = np.flatnonzero(~np.isfinite(now).all(axis=1))
        motions: dict[int, tuple[np.ndarray, np.ndarray] | None] = {}
        for j in lost:
            k = _last_found_with_geometry(history, surfaces, j)
            if k is None:
                continue
            if k not in motions:
                motions[k] = _rigid_motion(surfaces[k], history[k], surfaces[t], now)
            x = surfaces[k].point_at(history[k][j][None])[0]
            if motions[k] is not None and np.isfinite(x).all():
                R, tr = motions[k]
                out[j] = intrinsics.project((R @ x + tr)[None])[0]
        return out

    return predict


def _last_found_with_geometry(history, surfaces, j: int) -> int | None:
    for k in range(len(history) - 1, -1, -1):
        if surfaces[k] is not None and np.isfinite(history[k][j]).all():
            return k
    return None


def _rigid_motion(surface_a, points_a, surface_b, points_b):
    """Robust rigid motion (R, t) of the points found in both frames, lifted; None if too few."""
    both = np.flatnonzero(np.isfinite(points_a).all(axis=1) & np.isfinite(points_b).all(axis=1))
    if len(both) < MIN_POINTS:
        return None
    a, b = surface_a.point_at(points_a[both]), surface_b.point_at(points_b[both])
    ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    if ok.sum() < MIN_POINTS:
        return None
    return robust_rigid_fit(a[ok], b[ok])
