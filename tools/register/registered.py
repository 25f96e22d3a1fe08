"""What registration produces for one video: the contents of its part of the database."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class RegisteredVideo:
    """One registered video, in the database's conventions (camera frame, mm, field pixels;
    a scanned video: its camera's pixels, or the scanner's frame when it has no camera).

    The head frame is the one the reference frame's fit (the subject's neutral) defines
    (`sequence_fit.head_frame`: turned as it is most probable under the population's shape
    model, its origin between the inner eye corners): `rotation`/`translation` map it to the
    camera, and ``rotation.T @ (coarse - translation)`` is the local deformation.
    """

    video_id: str
    attrs: dict[str, Any]  # subject, session, expression, kind, fps, style, ...
    texture: np.ndarray | None  # (T, Hf, Wf, 3) uint8; None: no images (some scans)
    range_points: list[np.ndarray] | None  # T arrays (n_t, 3) float32, camera frame
    range_pixels: list[np.ndarray] | None  # T arrays (n_t, 2) float32, field-0 pixels; None
    # with range points: a scanned video without a camera (its scans' vertices)
    feature_points: np.ndarray | None  # (T, L, 2) float32, NaN where lost; None: not tracked
    coarse: np.ndarray  # (T, V, 3) float32, camera frame
    dense: np.ndarray  # (T, Vd, 3) float32, camera frame
    rotation: np.ndarray  # (T, 3, 3) float32, head -> camera
    translation: np.ndarray  # (T, 3) float32, mm
    intensity: np.ndarray  # (T,) float32, 0 neutral .. 1 apex
    intensity_source: str  # "annotated" or "derived"
    apex_frame: int
    valid: np.ndarray  # (T,) bool
    reason: np.ndarray  # (T,) uint8, the schema's frame_reason codes
    ground_truth: dict[str, np.ndarray] | None = None  # copied along from the captures
    messages: list[str] = field(default_factory=list)  # what was flagged, for the summary
    landmarks: np.ndarray | None = None  # (T, L, 3) float32 given with scans, NaN where missing
    camera: dict[str, np.ndarray] | None = None  # a scanned video's camera: matrix, distortion,
    # resolution (its texture, range pixels and feature points refer to it)
    neutral_source: str = "first_frame"  # "annotated": fitted from a neutral mesh by hand
    residuals: dict[str, np.ndarray] | None = None  # (T,) float32 each: a scanned fit's
    # distances to its own scans and landmarks (`scan_residuals.frame_residuals`), NaN where none

    @property
    def n_frames(self) -> int:
        return len(self.coarse)
