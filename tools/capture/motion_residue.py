"""The stripes a motion between a frame's two fields leaves in their sum, filled along the rows.

Per channel the two fields show the pattern and its complement 1/60 s apart. With ``P0`` and
``P1`` the share of a pixel the pattern's lit part covers at the two times, and ``m`` the
channel's contrast on a stripe's plateau, the sum is ``a (1 + m (P0 - P1))`` for a surface of
white-lit value ``a``, and the normalised difference ``n = m (P0 + P1 - 1)``. On a still
surface ``P0 = P1`` and the sum is the white-lit texture. Where a stripe boundary moved by
``d`` px between the fields (the surface moved in depth, or across the stripes), a band ``d``
wide is lit in both fields or in neither: ``n = 0`` there and the sum is ``1 + m`` or
``1 - m`` times the skin's. Those bands are coloured lines that move with the stripes, not
with the skin, and the skin trackers followed them: a surprised jaw opened 34 mm in ten
frames, the lines on the chin shifted sideways with its depth, and the flow on the lower lip
slid 18 mm sideways with them (development quick seed 225's S01_surprise).

Every pixel where a channel's ``|n|`` is below ``share`` of its plateau (the median ``|n|``
of the frame's pixels whose sign the decoder trusts), and one pixel either side (partly
covered), is refilled in that channel linearly along its row between the nearest pixels
not so marked, in runs up to ``max_gap_px`` long. Longer runs are left as they are: the
mouth's hole, the background, a shadow. On a still surface the marked pixels are the
boundaries' own blur, whose sum was right and whose refill is close to it; a pixel black in
both fields (noise in the background or the hole) has no contrast either, and is smoothed
where such pixels are few. The decoder keeps the sum as the frame's texture and gives the
refilled one beside it (``DecodedFrame.refilled``, runs up to 8 px, and
``DecodedFrame.refilled_wide``, up to 24, for the flow on the fast-moving mouth), for the
optical flow: LK drops a window a band crosses, and on the refilled texture more of its
tracks survived on the weakly textured jaw and drifted.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .zero_crossings import FieldTables

GROWN_PX = 1  # marked pixels' neighbours along the row, partly covered by the band
BINS = 512  # of the plateau's histogram of |n| (its median to 1/512)


def residue_filled(
    texture: np.ndarray, fields: np.ndarray, tables: FieldTables, share: float, max_gap_px: int
) -> np.ndarray:
    """The texture (H, W, 3) uint8 of `fields` (2, H, W, 3) uint8 with the bands the motion
    between them left refilled along the rows (see the module)."""
    out = texture.copy()
    f = np.ascontiguousarray(fields)
    _fill_rows(out, f, tables.contrast, tables.sign, float(share), int(max_gap_px), GROWN_PX)
    return out


@njit(cache=True)
def _plateau_limits(fields, contrast, sign, share):
    """Per channel, `share` of the median |n| of the pixels whose sign is trusted."""
    _, h, w, nc = fields.shape
    counts = np.zeros((nc, BINS), np.int64)
    for i in range(h):
        for j in range(w):
            for c in range(nc):
                k = np.int64(fields[0, i, j, c]) * 256 + fields[1, i, j, c]
                if sign[k] != 0:
                    counts[c, min(int(abs(contrast[k]) * BINS), BINS - 1)] += 1
    limits = np.zeros(nc)
    for c in range(nc):
        half, seen = counts[c].sum() / 2.0, 0
        for b in range(BINS):
            seen += counts[c, b]
            if seen > 0 and seen >= half:
                limits[c] = share * (b + 0.5) / BINS
                break
    return limits


@njit(cache=True)
def _fill_rows(texture, fields, contrast, sign, share, max_gap, grown):
    h, w, nc = texture.shape
    limits = _plateau_limits(fields, contrast, sign, share)
    low = np.zeros((w, nc), np.bool_)
    for i in range(h):
        for j in range(w):
            for c in range(nc):
                k = np.int64(fields[0, i, j, c]) * 256 + fields[1, i, j, c]
                low[j, c] = abs(contrast[k]) < limits[c]
        for c in range(nc):
            j = 0
            while j < w:
                if not low[j, c]:
                    j += 1
                    continue
                k = j  # the run ends where no low pixel lies within two grown widths
                q = j
                while q < w and q <= k + 2 * grown:
                    if low[q, c]:
                        k = q + 1
                    q += 1
                start, stop = max(j - grown, 0), min(k + grown, w)  # with the grown pixels
                if start > 0 and stop < w and stop - start <= max_gap:
                    a, b = float(texture[i, start - 1, c]), float(texture[i, stop, c])
                    for q in range(start, stop):
                        s = (q - start + 1) / (stop - start + 1)
                        texture[i, q, c] = np.uint8(a + s * (b - a) + 0.5)
                j = k
