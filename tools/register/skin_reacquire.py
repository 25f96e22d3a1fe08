"""Skin points found again against the reference image where the skin tracks were lost.

Lucas-Kanade from the reference frame's patch fails where the skin stretches (a laugh's lips
and jaw): the patch no longer looks like the skin it came from. Warped by the local image
affine a predicted mesh gives (each vertex's neighbours from the reference frame to this one),
it looks alike again, and LK from the warped patch, started at the predicted position, finds
where the skin went: an absolute correspondence, not a frame-to-frame one, so it does not
inherit the prediction's error.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class ReacquireParams:
    """Where skin is looked for again, and which hits are kept."""

    min_deformation_mm: float = 5.0  # only vertices predicted this far from the rigid motion
    window: int = 31  # LK window, tracking-image pixels
    levels: int = 2  # LK pyramid levels
    fb_threshold_px: float = 2.0  # largest forward-backward error kept


def local_affines(
    reference: np.ndarray, guess: np.ndarray, centres: np.ndarray, rings: list[np.ndarray]
) -> np.ndarray:
    """The image affine (m, 2, 2) at each of the points `centres` (m,) that takes its
    neighbours' (`rings`, one index array per centre) offsets at the reference (n, 2) to their
    offsets in the guess (n, 2)."""
    out = np.tile(np.eye(2), (len(centres), 1, 1))
    for i, (c, ring) in enumerate(zip(centres, rings, strict=True)):
        if len(ring) < 2:
            continue
        src, dst = reference[ring] - reference[c], guess[ring] - guess[c]
        solution, *_ = np.linalg.lstsq(src, dst, rcond=None)  # dst = src @ solution
        out[i] = solution.T
    return out


def reacquire(
    reference_image: np.ndarray,
    image: np.ndarray,
    reference: np.ndarray,
    guess: np.ndarray,
    affines: np.ndarray,
    params: ReacquireParams | None = None,
) -> np.ndarray:
    """Where points (n, 2) of `reference_image` are in `image` (grey, same size): LK from the
    reference patch warped by each point's affine (n, 2, 2), started at `guess` (n, 2);
    NaN rows where LK fails, the warp folds, or the forward-backward check rejects it."""
    p = params or ReacquireParams()
    half = p.window * 2**p.levels // 2 + p.window
    size = (2 * half + 1, 2 * half + 1)
    lk = dict(winSize=(p.window, p.window), maxLevel=p.levels, flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
    out = np.full((len(reference), 2), np.nan)
    for i, (a, g, A) in enumerate(zip(reference, guess, affines, strict=True)):
        if not np.isfinite([*a, *g]).all() or abs(np.linalg.det(A)) < 0.2:
            continue
        origin = np.round(g) - half
        inverse = np.linalg.inv(A)  # window pixel w -> reference pixel a + inverse (w + o - g)
        shift = a + inverse @ (origin - g)
        warped = cv2.warpAffine(
            reference_image, np.column_stack([inverse, shift]), size,
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE,
        )  # fmt: skip
        window = cv2.getRectSubPix(image, size, tuple(origin + half))
        start = (g - origin).astype(np.float32)[None]
        found, ok, _ = cv2.calcOpticalFlowPyrLK(warped, window, start, start.copy(), **lk)
        if not ok[0, 0]:
            continue
        back, ok, _ = cv2.calcOpticalFlowPyrLK(window, warped, found, start.copy(), **lk)
        if ok[0, 0] and np.linalg.norm(back - start) <= p.fb_threshold_px:
            out[i] = found[0] + origin
    return out
