"""Rigid head motion from the measured surface: point-to-plane ICP of the reference frame's
least-deforming skin (forehead and nose) onto a later frame's range surface.

Nine fitted rigid vertices carry the fit's own errors into the pose; a few hundred skin
points matched to the measured surface do not, and they give the per-frame fit a prior that
is already where the head is.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from scipy.spatial.transform import Rotation

ITERATIONS = 8
OUTLIER_SIGMAS = 3.0  # residuals beyond this many robust sigmas (expression, holes) are dropped
MIN_MATCHES = 30
CONVERGED = 1e-3  # step norm (radians and mm): 0.06 degrees, 1 micrometre


class MatchedSurface(Protocol):
    def project_onto(self, points: np.ndarray) -> np.ndarray: ...


def surface_icp(
    points: np.ndarray,
    normals: np.ndarray,
    surface: MatchedSurface,
    rotation: np.ndarray,
    translation: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The rigid motion (R, t) taking skin points (n, 3) with unit normals (n, 3) onto the
    surface, refined from (rotation, translation); returned unchanged if too few points
    match. Each step minimises sum_i w_i (n_i . (R x_i + t - p_i))^2, linearised in R."""
    R, t = np.asarray(rotation, float).copy(), np.asarray(translation, float).copy()
    for _ in range(ITERATIONS):
        x, n, residual = _plane_residuals(points, normals, surface, R, t)
        ok = np.isfinite(residual)
        if ok.sum() < MIN_MATCHES:
            break
        # robust spread about the median: skin an expression pushed out sits on one side
        offset = np.abs(np.where(ok, residual, np.inf) - np.median(residual[ok]))
        sigma = 1.4826 * np.median(offset[ok]) + 0.05
        keep = ok & (offset <= OUTLIER_SIGMAS * sigma)
        A = np.hstack([np.cross(x[keep], n[keep]), n[keep]])
        step, *_ = np.linalg.lstsq(A, -residual[keep], rcond=None)
        dR = Rotation.from_rotvec(step[:3]).as_matrix()
        R, t = dR @ R, dR @ t + step[3:]
        if np.linalg.norm(step) < CONVERGED:
            break
    return R, t


def surface_misfit(
    points: np.ndarray,
    normals: np.ndarray,
    surface: MatchedSurface,
    rotation: np.ndarray,
    translation: np.ndarray,
) -> float:
    """How far the skin points (n, 3) with unit normals (n, 3), moved by (rotation,
    translation), lie from the surface: the median point-to-plane distance of those matched,
    over the share matched (a motion that slid the skin off the face matches fewer); inf if
    fewer than `MIN_MATCHES` match."""
    residual = _plane_residuals(points, normals, surface, rotation, translation)[2]
    ok = np.isfinite(residual)
    if ok.sum() < MIN_MATCHES:
        return np.inf
    return float(np.median(np.abs(residual[ok])) / ok.mean())


def _plane_residuals(
    points: np.ndarray,
    normals: np.ndarray,
    surface: MatchedSurface,
    rotation: np.ndarray,
    translation: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The moved points (n, 3) and normals (n, 3), and each point's signed distance (n,) to
    the tangent plane at its matched surface point (NaN where none matched)."""
    R = np.asarray(rotation)
    x, n = points @ R.T + translation, normals @ R.T
    return x, n, ((x - surface.project_onto(x)) * n).sum(axis=1)
