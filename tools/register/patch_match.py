"""Which of two tracks of a skin point still looks like the skin it started on.

LK and the dense flow follow a mouth's skin by different means, and where they part (by more
than `RegistrationParams.lk_slip_mm`) one has slid. In a laugh it is LK, whose window slides
on stretching skin; as a surprise's open jaw closes again it is the flow, which carried the
lower lip and the chin 7-12 mm sideways along their even texture while LK's survivors stayed
within 1.5 mm (development seed 3). The track whose image patch correlates better with the
point's patch in the reference frame is kept: zero-mean normalised cross-correlation of the
tracker's detail images, which the shading under a turning head does not change.
"""

from __future__ import annotations

import cv2
import numpy as np

PATCH_PX = 15  # side of the compared square, tracking-image pixels (LK's window: 21)


def patch_correlation(
    reference: np.ndarray, at: np.ndarray, image: np.ndarray, points: np.ndarray
) -> np.ndarray:
    """Zero-mean normalised cross-correlation (m,) between the patches of `reference` around
    `at` (m, 2) and of `image` around `points` (m, 2) (tracking-image pixels, sub-pixel); -1
    where a patch is flat or a point is not finite."""
    out = np.full(len(points), -1.0)
    size = (PATCH_PX, PATCH_PX)
    a_image, b_image = reference.astype(np.float32), image.astype(np.float32)
    for i, (a, b) in enumerate(zip(at, points, strict=True)):
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            continue
        pa = cv2.getRectSubPix(a_image, size, (float(a[0]), float(a[1]))).ravel()
        pb = cv2.getRectSubPix(b_image, size, (float(b[0]), float(b[1]))).ravel()
        pa, pb = pa - pa.mean(), pb - pb.mean()
        norm = np.linalg.norm(pa) * np.linalg.norm(pb)
        if norm > 1e-6:
            out[i] = float(pa @ pb / norm)
    return out
