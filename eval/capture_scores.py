"""Accuracy of the structured-light decoder against the capture simulator's ground truth.

Scored over *every* stripe boundary visible in the truth, not only the decoded ones:

- a visible boundary is where the true stripe index changes between two horizontally
  adjacent pixels of the reference field that are both lit and on one continuous
  surface, which goes on for ``margin_px`` more pixels on both sides
  (:func:`visible_boundaries`; the others are "visible but not interior"); its true
  position is where the true projector column crosses the boundary's column;
- each interior visible boundary is **correct** if a decoded point of its row with its
  index lies within ``tolerance_px`` of it, **wrong** if a decoded point with another
  index lies there (and none with its own), else **rejected** (found and refused, or
  never found): the three shares sum to 1;
- a decoded point is a **wrong point** unless it sits on a true boundary (interior or
  not) of its own index; wrong points near no true boundary are **spurious**;
  ``wrong_share`` is the number of wrong points over the interior visible count (a
  decoded point on a non-interior boundary with the right index is fine);
- depth error: decoded z minus the true surface's z on the same camera ray (the
  reference depth interpolated along the row; across a depth edge, that of the nearer
  pixel), over correct points ("RMS", "p95"), and over every decoded point that has a
  true surface under it ("all").

The reference field is the decoder's geometry (see :mod:`gem3d.tools.capture.decode`): the mean
of the two field meshes, row ``r`` at frame row ``2 r + 0.5``, i.e. field-0 coordinate
``y = r + 0.25``.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from gem3d.tools.capture.decode import Decoder, DecoderParams
from gem3d.tools.capture.field_sim import CaptureTruth, FieldTruth
from gem3d.tools.capture.rig import Rig
from gem3d.tools.face.point_triangle import point_triangle_distance

__all__ = [
    "FrameScore",
    "VisibleBoundaries",
    "evaluate_video",
    "score_frame",
    "summarize",
    "visible_boundaries",
]


@dataclass(frozen=True)
class VisibleBoundaries:
    """True stripe boundaries of one field, sorted by row then x.

    Attributes
    ----------
    row : ndarray of shape (n,), int32
    x : ndarray of shape (n,), float64
        Sub-pixel column of the boundary (where the true column crosses it).
    index : ndarray of shape (n,), int64
        Absolute boundary index (between stripes ``index`` and ``index + 1``).
    interior : ndarray of shape (n,), bool
        The lit surface goes on ``margin_px`` pixels beyond the boundary on both sides:
        the boundaries scored (the others are where decoding them is a bonus).
    """

    row: np.ndarray
    x: np.ndarray
    index: np.ndarray
    interior: np.ndarray

    def __len__(self) -> int:
        return len(self.x)


def visible_boundaries(
    rig: Rig,
    truth: FieldTruth,
    margin_px: int = 2,
    continuity_mm: float = 5.0,
    max_jump: int = 4,
) -> VisibleBoundaries:
    """Boundaries visible in a field's truth, per row.

    Parameters
    ----------
    rig : Rig
    truth : FieldTruth
        Usually ``CaptureTruth.reference``.
    margin_px : int
        A boundary is ``interior`` if the lit, continuous surface extends this many
        pixels beyond the two pixels straddling it on each side, so that both
        neighbouring stripes are seen (a stripe's colour cannot be told from one blurred
        pixel at the edge of a shadow or of the object), and (if > 0) to the rows above
        and below (a row at an object's top or bottom edge mixes a field that sees it
        and one that does not).  0: every change of stripe between two lit pixels is
        interior.
    continuity_mm : float
        Two neighbouring pixels are on one continuous surface if their depths differ by
        less than this.
    max_jump : int
        Neighbouring pixels whose stripes differ by more than this are not taken as one
        surface (an occlusion edge).

    Returns
    -------
    VisibleBoundaries
        Every change of stripe between two lit pixels of one surface, flagged interior
        or not.
    """
    w = float(rig.stripe_width_px)
    count = rig.window_count
    col, depth = truth.column.astype(np.float64), truth.depth.astype(np.float64)
    c0, c1 = col[:, :-1], col[:, 1:]
    with np.errstate(invalid="ignore"):
        link = truth.lit[:, :-1] & truth.lit[:, 1:]
        link &= np.abs(depth[:, 1:] - depth[:, :-1]) < continuity_mm  # pixel j to j + 1
    inner = link.copy()
    for m in range(1, margin_px + 1):  # links j - m .. j + m must all hold
        inner[:, m:] &= link[:, :-m]
        inner[:, :-m] &= link[:, m:]
        inner[:, :m] = False
        inner[:, -m:] = False
    if margin_px > 0:  # and the rows above and below (each row mixes two fields' rows)
        with np.errstate(invalid="ignore"):
            up = link[1:] & (np.abs(depth[1:, :-1] - depth[:-1, :-1]) < continuity_mm)
        inner[1:] &= up
        inner[:-1] &= up
        inner[[0, -1]] = False
    s0 = np.floor((np.where(link, c0, 0.0) + 0.5) / w)
    s1 = np.floor((np.where(link, c1, 0.0) + 0.5) / w)
    lo, hi = np.minimum(s0, s1), np.maximum(s0, s1)
    ok = link & (hi > lo) & (hi - lo <= max_jump)
    rows, cols, idx, interior = [], [], [], []
    for step in range(max_jump):
        b = lo + step  # boundary between relative stripes b and b + 1
        sel = ok & (b < hi) & (b >= 0) & (b + 1 <= count - 1)
        r, j = np.nonzero(sel)
        bc = (b[r, j] + 1) * w - 0.5
        a0, a1 = c0[r, j], c1[r, j]
        rows.append(r)
        cols.append(j + (bc - a0) / (a1 - a0))
        idx.append(b[r, j].astype(np.int64) + rig.window_start)
        interior.append(inner[r, j])
    row = np.concatenate(rows).astype(np.int32)
    x = np.concatenate(cols)
    order = np.lexsort((x, row))
    return VisibleBoundaries(
        row[order], x[order], np.concatenate(idx)[order], np.concatenate(interior)[order]
    )


@dataclass(frozen=True)
class FrameScore:
    """Scores of one decoded frame against its truth.

    Attributes
    ----------
    n_visible, n_correct, n_wrong, n_rejected : int
        Over the interior visible boundaries (``n_correct + n_wrong + n_rejected ==
        n_visible``).
    n_spurious : int
        Decoded points with a wrong index that are near no true boundary of their row.
    n_wrong_points : int
        Decoded points whose index is not that of the true boundary they sit on,
        anywhere (interior or not), plus the spurious ones.
    n_decoded : int
    depth_error : ndarray of shape (m,), float64
        Decoded minus true z of the correctly decoded points, mm.
    depth_error_all : ndarray of shape (m2,), float64
        The same for every decoded point with a true surface under it.
    surface_distance : ndarray of shape (m3,), float64
        Distance of every correctly decoded point to the true surface (the reference
        depth map as a mesh of its pixels' points), mm: unlike the depth error along the
        ray, it does not count a point placed a pixel across an object's outline, on
        the surface it belongs to, as an error of the depth difference there.
    """

    n_visible: int
    n_correct: int
    n_wrong: int
    n_rejected: int
    n_spurious: int
    n_wrong_points: int
    n_decoded: int
    depth_error: np.ndarray
    depth_error_all: np.ndarray
    surface_distance: np.ndarray


def score_frame(
    rig: Rig,
    truth: FieldTruth,
    pixels: np.ndarray,
    points: np.ndarray,
    boundary: np.ndarray,
    tolerance_px: float = 3.0,
    visible: VisibleBoundaries | None = None,
) -> FrameScore:
    """Score one decoded frame (see the module docstring).

    Parameters
    ----------
    rig : Rig
    truth : FieldTruth
        The reference field truth (``CaptureTruth.reference``).
    pixels : ndarray of shape (n, 2)
        Decoded image positions, field-0 coordinates (``y = r + 0.25``).
    points : ndarray of shape (n, 3)
        Decoded camera-frame points, mm.
    boundary : ndarray of shape (n,)
        Decoded boundary indices.
    tolerance_px : float
        Largest distance along the row between a decoded point and the true boundary
        it is matched to.  3 px: where the light is grazing, stripes are tens of pixels
        wide and a boundary's position is uncertain by a pixel or two (the depth error
        counts it); boundaries of adjacent index are 4 px apart at the narrowest.
    visible : VisibleBoundaries, optional
        Precomputed :func:`visible_boundaries` of ``truth``.

    Returns
    -------
    FrameScore
    """
    vis = visible if visible is not None else visible_boundaries(rig, truth)
    px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    idx = np.asarray(boundary, dtype=np.int64).ravel()
    row = np.rint(px[:, 1] - truth.frame_row_offset / 2.0).astype(np.int64)
    h = truth.depth.shape[0]
    # 1. each decoded point: a true boundary of its row with its index, within tolerance?
    key_vis = vis.row.astype(np.int64) * 10_000 + vis.index
    order = np.lexsort((vis.x, key_vis))
    key_sorted = key_vis[order]
    key_dec = row * 10_000 + idx
    lo = np.searchsorted(key_sorted, key_dec, "left")
    hi = np.searchsorted(key_sorted, key_dec, "right")
    matched = np.full(len(idx), -1, np.int64)
    best = np.full(len(idx), np.inf)
    for step in range(int(np.max(hi - lo, initial=0))):  # a row crosses a boundary ~once
        has = lo + step < hi
        cand = order[np.minimum(lo + step, len(order) - 1)] if len(order) else lo
        d = np.where(has, np.abs(vis.x[cand] - px[:, 0]) if len(order) else np.inf, np.inf)
        better = (d < best) & (d <= tolerance_px)
        matched[better], best[better] = cand[better], d[better]
    correct = np.zeros(len(vis), bool)
    correct[matched[matched >= 0]] = True
    # 2. the others: on a true boundary (wrong index) or near none (spurious)
    wrong = np.zeros(len(vis), bool)
    starts = np.searchsorted(vis.row, np.arange(h + 1))
    n_spurious = 0
    for k in np.flatnonzero(matched < 0):
        r = row[k]
        a, b = (starts[r], starts[r + 1]) if 0 <= r < h else (0, 0)
        d = np.abs(vis.x[a:b] - px[k, 0])
        if b > a and d.min() <= tolerance_px:
            wrong[a + int(np.argmin(d))] = True
        else:
            n_spurious += 1
    wrong &= ~correct
    inner = vis.interior
    n_correct = int(np.count_nonzero(correct & inner))
    n_wrong = int(np.count_nonzero(wrong & inner))
    true_z = _true_depth(truth, row, px[:, 0])
    err_all = pts[:, 2] - true_z
    good = (matched >= 0) & np.isfinite(err_all)
    return FrameScore(
        n_visible=int(np.count_nonzero(inner)),
        n_correct=n_correct,
        n_wrong=n_wrong,
        n_rejected=int(np.count_nonzero(inner)) - n_correct - n_wrong,
        n_spurious=n_spurious,
        n_wrong_points=int(np.count_nonzero(matched < 0)),
        n_decoded=len(idx),
        depth_error=err_all[good],
        depth_error_all=err_all[np.isfinite(err_all)],
        surface_distance=_surface_distance(rig, truth, pts[matched >= 0], px[matched >= 0]),
    )


def _true_depth(
    truth: FieldTruth, row: np.ndarray, x: np.ndarray, continuity_mm: float = 5.0
) -> np.ndarray:
    """True z at sub-pixel column ``x`` of ``row``.

    Linear between the two pixel centres on either side if they are on one surface;
    across a depth edge, the nearer pixel's depth (the edge is somewhere in between).
    """
    h, w = truth.depth.shape
    j0 = np.floor(x).astype(np.int64)
    ok = (row >= 0) & (row < h) & (j0 >= 0) & (j0 + 1 < w)
    r, j = np.where(ok, row, 0), np.where(ok, j0, 0)
    a = x - j0
    z0, z1 = truth.depth[r, j].astype(np.float64), truth.depth[r, j + 1].astype(np.float64)
    with np.errstate(invalid="ignore"):
        smooth = np.abs(z1 - z0) < continuity_mm
    z = np.where(smooth, (1 - a) * z0 + a * z1, np.where(a < 0.5, z0, z1))
    return np.where(ok, z, np.nan)


def _surface_distance(
    rig: Rig,
    truth: FieldTruth,
    points: np.ndarray,
    pixels: np.ndarray,
    half_width: int = 3,
    continuity_mm: float = 5.0,
) -> np.ndarray:
    """Distance of points to the true surface near their pixels, mm (NaN: none near).

    The surface is the reference depth map's pixel points joined into triangles over
    ``(2 half_width) x 2`` pixel cells around each point (cells whose corners are all on
    one continuous surface).
    """
    h, w = truth.depth.shape
    n = len(points)
    if n == 0:
        return np.zeros(0)
    intr = rig.camera_field(0)
    y_of_row = truth.frame_row_offset / 2.0  # field-0 y of reference row 0
    r0 = np.rint(pixels[:, 1] - y_of_row).astype(np.int64)
    j0 = np.floor(pixels[:, 0]).astype(np.int64)
    best = np.full(n, np.inf)
    for dr in (-1, 0):
        for dj in range(-half_width, half_width):
            r, j = r0 + dr, j0 + dj
            ok = (r >= 0) & (r + 1 < h) & (j >= 0) & (j + 1 < w)
            rr, jj = np.where(ok, r, 0), np.where(ok, j, 0)
            corners = []
            for a, b in ((0, 0), (0, 1), (1, 1), (1, 0)):
                z = truth.depth[rr + a, jj + b].astype(np.float64)
                pix = np.stack([jj + b, rr + a + y_of_row], axis=1).astype(np.float64)
                corners.append(intr.pixel_rays(pix) * z[:, None])
            zs = np.stack([c[:, 2] for c in corners], axis=1)
            ok &= np.all(np.isfinite(zs), axis=1)
            zs = np.where(ok[:, None], zs, 0.0)
            ok &= (zs.max(axis=1) - zs.min(axis=1)) < continuity_mm
            for tri in ((0, 1, 2), (0, 2, 3)):
                d = point_triangle_distance(points, np.stack([corners[t] for t in tri], axis=1))
                best = np.where(ok & (d < best), d, best)
    return np.where(np.isfinite(best), best, np.nan)


def summarize(scores: list[FrameScore]) -> dict:
    """Pool frame scores.

    Parameters
    ----------
    scores : list of FrameScore

    Returns
    -------
    dict
        ``frames``, ``visible`` (interior boundaries), ``correct_share``,
        ``wrong_share`` (every decoded point with a wrong index, over ``visible``),
        ``wrong_at_visible_share`` (interior boundaries given a wrong index),
        ``spurious_share``, ``rejected_share``,
        ``depth_rms_mm``, ``depth_p95_mm`` (|error| of correct points),
        ``depth_bias_mm`` (mean signed error), ``depth_rms_all_mm`` (every decoded
        point over a true surface), ``surface_rms_mm``, ``surface_p95_mm`` (distance of
        the correct points to the true surface), ``outlier_share`` (correct points with
        a depth error over 2 mm, over ``visible``), ``points_per_frame``.
    """
    vis = sum(s.n_visible for s in scores)
    err = np.concatenate([s.depth_error for s in scores]) if scores else np.zeros(0)
    err_all = np.concatenate([s.depth_error_all for s in scores]) if scores else np.zeros(0)
    dist = np.concatenate([s.surface_distance for s in scores]) if scores else np.zeros(0)
    dist = dist[np.isfinite(dist)]

    def share(n: int) -> float:
        return n / vis if vis else float("nan")

    def rms(e: np.ndarray) -> float:
        return float(np.sqrt(np.mean(e**2))) if len(e) else float("nan")

    return {
        "frames": len(scores),
        "visible": vis,
        "correct_share": share(sum(s.n_correct for s in scores)),
        "wrong_share": share(sum(s.n_wrong_points for s in scores)),
        "wrong_at_visible_share": share(sum(s.n_wrong for s in scores)),
        "spurious_share": share(sum(s.n_spurious for s in scores)),
        "rejected_share": share(sum(s.n_rejected for s in scores)),
        "depth_rms_mm": rms(err),
        "depth_p95_mm": float(np.percentile(np.abs(err), 95)) if len(err) else float("nan"),
        "depth_bias_mm": float(np.mean(err)) if len(err) else float("nan"),
        "depth_rms_all_mm": rms(err_all),
        "surface_rms_mm": rms(dist),
        "surface_p95_mm": float(np.percentile(dist, 95)) if len(dist) else float("nan"),
        "outlier_share": share(int(np.count_nonzero(np.abs(err) > 2.0))),
        "points_per_frame": sum(s.n_decoded for s in scores) / max(1, len(scores)),
    }


def evaluate_video(
    rig: Rig,
    frames: Iterable[tuple[np.ndarray | None, CaptureTruth]],
    params: DecoderParams | None = None,
    skip: int = 1,
    margin_px: int = 2,
) -> dict:
    """Decode a simulated video and pool the scores of its frames.

    Parameters
    ----------
    rig : Rig
    frames : iterable of (fields, CaptureTruth)
        As yielded by ``simulate_video(..., return_truth=True)`` (fields may be None).
    params : DecoderParams, optional
    skip : int
        Frames not scored at the start (the first frame cannot have geometry).  Every
        later frame is scored, whatever its status (a failed frame rejects all).
    margin_px : int
        See :func:`visible_boundaries`.

    Returns
    -------
    dict
        :func:`summarize`'s keys, plus ``statuses`` (status -> number of frames, all
        frames) and ``rejected`` (reason -> count, scored frames).
    """
    decoder = Decoder(rig, params)
    scores, statuses, rejected = [], Counter(), Counter()
    for k, (fields, truth) in enumerate(frames):
        out = decoder.decode(fields)
        statuses[out.status] += 1
        if k < skip:
            continue
        rejected.update(out.counts.get("rejected", {}))
        vis = visible_boundaries(rig, truth.reference, margin_px=margin_px)
        scores.append(score_frame(rig, truth.reference, out.pixels, out.points, out.boundary,
                                  visible=vis))  # fmt: skip
    result = summarize(scores)
    result["statuses"] = dict(statuses)
    result["rejected"] = {k: v for k, v in rejected.items() if v}
    return result
