"""Where the generator's world sits in front of the capture rig's camera."""

from __future__ import annotations

import numpy as np

WORKING_DISTANCE_MM = 750.0  # head's rest position in front of the camera
REST_HEIGHT_MM = -30.0  # camera y of the head origin: the face's middle (nose) on the optical axis
# world frame: y up, z toward the camera; camera frame (OpenCV): y down, +z into the scene
WORLD_TO_CAMERA_ROTATION = np.diag([1.0, -1.0, -1.0])


def world_to_camera(points: np.ndarray, distance: float = WORKING_DISTANCE_MM) -> np.ndarray:
    """World points (..., 3) in the camera frame, the head's rest position at `distance`."""
    return points @ WORLD_TO_CAMERA_ROTATION.T + (0.0, REST_HEIGHT_MM, distance)


def pose_to_camera(
    rotation: np.ndarray, translation: np.ndarray, distance: float = WORKING_DISTANCE_MM
) -> tuple[np.ndarray, np.ndarray]:
    """Head-to-world poses (T, 3, 3), (T, 3) as head-to-camera poses."""
    return WORLD_TO_CAMERA_ROTATION @ rotation, world_to_camera(translation, distance)


def posed(vertices: np.ndarray, rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """Head-frame vertices (T, V, 3) moved by poses: X = R X_head + t."""
    return np.einsum("tij,tvj->tvi", rotation, vertices) + translation[:, None, :]
