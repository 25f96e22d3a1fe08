"""The camera a database video's pixels and meshes refer to, and a view to draw it in.

A captured (or `--direct`) video is seen by one field of its session's camera; a textured
scan by its own camera. A scan without a camera (the `landmarks` and `registered` layouts)
has its meshes in the scanner's frame and nothing to draw them with: its view is a default
camera facing the subject's neutral head, as the generator's camera sees a head at rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gem3d.dataset.reader import GemFile
from gem3d.tools.face import scene
from gem3d.tools.face.overlay import FIELD, SQUARE, TextureGeometry
from gem3d.tools.face.render import Camera

from .captures_file import session_rig
from .rig import PinholeIntrinsics

#: the view of a video without a camera: 400 x 400 px, a head at rest about 270 px wide
DEFAULT_CAMERA = Camera(fx=1000.0, fy=1000.0, cx=199.5, cy=199.5, width=400, height=400)


def video_intrinsics(f: GemFile, video_id: str) -> tuple[PinholeIntrinsics, TextureGeometry] | None:
    """A scanned video's own camera, else one field of its session's; None where it has
    neither (a scan without a camera)."""
    v = f.video(video_id)
    if "camera" in v:
        width, height = (int(n) for n in v["camera/resolution"][()])
        camera = PinholeIntrinsics.from_matrix(
            v["camera/matrix"][()], width, height, v["camera/distortion"][()]
        )
        return camera, SQUARE
    session = v.attrs.get("session")
    if session is None:
        return None
    return session_rig(f, session).camera_field(0), FIELD


@dataclass(frozen=True)
class VideoView:
    """A renderer camera and the rigid move from the video's frame into it."""

    camera: Camera
    rotation: np.ndarray  # (3, 3)
    translation: np.ndarray  # (3,)
    row_scale: int  # image rows per camera row for square pixels (2 for a field)
    default: bool  # the video has no camera: a default one facing the head

    def __call__(self, vertices: np.ndarray) -> np.ndarray:
        """Points (..., 3) of the video's frame in the view's camera frame."""
        return vertices @ self.rotation.T + self.translation


def video_view(f: GemFile, video_id: str) -> VideoView:
    """The view a video is drawn in: its own camera (distortion ignored), or the default."""
    found = video_intrinsics(f, video_id)
    if found is not None:
        k, geometry = found
        camera = Camera(fx=k.fx, fy=k.fy, cx=k.cx, cy=k.cy, width=k.width, height=k.height)
        return VideoView(camera, np.eye(3), np.zeros(3), geometry.row_scale, False)
    neutral = f[f"subjects/{f.video(video_id).subject}/neutral"]
    R = neutral.array("rotation").astype(np.float64)
    t = neutral.array("translation").astype(np.float64)
    rotation = scene.WORLD_TO_CAMERA_ROTATION @ R.T  # the head frame, then the rest pose
    translation = scene.world_to_camera(np.zeros(3)) - rotation @ t
    return VideoView(DEFAULT_CAMERA, rotation, translation, 1, True)
