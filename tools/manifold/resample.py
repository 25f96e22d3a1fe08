"""Duration normalisation (paper Sec. 4.2): a video's deformation vectors at equal intervals.

Every video is resampled to the same number of points by a cubic spline through its frames,
so a long and a short performance of one expression weigh alike in the manifold; each
resampled point keeps the fractional frame it stands for in its source video.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline


def resample_times(n_frames: int, length: int) -> np.ndarray:
    """The fractional source frames (length,) of `length` points at equal intervals."""
    if n_frames < 1 or length < 2:
        raise ValueError(f"cannot resample {n_frames} frames to {length} points")
    return np.linspace(0.0, n_frames - 1.0, length)


def resample(values: np.ndarray, length: int) -> tuple[np.ndarray, np.ndarray]:
    """`values` (T, ...) resampled to (length, ...) by a cubic spline over the frames.

    Returns the resampled values and the fractional frame (length,) of each; a video of a
    single frame is repeated."""
    values = np.asarray(values, np.float64)
    times = resample_times(len(values), length)
    if len(values) == 1:
        return np.repeat(values, length, axis=0), times
    return CubicSpline(np.arange(len(values)), values, axis=0)(times), times
