"""Vertex errors pooled over any number of frames in bounded memory: RMS and percentiles.

A database's dense errors (thousands of vertices times thousands of frames) do not fit in
memory at once; scoring adds each video's errors to pools and forgets them. RMS is exact
(a running sum of squares); percentiles come from a histogram of geometric bins, each
`RATIO` times the one before, so a percentile is off by at most 0.1 % of its value (below
`FLOOR_MM` everything is one bin: such errors are rounding).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FLOOR_MM = 1e-4  # the first bin's top: errors below it are the float32 rounding of a mesh
CEILING_MM = 1e3  # the last bin's bottom: larger errors share it (their max is kept exactly)
RATIO = 1.002  # each bin's top over its bottom
_STEPS = int(np.ceil(np.log(CEILING_MM / FLOOR_MM) / np.log(RATIO)))
#: bin k holds errors in [EDGES[k], EDGES[k + 1]); bin 0 starts at 0
EDGES = np.concatenate([[0.0], FLOOR_MM * RATIO ** np.arange(_STEPS + 1)])


def _bins(errors: np.ndarray) -> np.ndarray:
    """Each error's bin: 0 below FLOOR_MM, then k = 1 + floor(log_RATIO(e / FLOOR_MM))."""
    safe = np.maximum(errors, FLOOR_MM)
    k = 1 + np.floor(np.log(safe / FLOOR_MM) / np.log(RATIO)).astype(np.int64)
    return np.where(errors < FLOOR_MM, 0, np.minimum(k, len(EDGES) - 1))


@dataclass
class ErrorPool:
    """Non-negative errors (mm, or degrees) seen so far: count, sum, sum of squares, maximum,
    histogram."""

    count: int = 0
    total: float = 0.0
    sum_squares: float = 0.0
    max: float = 0.0
    histogram: np.ndarray = field(default_factory=lambda: np.zeros(len(EDGES), np.int64))

    def add(self, errors: np.ndarray) -> None:
        """Pool these errors (any shape)."""
        e = np.asarray(errors, np.float64).ravel()
        if not len(e):
            return
        self.count += len(e)
        self.total += float(e.sum())
        self.sum_squares += float((e**2).sum())
        self.max = max(self.max, float(e.max()))
        self.histogram += np.bincount(_bins(e), minlength=len(EDGES))

    def merge(self, other: ErrorPool) -> None:
        """Pool another pool's errors too."""
        self.count += other.count
        self.total += other.total
        self.sum_squares += other.sum_squares
        self.max = max(self.max, other.max)
        self.histogram += other.histogram

    @property
    def mean(self) -> float:
        """mean(e); NaN when empty."""
        return self.total / self.count if self.count else float("nan")

    @property
    def rms(self) -> float:
        """sqrt(mean(e^2)); NaN when empty."""
        return float(np.sqrt(self.sum_squares / self.count)) if self.count else float("nan")

    def percentile(self, q: float) -> float:
        """The q-th percentile (0..100), interpolated inside its bin; NaN when empty."""
        if not self.count:
            return float("nan")
        rank = q / 100 * self.count
        cumulative = np.cumsum(self.histogram)
        k = int(np.searchsorted(cumulative, rank, side="left"))
        below = cumulative[k - 1] if k else 0
        lo = EDGES[k]
        hi = EDGES[k + 1] if k + 1 < len(EDGES) else self.max
        inside = (rank - below) / max(self.histogram[k], 1)
        return float(min(lo + inside * (hi - lo), self.max))
