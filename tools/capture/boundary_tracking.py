"""Boundary tracking across frames: the two halves of a BCSL code, and its decoding.

A (b, 2)-BCSL boundary is identified by the colours on either side in *both* patterns,
but a frame shows only one (frame ``k`` shows pattern ``k mod 2``), so the other half
comes from the previous frame, where the face was 1/30 s earlier.  Each stripe boundary
is a boundary in every pattern (adjacent stripes differ in every pattern), so frame
``k - 1`` shows the same boundary, moved a little along the row.

Tracking rule, per row, for each boundary of frame ``k``:

1. **Prediction**: every boundary of the previous frame is moved by its own velocity
   along the row (measured when it was tracked into that frame), else by the median
   velocity of its tracked neighbours on the row, else not at all.
2. **Candidates**: previous boundaries whose predicted position lies within
   ``track_radius_px`` (own velocity) or ``search_radius_px`` (otherwise) of the
   current boundary, both per frame interval.  Where none lies on the boundary's own
   row, the nearest rows within ``rows_reach`` above and below that hold a candidate
   are searched, and their candidates must agree on one index: skin moving along the
   stripes (a lip rising 7 px a frame in a disgust) brings other skin into a row, whose
   boundaries found nothing on that row of the previous frame (most of the moving lip's
   boundaries in such frames), though the same stripe lies a few rows away.
3. **Colour consistency**: a previous boundary that was itself tracked from frame
   ``k - 2`` knows its colours in the current pattern; it stays a candidate only if
   they equal the colours seen now (two neighbouring boundaries never share a colour
   pair).
4. **Code validity**: the current colours and a candidate's colours in the other
   pattern make a four-colour code, decoded in O(1) by table look-up; a candidate whose
   code is not a projected boundary is dropped.  Candidates that never saw the other
   pattern cannot be checked and stay, as blockers.
5. **Choice**: the remaining candidate nearest its prediction wins, unless another
   remains within ``margin_px`` of it (ambiguous); if it is a blocker the boundary is
   linked but not decoded (incomplete: it will decode in the next frame).
   Two current boundaries taking one previous boundary: the nearer keeps it.
6. **Support**: a decoded boundary is kept only if a neighbour on its row (the detected
   boundary just before or after it) decoded to the adjacent index and neither
   contradicts it (decoded to an index in the wrong order or too far: a depth edge,
   where a stripe of another surface happened to fit), or, if no neighbour agrees or
   contradicts, a kept boundary with the same index lies within ``vertical_px`` on the
   row above or below.  An isolated code is never trusted.
7. **Continuity**: a kept boundary also needs a kept boundary of the same index within
   ``vertical_px`` on the row above or below (the boundary curve goes on), which drops
   points where a curve meets a depth edge.

Rejections are counted by reason (:data:`REASONS`).  A frame lost in between (dropped,
bad, no pattern) can be bridged: frame ``k`` matches frame ``k - 2``, which showed the
same pattern; the colours must then agree outright (step 3), and the other half comes
from that frame's own track.  The tracker handles two-pattern codes (s = 2).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

from .bcsl import CodeWindow
from .zero_crossings import Boundaries

__all__ = [
    "REASONS",
    "TrackedBoundaries",
    "code_table",
    "decode_boundaries",
    "shown_pattern",
    "start_tracks",
    "stripe_triples",
]

#: Rejection reasons of a detected boundary, by code (0 is "decoded").
REASONS: tuple[str, ...] = (
    "decoded",
    "no_match",  # no boundary of the previous frame nearby
    "ambiguous_match",  # more than one previous boundary could be this one
    "inconsistent_colors",  # the previous boundaries nearby had other colours in this pattern
    "incomplete_code",  # the nearest previous boundary never saw the other pattern
    "outside_window",  # every nearby pairing gives a code that is not projected
    "unsupported",  # no neighbouring boundary agrees with the decoded index
    "discontinuous",  # the boundary curve does not go on in the row above or below
    "bad_depth",  # triangulation failed or fell outside the working range
)
(DECODED, NO_MATCH, AMBIGUOUS, INCONSISTENT, INCOMPLETE, OUTSIDE, UNSUPPORTED, DISCONTINUOUS,
 BAD_DEPTH) = range(9)  # fmt: skip

_MAX_MISSED = 2  # undetected boundaries between two row neighbours that do not contradict


@dataclass(frozen=True)
class TrackedBoundaries:
    """Boundaries of one frame with what is known of their colours in both patterns.

    Attributes
    ----------
    frame_index : int
    pattern : int
        Pattern shown in this frame.
    offsets : ndarray of shape (H + 1,), int64
        Row ``r`` holds boundaries ``offsets[r]:offsets[r + 1]``.
    x : ndarray of shape (n,), float32
        Column in the camera field.
    colors : ndarray of shape (n, 2, 2), int8
        ``colors[i, p]``: (left, right) colour in pattern ``p`` in the camera image; -1
        where not known.  ``colors[:, pattern]`` is this frame's measurement.
    velocity : ndarray of shape (n,), float32
        Motion along the row since the previous frame, px per frame; NaN if not tracked.
    index : ndarray of shape (n,), int64
        Decoded (and supported) absolute boundary index, -1 where not decoded.
    """

    frame_index: int
    pattern: int
    offsets: np.ndarray
    x: np.ndarray
    colors: np.ndarray
    velocity: np.ndarray
    index: np.ndarray

    def __len__(self) -> int:
        return len(self.x)


def start_tracks(found: Boundaries, frame_index: int, pattern: int) -> TrackedBoundaries:
    """Tracks of a frame without predecessor: only its own pattern's colours are known."""
    colors = np.full((len(found), 2, 2), -1, np.int8)
    colors[:, pattern, 0] = found.left
    colors[:, pattern, 1] = found.right
    n = len(found)
    return TrackedBoundaries(frame_index, pattern, found.offsets, found.x, colors,
                             np.full(n, np.nan, np.float32), np.full(n, -1, np.int64))  # fmt: skip


@lru_cache(maxsize=16)
def code_table(window: CodeWindow, direction: int) -> np.ndarray:
    """Boundary index of every camera-ordered four-colour code (a 2-pattern window).

    Parameters
    ----------
    window : CodeWindow
    direction : int
        +1 if the stripe index grows with the camera column, -1 otherwise.

    Returns
    -------
    ndarray of shape (b**4,), int64
        Entry ``((l0 * b + l1) * b + r0) * b + r1`` is the absolute index of the boundary
        whose camera-left stripe has colours ``(l0, l1)`` in patterns 0 and 1 and whose
        camera-right stripe has ``(r0, r1)``; -1 if no projected boundary has that code.
    """
    b = window.code.n_colors
    if window.code.n_patterns != 2:
        s = window.code.n_patterns
        raise ValueError(f"the decoder reads two-pattern codes (s = 2, as the paper), not s = {s}")
    codes = np.array(np.unravel_index(np.arange(b**4), (b,) * 4)).T  # (b**4, 4)
    left, right = codes[:, :2], codes[:, 2:]
    table = window.decode(left, right) if direction > 0 else window.decode(right, left)
    table = np.ascontiguousarray(table, dtype=np.int64)
    table.setflags(write=False)
    return table


@lru_cache(maxsize=16)
def stripe_triples(window: CodeWindow) -> np.ndarray:
    """Which runs of three stripe colours each pattern of a window shows.

    Parameters
    ----------
    window : CodeWindow

    Returns
    -------
    ndarray of shape (n_patterns, b**3), bool
        ``[p, (c0 * b + c1) * b + c2]``: three consecutive stripes (in projector order)
        have colours ``c0, c1, c2`` somewhere in pattern ``p``.
    """
    b = window.code.n_colors
    s = window.stripes
    keys = (s[:-2] * b + s[1:-1]) * b + s[2:]  # (count - 2, n_patterns)
    table = np.zeros((window.code.n_patterns, b**3), bool)
    for p in range(window.code.n_patterns):
        table[p, keys[:, p]] = True
    table.setflags(write=False)
    return table


def shown_pattern(
    found: Boundaries, triples: np.ndarray, direction: int, min_votes: int = 50,
    ratio: float = 3.0,
) -> int | None:  # fmt: skip
    """The pattern a frame shows, from the colours of its stripes alone (or None).

    Two boundaries next to each other on a row share a stripe; the colours left of the
    first, between them and right of the second are three consecutive stripes of the
    pattern shown.  Each pattern has its own set of such runs (:func:`stripe_triples`);
    the pattern whose set holds at least ``ratio`` times as many of the frame's runs as
    any other's, and at least ``min_votes``, is the one shown.

    Parameters
    ----------
    found : Boundaries
    triples : ndarray of shape (n_patterns, b**3), bool
    direction : int
        +1 if the stripe index grows with the camera column, -1 otherwise.
    min_votes : int
    ratio : float

    Returns
    -------
    int or None
        None when the frame does not say clearly.
    """
    if len(found) < 2:
        return None
    b = round(triples.shape[1] ** (1 / 3))
    rows = found.rows
    nxt = (rows[1:] == rows[:-1]) & (found.right[:-1] == found.left[1:])
    a, m, c = found.left[:-1][nxt], found.right[:-1][nxt], found.right[1:][nxt]
    if direction < 0:
        a, c = c, a
    keys = (a.astype(np.int64) * b + m) * b + c
    votes = triples[:, keys].sum(axis=1)
    best = int(np.argmax(votes))
    rest = np.delete(votes, best)
    if votes[best] >= min_votes and votes[best] >= ratio * rest.max(initial=0):
        return best
    return None


def decode_boundaries(
    found: Boundaries,
    previous: TrackedBoundaries,
    frame_index: int,
    pattern: int,
    table: np.ndarray,
    n_colors: int,
    direction: int,
    track_radius_px: float,
    search_radius_px: float,
    margin_px: float,
    max_neighbour_gap_px: float,
    vertical_px: float,
    rows_reach: int = 0,
) -> tuple[TrackedBoundaries, np.ndarray]:
    """Match a frame's boundaries to the previous frame's and decode them.

    Parameters
    ----------
    found : Boundaries
        This frame's boundaries (colours in ``pattern``).
    previous : TrackedBoundaries
        The last frame with boundaries, ``frame_index - previous.frame_index`` frames ago.
    frame_index, pattern : int
    table : ndarray
        From :func:`code_table`.
    n_colors : int
        Colours of the code (the table's base).
    direction : int
        +1 if the stripe index grows with the camera column, -1 otherwise.
    track_radius_px, search_radius_px : float
        Candidate radius around a prediction from the boundary's own velocity / without
        it, per frame interval.
    margin_px : float
        The chosen candidate must be this much nearer than any other remaining one.
    max_neighbour_gap_px : float
        Farthest neighbour along the row that can support a decoded index.
    vertical_px : float
        Largest column difference of a supporting boundary in the row above or below.
    rows_reach : int
        A boundary with no candidate on its own row is matched on the nearest rows within
        this many above or below that have one (0: its own row only).

    Returns
    -------
    tracks : TrackedBoundaries
        This frame's boundaries, ``index`` set where decoded and supported.
    reason : ndarray of shape (n,), int8
        :data:`REASONS` code of every boundary (0: decoded).
    """
    gap = frame_index - previous.frame_index
    other = 1 - pattern
    pred, radius = _predict(previous, gap, track_radius_px, search_radius_px)
    n = len(found)
    match = np.full(n, -1, np.int64)
    index = np.full(n, -1, np.int64)
    reason = np.zeros(n, np.int8)
    _match_kernel(found.offsets, found.x, found.left, found.right, previous.offsets, pred,
                  radius, np.ascontiguousarray(previous.colors[:, pattern]),
                  np.ascontiguousarray(previous.colors[:, other]), table, n_colors, pattern,
                  float(margin_px), int(rows_reach), match, index, reason)  # fmt: skip

    colors = np.full((n, 2, 2), -1, np.int8)
    colors[:, pattern, 0] = found.left
    colors[:, pattern, 1] = found.right
    ok = match >= 0
    colors[ok, other] = previous.colors[match[ok], other]
    velocity = np.full(n, np.nan, np.float32)
    velocity[ok] = (found.x[ok] - previous.x[match[ok]]) / gap

    supported = _supported(found, index, direction, max_neighbour_gap_px, vertical_px)
    reason[(index >= 0) & ~supported] = UNSUPPORTED
    continuous = _continuous(found, index, supported, vertical_px)
    reason[supported & ~continuous] = DISCONTINUOUS
    index = np.where(continuous, index, -1)
    tracks = TrackedBoundaries(frame_index, pattern, found.offsets, found.x, colors, velocity,
                               index)  # fmt: skip
    return tracks, reason


def _predict(
    previous: TrackedBoundaries, gap: int, track_radius: float, search_radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """Predicted positions of the previous boundaries ``gap`` frames later, and radii."""
    v = previous.velocity.astype(np.float64)
    own = np.isfinite(v)
    local = v.copy()
    _neighbour_velocity(previous.offsets, previous.x, v, 40.0, local)
    pred = previous.x + gap * np.where(np.isfinite(local), local, 0.0)
    radius = np.where(own, track_radius, search_radius) * gap
    return pred, radius


@njit(cache=True)
def _neighbour_velocity(offsets, x, v, reach, out):
    """Median velocity of tracked neighbours within ``reach`` px on the row (NaN if none)."""
    buf = np.empty(x.shape[0], np.float64)
    for r in range(offsets.shape[0] - 1):
        a, b = offsets[r], offsets[r + 1]
        for j in range(a, b):
            if np.isfinite(v[j]):
                continue
            m = 0
            for q in range(a, b):
                if np.isfinite(v[q]) and abs(x[q] - x[j]) <= reach:
                    value = v[q]  # insertion into the sorted buf[:m]
                    i = m
                    while i > 0 and buf[i - 1] > value:
                        buf[i] = buf[i - 1]
                        i -= 1
                    buf[i] = value
                    m += 1
            if m == 0:
                out[j] = np.nan
            elif m % 2 == 1:
                out[j] = buf[m // 2]
            else:
                out[j] = 0.5 * (buf[m // 2 - 1] + buf[m // 2])


def _supported(
    found: Boundaries, index: np.ndarray, direction: int, max_gap: float, vertical_px: float
) -> np.ndarray:
    """Decoded boundaries confirmed by a neighbour and contradicted by none.

    Along the row, the detected boundary just before and just after (within
    ``max_gap`` px) *agrees* if it decoded to the adjacent index and *contradicts* if it
    decoded to an index in the wrong order or more than ``1 + _MAX_MISSED`` away
    (boundaries in between may have been missed).  A boundary is kept if some
    neighbour agrees and none contradicts (a contradiction marks a depth edge, where a
    boundary of one surface can meet a stripe of another whose colours happen to fit),
    or, if no neighbour agrees or contradicts, when a kept boundary of the same index
    lies within ``vertical_px`` on the row above or below.
    """
    n = len(index)
    rows = found.rows
    x = found.x.astype(np.float64)
    agree_left = np.zeros(n, bool)
    agree_right = np.zeros(n, bool)
    contradicted = np.zeros(n, bool)
    if n > 1:
        pair = (rows[1:] == rows[:-1]) & (x[1:] - x[:-1] <= max_gap)
        both = pair & (index[1:] >= 0) & (index[:-1] >= 0)
        step = (index[1:] - index[:-1]) * direction
        agree = both & (step == 1)
        clash = both & ((step < 1) | (step > 1 + _MAX_MISSED))  # 2..3: one or two missed
        agree_right[:-1], agree_left[1:] = agree, agree
        contradicted[:-1] |= clash
        contradicted[1:] |= clash
    horizontal = (agree_left | agree_right) & ~contradicted
    rescue = np.flatnonzero((index >= 0) & ~horizontal & ~contradicted)
    supported = horizontal.copy()
    supported[rescue] = _has_vertical_neighbour(rows, x, index, horizontal, rescue, vertical_px)
    return supported


def _continuous(
    found: Boundaries, index: np.ndarray, kept: np.ndarray, vertical_px: float
) -> np.ndarray:
    """Kept boundaries whose boundary curve goes on in the row above or below.

    A stripe boundary is a curve across rows; a decoded point with no point of the
    same index within ``vertical_px`` on an adjacent row is where the curve meets a
    depth edge (e.g. the top of a moving object, seen in one field and not the other)
    or noise, and is dropped.
    """
    candidates = np.flatnonzero(kept)
    out = np.zeros(len(index), bool)
    out[candidates] = _has_vertical_neighbour(
        found.rows, found.x.astype(np.float64), index, kept, candidates, vertical_px
    )
    return out


def _has_vertical_neighbour(
    rows: np.ndarray,
    x: np.ndarray,
    index: np.ndarray,
    pool: np.ndarray,
    which: np.ndarray,
    tolerance: float,
) -> np.ndarray:
    """For boundaries ``which``: is a ``pool`` boundary of the same index within
    ``tolerance`` px on the row above or below?"""
    flags = np.zeros(len(index), np.bool_)
    flags[which] = True
    offsets = np.searchsorted(rows, np.arange(int(rows[-1]) + 2 if len(rows) else 1))
    out = np.zeros(len(index), np.bool_)
    _vertical_kernel(offsets, x, index, np.ascontiguousarray(pool, np.bool_), flags,
                     float(tolerance), out)  # fmt: skip
    return out[which]


@njit(cache=True)
def _vertical_kernel(offsets, x, index, pool, which, tolerance, out):
    h = offsets.shape[0] - 1
    for r in range(h):
        for j in range(offsets[r], offsets[r + 1]):
            if not which[j]:
                continue
            for rr in (r - 1, r + 1):
                if rr < 0 or rr >= h:
                    continue
                for k in range(offsets[rr], offsets[rr + 1]):
                    if pool[k] and index[k] == index[j] and abs(x[k] - x[j]) <= tolerance:
                        out[j] = True
                        break
                if out[j]:
                    break


@njit(cache=True)
def _row_candidates(k0, k1, x, pred, radius, prev_same, prev_other, cur_l, cur_r, table, b,
                    pattern):  # fmt: skip
    """The best previous boundary among ``k0:k1`` for a boundary at ``x`` with colours
    ``cur_l``, ``cur_r``: (best, its distance, its index, the runner-up's distance,
    colour misfits, code misfits); best -1 if none."""
    best, d_best, best_idx = -1, 1e30, -1
    d_second = 1e30
    n_colour_bad, n_code_bad = 0, 0
    for k in range(k0, k1):
        d = abs(pred[k] - x)
        if d > radius[k]:
            continue
        if prev_same[k, 0] >= 0 and (prev_same[k, 0] != cur_l or prev_same[k, 1] != cur_r):
            n_colour_bad += 1
            continue
        idx = -2  # incomplete: a blocker
        if prev_other[k, 0] >= 0:
            if pattern == 0:
                key = ((cur_l * b + prev_other[k, 0]) * b + cur_r) * b + prev_other[k, 1]
            else:
                key = ((prev_other[k, 0] * b + cur_l) * b + prev_other[k, 1]) * b + cur_r
            idx = table[key]
            if idx < 0:
                n_code_bad += 1
                continue
        if d < d_best:
            d_second = d_best
            best, d_best, best_idx = k, d, idx
        elif d < d_second:
            d_second = d
    return best, d_best, best_idx, d_second, n_colour_bad, n_code_bad


@njit(cache=True)
def _match_kernel(cur_off, cur_x, cur_l, cur_r, prev_off, pred, radius, prev_same, prev_other,
                  table, b, pattern, margin, rows_reach, match, index, reason):  # fmt: skip
    h = cur_off.shape[0] - 1
    hp = prev_off.shape[0] - 1
    across = np.zeros(cur_x.shape[0], np.bool_)  # matched on another row
    for r in range(h):
        ca, cb = cur_off[r], cur_off[r + 1]
        for j in range(ca, cb):
            x = cur_x[j]
            best, d_best, best_idx, d_second, n_colour_bad, n_code_bad = -1, 1e30, -1, 1e30, 0, 0
            if r < hp:
                best, d_best, best_idx, d_second, n_colour_bad, n_code_bad = _row_candidates(
                    prev_off[r], prev_off[r + 1], x, pred, radius, prev_same, prev_other,
                    cur_l[j], cur_r[j], table, b, pattern,
                )  # fmt: skip
            if best < 0 and n_colour_bad == 0 and n_code_bad == 0:
                # nothing on its own row: the skin there moved along the stripes (a lip
                # rising 7 px a frame); the nearest rows with a decodable candidate, one
                # index among them, give its code
                for step in range(1, rows_reach + 1):
                    found, found_idx, clash = -1, -1, False
                    d_found = 1e30
                    for rr in (r - step, r + step):
                        if rr < 0 or rr >= hp:
                            continue
                        k, d, idx, d2, _, _ = _row_candidates(
                            prev_off[rr], prev_off[rr + 1], x, pred, radius, prev_same,
                            prev_other, cur_l[j], cur_r[j], table, b, pattern,
                        )  # fmt: skip
                        if k < 0 or idx < 0 or d2 < d + margin:
                            continue
                        if found >= 0 and idx != found_idx:
                            clash = True
                        if d < d_found:
                            found, d_found, found_idx = k, d, idx
                    if clash:
                        break
                    if found >= 0:
                        best, d_best, best_idx = found, d_found, found_idx
                        across[j] = True
                        break
            if best < 0:
                if n_colour_bad > 0:
                    reason[j] = 3  # INCONSISTENT
                elif n_code_bad > 0:
                    reason[j] = 5  # OUTSIDE
                else:
                    reason[j] = 1  # NO_MATCH
            elif d_second < d_best + margin:
                reason[j] = 2  # AMBIGUOUS
            elif best_idx < 0:
                reason[j] = 4  # INCOMPLETE: linked (for its velocity), not decoded
                match[j] = best
            else:
                match[j] = best
                index[j] = best_idx
        # one previous boundary, one current boundary of its row: the nearer keeps it
        for j in range(ca, cb):
            if match[j] < 0 or across[j]:
                continue
            for q in range(j + 1, cb):
                if match[q] != match[j] or across[q]:
                    continue
                dj = abs(pred[match[j]] - cur_x[j])
                dq = abs(pred[match[q]] - cur_x[q])
                loser = q if dq >= dj else j
                match[loser] = -1
                index[loser] = -1
                reason[loser] = 2
                if loser == j:
                    break
