"""Skin points tracked through the texture: correspondence between the 22 feature points.

The range data fix where the skin is along its normal, not where it slid: between the
feature points a fit can only spread their motion smoothly, and a brow raise or a smile moves
skin tangentially. Every coarse vertex the camera sees squarely on the reference frame is
followed through the texture by the feature tracker (pyramidal Lucas-Kanade, forward-backward
checked), rejected where its image motion disagrees with its mesh neighbours' (a track caught
on a neighbouring edge or drifting on weak texture), and lifted onto each frame's range
surface: a soft target for the fit, weaker than a feature point. Skin the stripes never reach
(a mouth corner's shadow) keeps its track's line of sight instead: with no range data and no
track it had nothing to follow a laugh's corners by.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from gem3d.tools.capture.rig import PinholeIntrinsics


@dataclass(frozen=True)
class SkinTrackingParams:
    """Which vertices are tracked and which tracks are kept."""

    min_facing: float = 0.3  # cosine between a vertex's normal and its line of sight
    neighbour_px: float = 3.0  # largest disagreement with the neighbours' median motion
    min_neighbours: int = 3  # tracked neighbours needed to judge a track


class SkinTracks(NamedTuple):
    """Skin of a mesh tracked through a video's texture, camera frame, (T, V, 3) each, NaN
    rows where none: `points` lifted onto each frame's range surface, and for skin the
    stripes did not reach (a mouth corner's shadow, a lip moving too fast to decode) the
    unit `sights` through its tracked pixel, which still say where across that line the skin
    is."""

    points: np.ndarray
    sights: np.ndarray

    @classmethod
    def none(cls, shape: tuple[int, ...]) -> SkinTracks:
        """No skin tracked: every row NaN, of `shape` (T, V, 3)."""
        return cls(np.full(shape, np.nan), np.full(shape, np.nan))


def facing_camera(vertices: np.ndarray, normals: np.ndarray, min_facing: float) -> np.ndarray:
    """Vertices (n, 3), camera frame, whose normals face the camera by at least `min_facing`."""
    sight = -vertices / np.linalg.norm(vertices, axis=1, keepdims=True)
    return (normals * sight).sum(axis=1) > min_facing


def ring2(adjacency: sp.csr_matrix) -> np.ndarray:
    """Each vertex's neighbours up to two edges away (itself excluded): (n, k) indices,
    padded with -1."""
    a = (adjacency != 0).astype(np.int32)
    two = (a @ a + a).tocsr()
    rings = [np.setdiff1d(two[i].indices, [i]) for i in range(two.shape[0])]
    out = np.full((len(rings), max(map(len, rings))), -1)
    for i, ring in enumerate(rings):
        out[i, : len(ring)] = ring
    return out


def neighbour_outliers(
    motion: np.ndarray, neighbours: np.ndarray, max_px: float, min_count: int
) -> np.ndarray:
    """Rows of `motion` (n, 2), NaN where untracked, farther than `max_px` from the median
    motion of their tracked neighbours (`ring2` rows)."""
    padded = np.vstack([motion, np.full((1, 2), np.nan)])  # index -1: no neighbour
    around = padded[neighbours]  # (n, k, 2)
    counted = np.isfinite(around).all(axis=2).sum(axis=1)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # vertices with no tracked neighbour
        median = np.nanmedian(around, axis=1)
    far = np.linalg.norm(motion - median, axis=1) > max_px
    return np.isfinite(motion).all(axis=1) & (counted >= min_count) & far


def track_skin(
    track: Callable[[np.ndarray], np.ndarray],
    surfaces: Sequence,
    intrinsics: PinholeIntrinsics,
    reference: np.ndarray,
    normals: np.ndarray,
    ref: int,
    adjacency: sp.csr_matrix,
    skip: np.ndarray,
    params: SkinTrackingParams = SkinTrackingParams(),
    sighted: np.ndarray | None = None,
) -> SkinTracks:
    """The skin of the reference frame's mesh (n, 3), camera frame: each vertex seen squarely
    at frame `ref` and on its surface there followed through the texture and lifted onto each
    frame's surface (objects with `point_at(pixels)`, or None); NaN where untracked, rejected,
    off the surface or `skip` (the feature points, tracked on their own). The `sighted`
    vertices (n,) bool (default none) are followed as lines of sight where a frame's surface
    has no point at their tracked pixel, and those the surface missed at `ref` are tracked
    too: a lip moving fast along the stripes leaves the range data with holes for a few
    frames (the decoder matches fewer of its boundaries), and its skin tracks, lost there,
    left a disgust's rising upper lip 8-11 mm behind. Those missed at `ref` do not count as
    the others' neighbours, so the others' tracks are kept or rejected as without them.
    `track` follows pixels (m, 2) of frame `ref` through frames ref.. (T - ref, m, 2), NaN
    where lost."""
    targets, sights = SkinTracks.none((len(surfaces), *reference.shape))
    start = intrinsics.project(reference)
    seen = np.isfinite(surfaces[ref].point_at(start)).all(axis=1)  # by the scanner, at `ref`
    sighted = np.zeros(len(reference), bool) if sighted is None else sighted
    facing = facing_camera(reference, normals, params.min_facing) & ~skip
    chosen = np.flatnonzero(facing & (seen | sighted))
    missed = facing & sighted & ~seen
    min_count = params.min_neighbours
    if len(chosen) == 0:
        return SkinTracks(targets, sights)
    tracked = track(start[chosen])
    neighbours = ring2(adjacency)
    for k, t in enumerate(range(ref, len(surfaces))):
        if surfaces[t] is None:
            continue
        motion = np.full((len(reference), 2), np.nan)
        motion[chosen] = tracked[k] - start[chosen]
        judged = np.where(seen[:, None], motion, np.nan)  # the surface's skin among itself
        outliers = neighbour_outliers(judged, neighbours, params.neighbour_px, min_count)
        if missed.any():  # the skin it missed, among all
            outliers[missed] = neighbour_outliers(
                motion, neighbours, params.neighbour_px, min_count
            )[missed]
        motion[outliers] = np.nan
        keep = chosen[np.isfinite(motion[chosen]).all(axis=1)]
        pixels = start[keep] + motion[keep]
        targets[t, keep] = surfaces[t].point_at(pixels)
        unlifted = ~np.isfinite(targets[t, keep]).all(axis=1) & sighted[keep]
        sights[t, keep[unlifted]] = intrinsics.pixel_directions(pixels[unlifted])
    return SkinTracks(targets, sights)
