"""A subject's anatomical frame: landmarks, axes, scales and masks measured on its neutral face.

Action units are defined in this frame, so the same action unit is scaled and oriented by
each subject's own features and moves different faces differently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gem3d.tools.face.mean_face import uv_to_plane
from gem3d.tools.face.topology import FaceModel

REFERENCE_MOUTH_WIDTH = 49.8  # mm, mouth-corner distance of the generic model
TETHER_RADIUS = 7.0  # mm: skin near a rigid vertex (canthal tendons, nasal bones) stays put


def _smoothstep(t: np.ndarray) -> np.ndarray:
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


@dataclass(frozen=True)
class Anatomy:
    """Landmarks (head frame, mm), axes and region masks of one neutral dense face."""

    vertices: np.ndarray  # (Vd, 3) neutral dense vertices
    landmarks: dict[str, np.ndarray]  # feature name -> (3,)
    axes: np.ndarray  # (3, 3) rows: lateral (toward the subject's left), up, forward
    mouth_scale: float  # mouth width relative to the generic model
    eye_scale: float  # eye distance relative to the generic model
    face_scale: float  # eye-line-to-chin height relative to the generic model
    below_lips: np.ndarray  # (Vd,) 0..1, the part of the face the jaw carries
    lower_lip_side: np.ndarray  # (Vd,) bool, vertices on the lower side of the lip slit
    upper_lid: np.ndarray  # (Vd,) 0..1, upper eyelid skin near the eye openings
    lower_lid: np.ndarray  # (Vd,) 0..1, lower eyelid skin near the eye openings
    mobility: np.ndarray  # (Vd,) 0..1, how freely skin moves: 0 where it is tied to bone

    def local(self, points: np.ndarray, origin: np.ndarray) -> np.ndarray:
        """Coordinates of points (n, 3) relative to origin, in this subject's axes."""
        return (points - origin) @ self.axes.T

    def direction(self, lateral: float, up: float, forward: float) -> np.ndarray:
        """A vector given in this subject's axes, in head-frame coordinates."""
        return np.array([lateral, up, forward]) @ self.axes


def _axes(lm: dict[str, np.ndarray]) -> np.ndarray:
    lateral = (lm["left_eye_inner"] - lm["right_eye_inner"]) + (
        lm["left_eye_outer"] - lm["right_eye_outer"]
    )
    lateral /= np.linalg.norm(lateral)
    eyes = 0.5 * (lm["left_eye_inner"] + lm["right_eye_inner"])
    mouth = 0.5 * (lm["left_mouth_corner"] + lm["right_mouth_corner"])
    up = eyes - mouth
    up -= (up @ lateral) * lateral
    up /= np.linalg.norm(up)
    return np.stack([lateral, up, np.cross(lateral, up)])


def measure_anatomy(model: FaceModel, neutral: np.ndarray) -> Anatomy:
    """Measure the anatomical frame of a neutral dense face (ndarray (Vd, 3), head frame)."""
    neutral = np.asarray(neutral, dtype=float)
    lm = {name: neutral[model.feature(name, dense=True)] for name in model.feature_names}
    ref = {
        name: model.dense_vertices[model.feature(name, dense=True)] for name in model.feature_names
    }

    def width(points: dict, a: str, b: str) -> float:
        return float(np.linalg.norm(points[a] - points[b]))

    def eye_distance(points: dict) -> float:
        right = 0.5 * (points["right_eye_inner"] + points["right_eye_outer"])
        left = 0.5 * (points["left_eye_inner"] + points["left_eye_outer"])
        return float(np.linalg.norm(left - right))

    def height(points: dict) -> float:
        eyes = 0.5 * (points["left_eye_inner"] + points["right_eye_inner"])
        return float(np.linalg.norm(eyes - points["chin"]))

    xy = uv_to_plane(model.dense_uv)
    upper, lower = model.dense_lip_pairs[:, 0], model.dense_lip_pairs[:, 1]
    order = np.argsort(xy[upper, 0])
    lip_x, lip_y = xy[upper[order], 0], xy[upper[order], 1]
    line = np.interp(xy[:, 0], lip_x, lip_y)  # the lip line, extended flat past the corners
    below = _smoothstep((line - xy[:, 1]) / 10.0 + 0.5)
    inside = np.abs(xy[:, 0]) <= lip_x.max()
    below = np.where(inside, (xy[:, 1] < line).astype(float), below)
    lower_side = np.zeros(len(neutral), bool)
    lower_side[lower] = True
    below[lower], below[upper] = 1.0, 0.0
    eye_y = 0.5 * (
        xy[model.feature("right_upper_lid", dense=True), 1]
        + xy[model.feature("right_lower_lid", dense=True), 1]
    )
    eye_region = np.exp(
        -0.5 * ((np.abs(xy[:, 0]) - 31.5) / 13.0) ** 2 - 0.5 * ((xy[:, 1] - eye_y) / 9.0) ** 2
    )
    rigid = neutral[np.asarray(model.dense_rigid)]
    d2 = ((neutral[:, None, :] - rigid[None, :, :]) ** 2).sum(axis=2)
    mobility = np.prod(1.0 - np.exp(-0.5 * d2 / TETHER_RADIUS**2), axis=1)
    return Anatomy(
        vertices=neutral,
        landmarks=lm,
        axes=_axes(lm),
        mouth_scale=width(lm, "left_mouth_corner", "right_mouth_corner") / REFERENCE_MOUTH_WIDTH,
        eye_scale=eye_distance(lm) / eye_distance(ref),
        face_scale=height(lm) / height(ref),
        below_lips=below,
        lower_lip_side=lower_side,
        upper_lid=eye_region * (xy[:, 1] > eye_y),
        lower_lid=eye_region * (xy[:, 1] <= eye_y),
        mobility=mobility,
    )
