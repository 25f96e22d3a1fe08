"""Stripe boundaries of one frame: zero crossings of pattern minus complement, per row.

A frame's two fields show a pattern and its complement.  Per channel, in linear light,
their sum is the white-lit texture and their normalised difference

    n_c = (L0_c - L1_c) / (L0_c + L1_c)

is positive where the pattern's channel ``c`` is on and negative where it is off, with
a magnitude (set by ambient light and crosstalk) that does not depend on the albedo.
The signs of the three channels give the stripe colour (RGBCMY); along a row the
colour is constant over a stripe and changes at a boundary, where every channel that
switches crosses zero.  Each boundary is located with sub-pixel precision from the
switching channels' crossings of two levels symmetric about the mid-level of their
plateaus (see :func:`_locate`: exact under colour crosstalk, and under motion between
the fields), averaged over the channels.

Per row: classify every pixel's colour, cut the row into runs of one colour (at least
``min_run`` pixels), and take a boundary between two consecutive runs of different
colours separated by at most ``max_gap`` unclassified pixels.  Runs of one colour
split by a short gap are one stripe.

Because field 0 holds frame rows ``2 r`` and field 1 frame rows ``2 r + 1`` exposed
1/60 s later, a zero crossing in row ``r`` lies half-way between the two fields in both
space and time: frame row ``2 r + 0.5``, time ``t_k + 1/120 s`` (the two edges are
mirror images, so the difference crosses zero at the mean of their positions).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

__all__ = ["Boundaries", "FieldTables", "field_tables", "find_boundaries", "texture"]

# Colour index -> bits r*4 + g*2 + b (RGBCMY), and back (-1: all on / all off).
_COLOR_BITS = np.array([4, 2, 1, 3, 5, 6], dtype=np.int64)
_BITS_COLOR = np.array([-1, 2, 1, 3, 0, 4, 5, -1], dtype=np.int64)


@dataclass(frozen=True)
class FieldTables:
    """Per-channel look-up tables indexed by ``256 * field0 + field1`` (65536 entries).

    Attributes
    ----------
    texture : ndarray of shape (65536,), uint8
        ``round(255 * min(L0 + L1, 1) ** (1 / gamma))``: the white-lit texture.
    contrast : ndarray of shape (65536,), float32
        Normalised difference ``(L0 - L1) / (L0 + L1)`` (0 where both are black).
    sign : ndarray of shape (65536,), int8
        +1 / -1 where the channel is confidently on / off, 0 where ambiguous.
    """

    texture: np.ndarray
    contrast: np.ndarray
    sign: np.ndarray


@lru_cache(maxsize=8)
def field_tables(gamma: float, min_contrast: float, min_difference: float) -> FieldTables:
    """Build (and cache) the :class:`FieldTables`.

    Parameters
    ----------
    gamma : float
        Camera encoding exponent (``V = L ** gamma``); linear ``L = V ** (1 / gamma)``.
    min_contrast : float
        ``|n_c|`` below this is ambiguous.
    min_difference : float
        ``|L0 - L1|`` (linear, full scale 1) below this is ambiguous (noise floor).

    Returns
    -------
    FieldTables
    """
    lin = (np.arange(256) / 255.0) ** (1.0 / gamma)
    l0, l1 = np.meshgrid(lin, lin, indexing="ij")
    total, diff = l0 + l1, l0 - l1
    with np.errstate(divide="ignore", invalid="ignore"):
        contrast = np.where(total > 0, diff / total, 0.0)
    tex = np.floor(255.0 * np.clip(total, 0.0, 1.0) ** gamma + 0.5).astype(np.uint8)
    confident = (np.abs(contrast) >= min_contrast) & (np.abs(diff) >= min_difference)
    sign = np.where(confident, np.sign(diff), 0).astype(np.int8)
    tables = FieldTables(tex.ravel(), contrast.ravel().astype(np.float32), sign.ravel())
    for a in (tables.texture, tables.contrast, tables.sign):
        a.setflags(write=False)
    return tables


@dataclass(frozen=True)
class Boundaries:
    """Stripe boundaries of one frame, sorted by row then x.

    Attributes
    ----------
    offsets : ndarray of shape (H + 1,), int64
        Row ``r`` holds boundaries ``offsets[r]:offsets[r + 1]``.
    x : ndarray of shape (n,), float32
        Sub-pixel column (pixel centres at integers).
    left, right : ndarray of shape (n,), int8
        Colour index (RGBCMY) of the stripe left / right of the boundary in the camera
        image, in the frame's pattern.
    n_inconsistent : int
        Candidate boundaries dropped because their channels' zero crossings disagreed.
    n_coloured : int
        Pixels whose colour was classified (a measure of how much pattern is visible).
    """

    offsets: np.ndarray
    x: np.ndarray
    left: np.ndarray
    right: np.ndarray
    n_inconsistent: int
    n_coloured: int

    def __len__(self) -> int:
        return len(self.x)

    @property
    def rows(self) -> np.ndarray:
        """ndarray of shape (n,), int32: the row of each boundary."""
        return np.repeat(np.arange(len(self.offsets) - 1, dtype=np.int32), np.diff(self.offsets))


def texture(fields: np.ndarray, tables: FieldTables) -> np.ndarray:
    """White-lit texture: the sum of the two fields in linear light.

    Parameters
    ----------
    fields : ndarray of shape (2, H, W, 3), uint8
    tables : FieldTables

    Returns
    -------
    ndarray of shape (H, W, 3), uint8
    """
    out = np.empty(fields.shape[1:], np.uint8)
    _texture_kernel(np.ascontiguousarray(fields), tables.texture, out)
    return out


@njit(cache=True)
def _texture_kernel(fields, table, out):
    h, w, nc = out.shape
    for i in range(h):
        for j in range(w):
            for c in range(nc):
                out[i, j, c] = table[np.int64(fields[0, i, j, c]) * 256 + fields[1, i, j, c]]


def find_boundaries(
    fields: np.ndarray,
    tables: FieldTables,
    min_run: int = 2,
    max_gap: int = 6,
    max_spread: float = 1.5,
) -> Boundaries:
    """Detect the stripe boundaries of every row of a frame.

    Parameters
    ----------
    fields : ndarray of shape (2, H, W, 3), uint8
        Pattern field and complement field.
    tables : FieldTables
        From :func:`field_tables`.
    min_run : int
        Shortest run of one colour (pixels) that counts as a stripe.
    max_gap : int
        Most unclassified pixels between two stripes that still meet at a boundary.
    max_spread : float
        Largest disagreement (pixels) between the zero crossings of the channels that
        switch at a boundary.

    Returns
    -------
    Boundaries
    """
    f0 = np.ascontiguousarray(fields[0])
    f1 = np.ascontiguousarray(fields[1])
    h, w = f0.shape[:2]
    cap = h * (w // 2 + 1)
    x = np.empty(cap, np.float32)
    left = np.empty(cap, np.int8)
    right = np.empty(cap, np.int8)
    offsets = np.empty(h + 1, np.int64)
    stats = np.zeros(2, np.int64)
    _find_kernel(f0, f1, tables.contrast, tables.sign, _BITS_COLOR, _COLOR_BITS, int(min_run),
                 int(max_gap), float(max_spread), x, left, right, offsets, stats)  # fmt: skip
    n = offsets[-1]
    return Boundaries(offsets, x[:n].copy(), left[:n].copy(), right[:n].copy(),
                      int(stats[0]), int(stats[1]))  # fmt: skip


@njit(cache=True)
def _find_kernel(f0, f1, contrast, sign, bits_color, color_bits, min_run, max_gap, max_spread,
                 out_x, out_left, out_right, offsets, stats):  # fmt: skip
    h, w = f0.shape[0], f0.shape[1]
    color = np.empty(w, np.int64)
    nrm = np.empty((w, 3), np.float32)
    n = 0
    for r in range(h):
        offsets[r] = n
        # 1. colour of every pixel from the signs of its three channels
        for j in range(w):
            bits = 0
            ok = True
            for c in range(3):
                k = np.int64(f0[r, j, c]) * 256 + np.int64(f1[r, j, c])
                nrm[j, c] = contrast[k]
                s = sign[k]
                if s == 0:
                    ok = False
                elif s > 0:
                    bits |= 4 >> c
            color[j] = bits_color[bits] if ok else -1
            if color[j] >= 0:
                stats[1] += 1
        # 2. runs of one colour; 3. a boundary between consecutive runs of two colours
        prev_c = -1
        prev_start = 0
        prev_end = -(1 << 30)
        j = 0
        while j < w:
            c = color[j]
            if c < 0:
                j += 1
                continue
            start = j
            while j < w and color[j] == c:
                j += 1
            end = j - 1
            if end - start + 1 < min_run:
                continue
            if prev_c >= 0 and start - prev_end - 1 <= max_gap:
                if c == prev_c:  # one stripe split by noise
                    prev_end = end
                    continue
                x_b, ok_b = _locate(nrm, color_bits[prev_c] ^ color_bits[c], prev_start,
                                    prev_end, start, end, max_spread)  # fmt: skip
                if ok_b:
                    out_x[n] = x_b
                    out_left[n] = prev_c
                    out_right[n] = c
                    n += 1
                else:
                    stats[0] += 1
            prev_c = c
            prev_start = start
            prev_end = end
    offsets[h] = n


@njit(cache=True, inline="always")
def _plateau(nrm, ch, a, b, sign):
    """Extreme of channel ``ch`` over pixels ``a..b`` in the direction ``sign``."""
    best = nrm[a, ch] * sign
    for q in range(a + 1, b + 1):
        best = max(best, nrm[q, ch] * sign)
    return best * sign


@njit(cache=True, inline="always")
def _crossing(nrm, ch, a, b, level, forward):
    """First crossing of ``level`` by channel ``ch`` between pixels ``a`` and ``b``.

    Scans from ``a`` towards ``b`` (``forward``) or from ``b`` towards ``a``; returns
    the linearly interpolated position, or NaN.
    """
    if forward:
        for q in range(a, b):
            u, v = nrm[q, ch] - level, nrm[q + 1, ch] - level
            if (u > 0.0) != (v > 0.0):
                return q + u / (u - v)
    else:
        for q in range(b - 1, a - 1, -1):
            u, v = nrm[q, ch] - level, nrm[q + 1, ch] - level
            if (u > 0.0) != (v > 0.0):
                return q + u / (u - v)
    return np.nan


@njit(cache=True, inline="always")
def _locate(nrm, switching, left_start, left_end, right_start, right_end, max_spread):
    """Sub-pixel position of the boundary between two stripes (runs of one colour).

    For every channel that switches: its plateaus ``n_L`` (end of the left run) and
    ``n_R`` (start of the right run), mid-level ``m`` and quarter swing ``h``; the
    falling (or rising) edge is found from the left at level ``m + h`` and from the right
    at level ``m - h``; the boundary is the mean of the two.  With a static scene the
    two levels are symmetric about the single edge's centre, whatever the crosstalk
    offset ``m``; under motion the two fields' edges separate, the difference sits near
    ``m`` in between, and the two levels find one edge each: their mean is the mean of
    the two fields' edges.  Channels are averaged weighted by their swing.
    """
    total_w = 0.0
    total_x = 0.0
    lo = 1e30
    hi = -1e30
    a0 = max(left_start, left_end - 2)
    b1 = min(right_end, right_start + 2)
    for ch in range(3):
        bit = 4 >> ch
        if not (switching & bit):
            continue
        sign_l = 1.0 if nrm[left_end, ch] > 0.0 else -1.0
        n_l = _plateau(nrm, ch, a0, left_end, sign_l)
        n_r = _plateau(nrm, ch, right_start, b1, -sign_l)
        m = 0.5 * (n_l + n_r)
        h = 0.25 * (n_l - n_r)
        x_l = _crossing(nrm, ch, a0, b1, m + h, True)
        x_r = _crossing(nrm, ch, a0, b1, m - h, False)
        if np.isnan(x_l) or np.isnan(x_r):
            continue
        x = 0.5 * (x_l + x_r)
        weight = abs(n_l - n_r)
        total_w += weight
        total_x += weight * x
        lo = min(lo, x)
        hi = max(hi, x)
    if total_w <= 0.0 or hi - lo > max_spread:
        return 0.0, False
    return total_x / total_w, True
