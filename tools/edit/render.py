"""The edited faces as images: the subject's texture on the edited dense mesh, and a strip.

The subject's texture is its neutral frame's texture image mapped onto its dense neutral mesh
through the camera (each vertex takes the texel it projects to in the neutral frame); the
edited mesh, posed as the input frame, is rendered with that texture and composited over the
input frame's texture image where it covers it. A frame no edit changed keeps its input
image, bit for bit. Where the database has no per-frame texture (`--direct`), the input
image is the input mesh rendered the same way. A strip puts input | edited dense mesh
(shaded) | edited image side by side, as the paper's Fig. 9, for an animated GIF.
"""

from __future__ import annotations

import os

import numpy as np

from gem3d.dataset.errors import GemFileError
from gem3d.dataset.reader import GemFile
from gem3d.tools.capture.captures_file import session_rig
from gem3d.tools.capture.rig import field_camera
from gem3d.tools.face.render import Camera, render
from gem3d.tools.face.topology import generic_model


def video_camera(f: GemFile, video_id: str) -> Camera:
    """The renderer's camera of one field of the video's session (distortion ignored)."""
    session = f.video(video_id).attrs.get("session")
    if session is None:
        raise GemFileError(f.path, "the video has no capture session: no camera to render with")
    return field_camera(session_rig(f, session))


def neutral_texture(f: GemFile, subject: str, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """The subject's texture image and each dense vertex's coordinates (Vd, 2) in it."""
    node = f[f"subjects/{subject}/neutral"]
    image = node.array("texture")
    R, t = node.array("rotation").astype(np.float64), node.array("translation").astype(np.float64)
    X = node.array("dense").astype(np.float64) @ R.T + t
    x = camera.fx * X[:, 0] / X[:, 2] + camera.cx
    y = camera.fy * X[:, 1] / X[:, 2] + camera.cy
    uv = np.column_stack([(x + 0.5) / camera.width, 1.0 - (y + 0.5) / camera.height])
    return image, uv


def textured(dense: np.ndarray, camera: Camera, image: np.ndarray, uv: np.ndarray):
    """The dense mesh (Vd, 3), camera frame, rendered with the texture: (image, mask)."""
    r = render(dense, generic_model().dense_faces, camera, uv=uv, texture=image, shading=False)
    return np.clip(np.round(r.image * 255), 0, 255).astype(np.uint8), r.mask


def shaded(dense: np.ndarray, camera: Camera) -> np.ndarray:
    """The dense mesh (Vd, 3) shaded grey over a plain background, (H, W, 3) uint8."""
    r = render(dense, generic_model().dense_faces, camera, background=0.15)
    return np.clip(np.round(r.image * 255), 0, 255).astype(np.uint8)


def edited_images(
    f: GemFile, video_id: str, dense: np.ndarray, changed: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Input and edited images (T, H, W, 3) of a video whose dense meshes are `dense`."""
    video = f.video(video_id)
    camera = video_camera(f, video_id)
    image, uv = neutral_texture(f, video.subject, camera)
    has_texture = "texture" in video
    inputs, outputs = [], []
    for t in range(len(dense)):
        if has_texture:
            frame = np.asarray(video["texture"][t])
        else:
            frame, _ = textured(np.asarray(video["dense"][t], np.float64), camera, image, uv)
        inputs.append(frame)
        if changed[t]:
            drawn, mask = textured(dense[t].astype(np.float64), camera, image, uv)
            out = frame.copy()
            out[mask] = drawn[mask]
            outputs.append(out)
        else:
            outputs.append(frame)
    return np.stack(inputs), np.stack(outputs)


def strip(inputs: np.ndarray, dense: np.ndarray, outputs: np.ndarray, camera: Camera) -> list:
    """Frames of input | edited dense mesh | edited image, each (H, 3W, 3), rows doubled so
    a field looks like a frame."""
    frames = []
    for t in range(len(dense)):
        row = np.concatenate(
            [inputs[t], shaded(dense[t].astype(np.float64), camera), outputs[t]], 1
        )
        frames.append(np.repeat(row, 2, axis=0))
    return frames


def write_gif(path: str | os.PathLike, frames: list, fps: float = 15.0) -> None:
    """An animated GIF of RGB frames, written atomically."""
    from PIL import Image

    from gem3d.dataset.atomic import atomic_path

    images = [Image.fromarray(f) for f in frames]
    with atomic_path(path, overwrite=True) as tmp:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                       duration=int(1000 / fps), loop=0)  # fmt: skip
