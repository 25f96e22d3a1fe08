"""Pictures of what a stage made: decoded range points over the texture, coloured by depth."""

from __future__ import annotations

import numpy as np
from matplotlib import colormaps

TEXTURE_ROW_OFFSET = 0.25  # decoded texture row r sits at field-0 coordinate y = r + 0.25


def depth_overlay(
    texture: np.ndarray,
    pixels: np.ndarray,
    depth: np.ndarray,
    *,
    scale: int = 2,
    vmin: float | None = None,
    vmax: float | None = None,
) -> np.ndarray:
    """The texture (H, W, 3) uint8, enlarged `scale` x (2 x rows for the field's half height),
    with each point (n, 2) field pixels drawn as a dot coloured by its depth (n,) mm."""
    h, w = texture.shape[:2]
    big = np.repeat(np.repeat(texture, 2 * scale, axis=0), scale, axis=1).astype(np.float32)
    big *= 0.6  # dim the texture so the points stand out
    if len(depth):
        lo = np.percentile(depth, 2) if vmin is None else vmin
        hi = np.percentile(depth, 98) if vmax is None else vmax
        colors = colormaps["turbo"](np.clip((depth - lo) / max(hi - lo, 1e-6), 0, 1))[:, :3] * 255
        cols = np.clip(np.round(pixels[:, 0] * scale).astype(int), 0, w * scale - 1)
        rows = np.clip(
            np.round((pixels[:, 1] - TEXTURE_ROW_OFFSET) * 2 * scale).astype(int),
            0,
            2 * h * scale - 1,
        )
        for dr in (-1, 0, 1):
            big[np.clip(rows + dr, 0, 2 * h * scale - 1), cols] = colors
    return np.clip(big, 0, 255).astype(np.uint8)
