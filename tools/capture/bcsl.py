"""(b,s)-BCSL colour boundary code (Sá, Carvalho & Velho 2002).

A *stripe* has one colour in each of the ``s`` patterns; two adjacent stripes
differ in every pattern, and a *boundary* (between stripe ``i`` and ``i + 1``)
is identified by the colour pair on either side in every pattern.  The stripe
sequence is an Eulerian circuit of the directed graph whose vertices are the
``b**s`` colour tuples and whose edges join tuples that differ in every
component; each vertex has in- and out-degree ``(b - 1)**s``, so the circuit
exists and uses every allowed transition exactly once: the code has
``(b * (b - 1))**s`` boundaries, all distinct (900 for the (6,2) code), and
``n_boundaries + 1`` stripes (the circuit is closed, so the last stripe has the
colours of the first).

Colours are RGB on/off triplets, never all on or all off, in the fixed order
``R, G, B, C, M, Y`` (indices 0..5); a (b,s) code uses the first ``b``.

Projector geometry: stripe ``start + k`` of a window occupies projector pixel
columns ``x`` with ``floor((x + 0.5) / w) == k`` (``w`` the stripe width in
projector pixels, integer pixel coordinates at pixel centres), so boundary
``i`` lies at projector x coordinate ``(i - start + 1) * w - 0.5``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = [
    "COLOR_NAMES",
    "COLORS",
    "BCSLCode",
    "CodeWindow",
    "bcsl_code",
    "classify_colors",
    "complement",
]

#: Colour names in alphabet order.
COLOR_NAMES: tuple[str, ...] = ("R", "G", "B", "C", "M", "Y")

#: (6, 3) uint8 on/off channel bits of the alphabet, in ``COLOR_NAMES`` order.
COLORS: np.ndarray = np.array(
    [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 1, 1], [1, 0, 1], [1, 1, 0]], dtype=np.uint8
)
COLORS.setflags(write=False)

# Colour index for each 3-bit sign pattern r*4 + g*2 + b (-1: all off / all on).
_BITS_TO_COLOR = np.full(8, -1, dtype=np.int64)
for _i, (_r, _g, _b) in enumerate(COLORS):
    _BITS_TO_COLOR[4 * _r + 2 * _g + _b] = _i
_BITS_TO_COLOR.setflags(write=False)


def complement(colors: np.ndarray) -> np.ndarray:
    """Complementary colours ``255 - colors``.

    Parameters
    ----------
    colors : ndarray, uint8, any shape
        Colours or images with values in 0..255.

    Returns
    -------
    ndarray, uint8, same shape
    """
    return (255 - np.asarray(colors, dtype=np.int64)).astype(np.uint8)


def classify_colors(diff: np.ndarray, threshold: float, n_colors: int = 6) -> np.ndarray:
    """Colour index from the signed difference of a pattern and its complement.

    Parameters
    ----------
    diff : ndarray, (..., 3)
        Per-channel signed difference, pattern minus complement (RGB order).
        A positive value means the channel is on.
    threshold : float
        Channels with ``|diff| <= threshold`` are ambiguous.
    n_colors : int
        Size of the alphabet in use; indices ``>= n_colors`` are rejected.

    Returns
    -------
    ndarray, int64, (...)
        Colour index in ``0..n_colors-1``, or -1 where a channel is ambiguous,
        the sign pattern is all on / all off, or the colour is not in use.
    """
    d = np.asarray(diff, dtype=np.float64)
    if d.shape[-1:] != (3,):
        raise ValueError(f"diff must have shape (..., 3), got {d.shape}")
    on = d > threshold
    ambiguous = np.any(np.abs(d) <= threshold, axis=-1) | np.any(np.isnan(d), axis=-1)
    bits = 4 * on[..., 0] + 2 * on[..., 1] + on[..., 2]
    index = _BITS_TO_COLOR[bits]
    return np.where(ambiguous | (index >= n_colors), -1, index)


def _eulerian_circuit(n_colors: int, n_patterns: int) -> np.ndarray:
    """Deterministic Hierholzer circuit from vertex 0, neighbours in increasing id.

    Vertex id of colour tuple ``(c_0, ..., c_{s-1})`` is ``sum c_k b**(s-1-k)``.
    Returns the closed vertex sequence, shape (n_edges + 1,).
    """
    b, s = n_colors, n_patterns
    tuples = np.array(np.unravel_index(np.arange(b**s), (b,) * s)).T  # (V, s)
    differs = np.all(tuples[:, None, :] != tuples[None, :, :], axis=-1)  # (V, V)
    adjacency = [np.flatnonzero(row).tolist() for row in differs]
    next_edge = [0] * len(adjacency)
    stack, circuit = [0], []
    while stack:
        v = stack[-1]
        if next_edge[v] < len(adjacency[v]):
            stack.append(adjacency[v][next_edge[v]])
            next_edge[v] += 1
        else:
            circuit.append(stack.pop())
    circuit.reverse()
    return tuples[np.array(circuit)]


class BCSLCode:
    """A (b,s)-BCSL stripe code.

    Parameters
    ----------
    n_colors : int
        Number of colours ``b``, 2..6 (the first ``b`` of RGBCMY).
    n_patterns : int
        Number of patterns ``s`` >= 1.

    Attributes
    ----------
    stripes : ndarray, int64, (n_stripes, s)
        Colour index of every stripe in every pattern.
    boundary_codes : ndarray, int64, (n_boundaries, 2, s)
        ``[i, 0]`` colours left of boundary ``i`` (stripe ``i``), ``[i, 1]``
        colours right of it (stripe ``i + 1``).
    """

    def __init__(self, n_colors: int = 6, n_patterns: int = 2) -> None:
        if not 2 <= n_colors <= len(COLOR_NAMES):
            raise ValueError(f"n_colors must be in 2..6, got {n_colors}")
        if n_patterns < 1:
            raise ValueError(f"n_patterns must be >= 1, got {n_patterns}")
        self.n_colors = int(n_colors)
        self.n_patterns = int(n_patterns)
        self.stripes = _eulerian_circuit(self.n_colors, self.n_patterns).astype(np.int64)
        self.boundary_codes = np.stack([self.stripes[:-1], self.stripes[1:]], axis=1)
        table = np.full(self.n_colors ** (2 * self.n_patterns), -1, dtype=np.int64)
        keys = self._keys(self.boundary_codes[:, 0], self.boundary_codes[:, 1])
        table[keys] = np.arange(len(keys))
        self._table = table
        for a in (self.stripes, self.boundary_codes, self._table):
            a.setflags(write=False)

    def __repr__(self) -> str:
        return f"BCSLCode(n_colors={self.n_colors}, n_patterns={self.n_patterns})"

    @property
    def n_stripes(self) -> int:
        """Number of stripes, ``n_boundaries + 1``."""
        return len(self.stripes)

    @property
    def n_boundaries(self) -> int:
        """Number of boundaries, ``(b * (b - 1))**s``."""
        return len(self.boundary_codes)

    def _keys(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        weights = self.n_colors ** np.arange(2 * self.n_patterns - 1, -1, -1)
        return np.concatenate([left, right], axis=-1) @ weights

    def decode(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        """Boundary index from the colours on either side, by table look-up.

        Parameters
        ----------
        left, right : array_like, int, (..., s)
            Colour index left / right of the boundary in every pattern
            (negative values, e.g. -1 from :func:`classify_colors`, are allowed).

        Returns
        -------
        ndarray, int64, (...)
            Boundary index ``i`` (between stripes ``i`` and ``i + 1``), or -1
            for a code that does not occur (including equal colours or any
            colour index out of range).
        """
        left = np.asarray(left, dtype=np.int64)
        right = np.asarray(right, dtype=np.int64)
        s = self.n_patterns
        if left.shape[-1:] != (s,) or right.shape[-1:] != (s,):
            raise ValueError(
                f"left/right must have shape (..., {s}), got {left.shape}, {right.shape}"
            )
        left, right = np.broadcast_arrays(left, right)
        valid = np.all((left >= 0) & (left < self.n_colors), axis=-1)
        valid &= np.all((right >= 0) & (right < self.n_colors), axis=-1)
        clip = self.n_colors - 1
        keys = self._keys(np.clip(left, 0, clip), np.clip(right, 0, clip))
        return np.where(valid, self._table[keys], -1)

    def pattern_colors(self, pattern: int, complement: bool = False) -> np.ndarray:
        """RGB colour of every stripe in one pattern.

        Parameters
        ----------
        pattern : int
            Pattern index in ``0..s-1``.
        complement : bool
            Return the complementary colours ``255 - colour`` instead.

        Returns
        -------
        ndarray, uint8, (n_stripes, 3)
            Values in {0, 255}.
        """
        if not 0 <= pattern < self.n_patterns:
            raise ValueError(f"pattern must be in 0..{self.n_patterns - 1}, got {pattern}")
        bits = COLORS[self.stripes[:, pattern]]
        if complement:
            bits = 1 - bits
        return (bits * 255).astype(np.uint8)

    def window(self, start: int, count: int) -> CodeWindow:
        """The contiguous run of ``count`` stripes from stripe ``start``.

        Parameters
        ----------
        start : int
            First stripe of the window.
        count : int
            Number of stripes, >= 2; ``start + count <= n_stripes``.

        Returns
        -------
        CodeWindow
        """
        return CodeWindow(self, int(start), int(count))

    def projector_image(
        self,
        pattern: int,
        complement: bool = False,
        width: int = 1024,
        height: int = 768,
        stripe_width_px: float = 12.0,
        start: int = 0,
        count: int | None = None,
    ) -> np.ndarray:
        """Vertical-stripe projector image of one pattern.

        Pixel column ``x`` shows stripe ``start + floor((x + 0.5) / stripe_width_px)``.

        Parameters
        ----------
        pattern : int
            Pattern index.
        complement : bool
            Draw the complementary colours.
        width, height : int
            Image size in projector pixels.
        stripe_width_px : float
            Stripe width in projector pixels (> 0; need not be an integer).
        start : int
            Stripe shown at the left edge.
        count : int or None
            Number of stripes drawn; columns beyond them are black (0 in both
            the pattern and its complement).  None fills the whole width, and
            then the code must have enough stripes.

        Returns
        -------
        ndarray, uint8, (height, width, 3)
        """
        if stripe_width_px <= 0:
            raise ValueError(f"stripe_width_px must be > 0, got {stripe_width_px}")
        rel = np.floor((np.arange(width) + 0.5) / stripe_width_px).astype(np.int64)
        absolute = start + rel
        if count is None:
            if start < 0 or absolute[-1] >= self.n_stripes:
                raise ValueError(
                    f"stripes {start}..{absolute[-1]} needed to fill {width} px, "
                    f"code has stripes 0..{self.n_stripes - 1}"
                )
            lit = np.ones(width, dtype=bool)
        else:
            CodeWindow(self, int(start), int(count))  # validates the range
            lit = rel < count
        colors = self.pattern_colors(pattern, complement)
        row = np.zeros((width, 3), dtype=np.uint8)
        row[lit] = colors[absolute[lit]]
        return np.broadcast_to(row, (height, width, 3)).copy()

    @staticmethod
    def boundary_column(index: np.ndarray, stripe_width_px: float, start: int = 0) -> np.ndarray:
        """Projector x coordinate of boundary ``index``.

        Parameters
        ----------
        index : array_like, int, (...)
            Absolute boundary index (between stripes ``index`` and ``index + 1``).
        stripe_width_px : float
            Stripe width in projector pixels.
        start : int
            Stripe at the left edge of the projector image.

        Returns
        -------
        ndarray, float64, (...)
            ``(index - start + 1) * stripe_width_px - 0.5`` (pixel centres at
            integer x, so the boundary lies between two pixel centres).
        """
        index = np.asarray(index, dtype=np.float64)
        return (index - start + 1) * stripe_width_px - 0.5


@dataclass(frozen=True)
class CodeWindow:
    """A contiguous window of a code: the stripes actually projected.

    Attributes
    ----------
    code : BCSLCode
    start : int
        Absolute index of the first stripe.
    count : int
        Number of stripes; the window holds boundaries ``start .. start+count-2``.
    """

    code: BCSLCode
    start: int
    count: int

    def __post_init__(self) -> None:
        if self.count < 2 or self.start < 0 or self.start + self.count > self.code.n_stripes:
            raise ValueError(
                f"window start={self.start} count={self.count} must satisfy count >= 2 and "
                f"0 <= start, start + count <= {self.code.n_stripes}"
            )

    @property
    def stripes(self) -> np.ndarray:
        """ndarray, int64, (count, s): colour indices of the window's stripes."""
        return self.code.stripes[self.start : self.start + self.count]

    @property
    def boundary_indices(self) -> np.ndarray:
        """ndarray, int64, (count - 1,): absolute indices of the window's boundaries."""
        return np.arange(self.start, self.start + self.count - 1)

    def decode(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        """Absolute boundary index, or -1 for codes not in this window.

        Parameters
        ----------
        left, right : array_like, int, (..., s)
            As in :meth:`BCSLCode.decode`.

        Returns
        -------
        ndarray, int64, (...)
        """
        index = self.code.decode(left, right)
        inside = (index >= self.start) & (index < self.start + self.count - 1)
        return np.where(inside, index, -1)

    def projector_image(
        self,
        pattern: int,
        complement: bool = False,
        width: int = 1024,
        height: int = 768,
        stripe_width_px: float = 12.0,
    ) -> np.ndarray:
        """Projector image of the window (see :meth:`BCSLCode.projector_image`).

        Returns
        -------
        ndarray, uint8, (height, width, 3)
        """
        return self.code.projector_image(
            pattern, complement, width, height, stripe_width_px, self.start, self.count
        )

    def boundary_column(self, index: np.ndarray, stripe_width_px: float) -> np.ndarray:
        """Projector x coordinate of absolute boundary ``index`` (float64, same shape)."""
        return self.code.boundary_column(index, stripe_width_px, self.start)


@lru_cache(maxsize=16)
def bcsl_code(n_colors: int = 6, n_patterns: int = 2) -> BCSLCode:
    """Shared, cached :class:`BCSLCode` (its arrays are read-only)."""
    return BCSLCode(n_colors, n_patterns)
