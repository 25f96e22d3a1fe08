"""A video's intensity labels: annotated where the input carries them, else derived from the
fit's local deformation against the subject's neutral.

The derived intensity of a frame is its feature points' displacement from the neutral,
measured in mm and mapped onto 0..1 with two fixed ends, not with the video's own extremes:
a per-video stretch turns the fit's noise into expression (three copies of one scan read 0,
0.47 and 1 that way).

- `NOISE_FLOOR_MM`, 1.5 mm: the fit's noise in a magnitude. Below it a frame counts as
  neutral (0); above it, it is taken off in quadrature (independent errors add so), which
  bends the scale least where the expression is clear. Measured on simulated fits (captures
  and landmark scans of the tiny preset): frames whose truth is neutral read 0.9-1.7 mm, the
  fit's error of one feature point's displacement being 0.5-1.0 mm median and 1.0-1.5 mm at
  the 90th percentile; the same scan fitted three times reads under 0.1 mm.
- `FULL_APEX_MM`, 3 mm: the least a video's peak is taken to be when it maps to 1. A video
  that moves more maps its own peak to 1, as before; one that moves less (a face held still,
  a faint expression) is scaled by 3 mm instead, so its noise stays near 0. 3 mm is the 5th
  percentile of the apex magnitudes of the synthetic population's basic videos (2.8 mm over
  8 subjects x 6 expressions, median 5.9 mm) and twice the noise floor.
"""

from __future__ import annotations

import numpy as np

from gem3d.tools.face.pose import rigid_align
from gem3d.tools.face.topology import generic_model

NOISE_FLOOR_MM = 1.5
FULL_APEX_MM = 3.0
SMOOTHING = 5  # frames of the moving average over the magnitudes


def derived_intensity(local: np.ndarray, neutral: np.ndarray) -> tuple[np.ndarray, int]:
    """Intensity (T,) of each frame's points (T, n, 3) against the neutral's (n, 3), and the
    apex frame (the largest magnitude).

    Each frame is first rigidly aligned to the neutral: what is left of the pose's error is
    not expression. Its magnitude m is the 90th percentile of the points' displacements, not
    their RMS (an expression moves part of the face, and the mean over all of it dilutes it
    with the fit's noise), averaged over `SMOOTHING` frames. Then

        intensity = sqrt(max(m^2 - floor^2, 0) / (scale^2 - floor^2)),
        floor = NOISE_FLOOR_MM,  scale = max(max over the video of m, FULL_APEX_MM).
    """
    aligned = np.stack([rigid_align(x, neutral) for x in local])
    magnitude = np.percentile(np.linalg.norm(aligned - neutral, axis=2), 90, axis=1)
    pad = SMOOTHING // 2
    window = np.ones(SMOOTHING) / SMOOTHING
    smooth = np.convolve(np.pad(magnitude, pad, mode="edge"), window, mode="valid")
    scale = max(float(smooth.max()), FULL_APEX_MM)
    above = np.maximum(smooth**2 - NOISE_FLOOR_MM**2, 0) / (scale**2 - NOISE_FLOOR_MM**2)
    intensity = np.sqrt(above)
    return intensity.astype(np.float32), int(np.argmax(smooth))


def video_labels(
    video, local: np.ndarray, reference: int, neutral: np.ndarray | None = None
) -> tuple[np.ndarray, int, str]:
    """The video's intensity (T,), apex frame and label source: annotated where the input
    `video` (its group, or None) carries per-frame intensity, else derived from the local
    deformation (T, V, 3) of the feature points (they are tracked and re-acquired on their
    own, while the skin between them drifts over a long video and would read as a slowly
    growing expression), against the reference frame's local shape, or against the subject's
    `neutral` coarse mesh (V, 3, any rigid frame) where its first frame need not be neutral
    (a neutral from the subject's Neutral scans)."""
    if video is not None and "labels/intensity" in video:
        intensity = video["labels/intensity"][()].astype(np.float32)
        apex = int(video["labels"].attrs.get("apex_frame", np.argmax(intensity)))
        return intensity, apex, "annotated"
    features = np.asarray(generic_model().coarse_features)
    base = local[reference] if neutral is None else np.asarray(neutral, np.float64)
    intensity, apex = derived_intensity(local[:, features], base[features])
    return intensity, apex, "derived"
