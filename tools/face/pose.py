"""Rigid head pose: a robust, weighted Kabsch fit of the rigid vertices."""

from __future__ import annotations

import numpy as np

OUTLIER_FACTOR = 2.5  # residuals above this x the median are down-weighted to zero
ITERATIONS = 4


def weighted_kabsch(
    source: np.ndarray, target: np.ndarray, weights: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Rotation R (3, 3) and translation t (3,) minimising sum w |R source + t - target|^2."""
    w = weights / weights.sum()
    ms, mt = w @ source, w @ target
    H = (source - ms).T @ ((target - mt) * w[:, None])
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return R, mt - R @ ms


def rigid_align(
    source: np.ndarray, target: np.ndarray, weights: np.ndarray | None = None
) -> np.ndarray:
    """Source points (n, 3) moved by the weighted least-squares rotation+translation onto target."""
    w = np.ones(len(source)) if weights is None else np.asarray(weights, float)
    R, t = weighted_kabsch(source, target, w)
    return source @ R.T + t


def umeyama(source: np.ndarray, target: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Similarity (scale, R, t) minimising |s R source + t - target|^2, points (n, 3)."""
    ms, mt = source.mean(axis=0), target.mean(axis=0)
    a, b = source - ms, target - mt
    U, S, Vt = np.linalg.svd(b.T @ a / len(a))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    s = float(np.trace(np.diag(S) @ D) / (a**2).sum(axis=1).mean())
    return s, R, mt - s * R @ ms


def robust_rigid_fit(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pose mapping source points (n, 3) onto target (n, 3), outliers rejected iteratively."""
    ok = np.isfinite(target).all(axis=1)
    weights = ok.astype(float)
    target = np.where(ok[:, None], target, 0.0)
    R, t = weighted_kabsch(source, target, weights)
    for _ in range(ITERATIONS):
        residual = np.linalg.norm(source @ R.T + t - target, axis=1)
        scale = np.median(residual[ok]) + 1e-6
        weights = ok * (residual <= OUTLIER_FACTOR * scale)
        if weights.sum() < 3:
            break
        R, t = weighted_kabsch(source, target, weights)
    return R, t
