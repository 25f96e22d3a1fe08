"""A feature point's pull when its depth is the range surface's at its pixel.

A point's image position is tracked; its depth is the range surface's at that pixel, which
the vertex's own tangent plane already draws it onto where it faces the camera, and which is
another surface's where it does not (the nose's underside, seen edge-on, takes the upper
lip's depth behind it). So the pull is whole across the point's line of sight and only a
share of it along. Where nothing gives a depth (skin the stripes missed, the mouth's corners
seen as the opening's ends) the pull is across the line alone.
"""

from __future__ import annotations

import numpy as np


def sight_pull(points: np.ndarray, depth_share: float) -> np.ndarray:
    """Pulls (n, 3, 3) toward points (n, 3, camera frame, the camera at the origin): whole
    across each one's line of sight, `depth_share` of it along (1: the identity)."""
    sight = points / np.linalg.norm(points, axis=1, keepdims=True)
    along = sight[:, :, None] * sight[:, None, :]
    return np.eye(3) - (1.0 - depth_share) * along


def nearest_on_sights(sights: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The points (n, 3) on the lines of sight through the camera centre with unit
    directions `sights` (n, 3) (NaN rows: none) nearest to `points` (n, 3)."""
    return sights * (sights * points).sum(axis=1, keepdims=True)


def across_lines(directions: np.ndarray) -> np.ndarray:
    """Pulls (n, 3, 3) across the lines along unit `directions` (n, 3), free along them."""
    return np.eye(3) - directions[:, :, None] * directions[:, None, :]
