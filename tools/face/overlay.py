"""Pictures of what a stage made, drawn over the texture: decoded range points coloured by
depth (decoding), the fitted mesh and the tracked feature points (registration, the paper's
Fig. 4 and 5a)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from matplotlib import colormaps

TEXTURE_ROW_OFFSET = 0.25  # decoded texture row r sits at field-0 coordinate y = r + 0.25
MESH_COLOUR = (90, 230, 255)
FEATURE_COLOUR = (255, 60, 40)
LANDMARK_COLOUR = (60, 255, 90)


@dataclass(frozen=True)
class TextureGeometry:
    """Where pixel coordinates fall on a texture image: a camera field's texture has half
    the rows of the frame (row r at y = r + 0.25); a scanner's image is square-pixelled."""

    row_scale: int = 2  # image rows drawn per texture row for square pixels
    row_offset: float = TEXTURE_ROW_OFFSET

    def enlarge(self, texture: np.ndarray, scale: int) -> np.ndarray:
        """The texture (H, W, 3) enlarged `scale` x, rows `row_scale` x more, float32."""
        rows = scale * self.row_scale
        return np.repeat(np.repeat(texture, rows, axis=0), scale, axis=1).astype(np.float32)

    def to_image(self, pixels: np.ndarray, scale: int) -> np.ndarray:
        """Positions (n, 2) on the enlarged image of pixel coordinates (n, 2)."""
        x = (pixels[:, 0] + 0.5) * scale - 0.5
        y = (pixels[:, 1] - self.row_offset + 0.5) * scale * self.row_scale - 0.5
        return np.column_stack([x, y])


FIELD = TextureGeometry()
SQUARE = TextureGeometry(row_scale=1, row_offset=0.0)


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
    big = FIELD.enlarge(texture, scale) * 0.6  # dim the texture so the points stand out
    if len(depth):
        lo = np.percentile(depth, 2) if vmin is None else vmin
        hi = np.percentile(depth, 98) if vmax is None else vmax
        colors = colormaps["turbo"](np.clip((depth - lo) / max(hi - lo, 1e-6), 0, 1))[:, :3] * 255
        at = np.round(FIELD.to_image(pixels, scale)).astype(int)
        cols = np.clip(at[:, 0], 0, big.shape[1] - 1)
        rows = np.clip(at[:, 1], 0, big.shape[0] - 1)
        for dr in (-1, 0, 1):
            big[np.clip(rows + dr, 0, big.shape[0] - 1), cols] = colors
    return np.clip(big, 0, 255).astype(np.uint8)


def fit_overlay(
    texture: np.ndarray,
    vertex_pixels: np.ndarray,
    faces: np.ndarray,
    facing: np.ndarray,
    features: np.ndarray,
    *,
    geometry: TextureGeometry = FIELD,
    scale: int = 2,
    landmarks: np.ndarray | None = None,
    marker: int | None = None,
) -> np.ndarray:
    """The texture (H, W, 3) uint8, enlarged, with a fitted mesh's quads (F, 4) drawn where
    `facing` (F,) (toward the camera) from its vertices' pixels (V, 2), the tracked
    feature points (L, 2) as crosses and given `landmarks` (pixels, (M, 2)) as circles;
    NaN points (lost) are left out; markers are sized by `marker` (default `scale`)."""
    big = np.ascontiguousarray(np.clip(geometry.enlarge(texture, scale) * 0.8, 0, 255))
    big = big.astype(np.uint8)
    shift = 4  # cv2 draws at 1/16 px
    at = geometry.to_image(np.asarray(vertex_pixels, np.float64), scale)
    quads = faces[facing & np.isfinite(at[faces]).all(axis=(1, 2))]
    polylines = [np.round(at[q] * 2**shift).astype(np.int32) for q in quads]
    cv2.polylines(big, polylines, True, MESH_COLOUR, 1, cv2.LINE_AA, shift)
    marker = scale if marker is None else marker
    points = geometry.to_image(np.asarray(features, np.float64), scale)
    for x, y in np.round(points[np.isfinite(points).all(axis=1)]).astype(int):
        cv2.drawMarker(big, (int(x), int(y)), FEATURE_COLOUR, cv2.MARKER_CROSS, 4 * marker, 2)
    if landmarks is not None:
        marks = geometry.to_image(np.asarray(landmarks, np.float64).reshape(-1, 2), scale)
        for x, y in np.round(marks[np.isfinite(marks).all(axis=1)]).astype(int):
            cv2.circle(big, (int(x), int(y)), 2 * marker, LANDMARK_COLOUR, 1, cv2.LINE_AA)
    return big


def facing_camera(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Quads (F, 4) of a camera-frame mesh (V, 3) that face the camera (F,) bool: their
    normal points back along the ray to them (the camera looks along +z)."""
    q = vertices[faces].astype(np.float64)
    normal = np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 1])
    return (normal * q.mean(axis=1)).sum(axis=1) < 0
