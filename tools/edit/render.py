"""The edited faces as images: the subject's texture on the edited dense mesh, and a strip.

The subject's texture is its neutral frame's texture image mapped onto its dense neutral mesh
through the camera (each vertex takes the texel it projects to in the neutral frame); the
edited mesh, posed as the input frame, is rendered with that texture and composited over the
input frame's texture image where it covers it. A frame no edit changed keeps its input
image, bit for bit. Where the database has no per-frame texture (`--direct`, scans without
images), the input image is the input mesh rendered the same way, or shaded where the
subject has no texture; where the video has no camera either, both are drawn by a default
camera facing the head (`capture.video_camera`). A strip puts input | edited dense mesh
(shaded) | edited image side by side, as the paper's Fig. 9, for an animated GIF or MP4.
"""

from __future__ import annotations

import numpy as np

from gem3d.dataset.reader import GemFile
from gem3d.tools.capture.video_camera import VideoView, video_view
from gem3d.tools.face.render import render
from gem3d.tools.face.topology import generic_model

BACKGROUND = 0.15  # grey behind a face drawn without an input image


Texture = tuple[np.ndarray, np.ndarray]  # an image and each dense vertex's (u, v) in it


def neutral_texture(f: GemFile, subject: str, view: VideoView) -> Texture | None:
    """The subject's texture image and each dense vertex's coordinates (Vd, 2) in it; None
    where its neutral has no texture (a scan without images)."""
    node = f[f"subjects/{subject}/neutral"]
    if "texture" not in node or view.default:
        return None
    image = node.array("texture")
    R, t = node.array("rotation").astype(np.float64), node.array("translation").astype(np.float64)
    X = view(node.array("dense").astype(np.float64) @ R.T + t)
    camera = view.camera
    x = camera.fx * X[:, 0] / X[:, 2] + camera.cx
    y = camera.fy * X[:, 1] / X[:, 2] + camera.cy
    uv = np.column_stack([(x + 0.5) / camera.width, 1.0 - (y + 0.5) / camera.height])
    return image, uv


def drawn(
    dense: np.ndarray, view: VideoView, texture: Texture | None
) -> tuple[np.ndarray, np.ndarray]:
    """A dense mesh (Vd, 3) of the video's frame drawn in the view, textured (or shaded where
    there is no texture) over a plain background: (image uint8, mask)."""
    faces, vertices = generic_model().dense_faces, view(dense.astype(np.float64))
    if texture is None:
        r = render(vertices, faces, view.camera, background=BACKGROUND)
    else:
        image, uv = texture
        r = render(vertices, faces, view.camera, uv=uv, texture=image, shading=False,
                   background=BACKGROUND)  # fmt: skip
    return np.clip(np.round(r.image * 255), 0, 255).astype(np.uint8), r.mask


def edited_images(
    f: GemFile, video_id: str, dense: np.ndarray, changed: np.ndarray, first: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Input and edited images (T, H, W, 3) of a video whose dense meshes are `dense`, from
    its frame `first` on."""
    video = f.video(video_id)
    view = video_view(f, video_id)
    texture = neutral_texture(f, video.subject, view)
    has_images = "texture" in video and not view.default
    inputs, outputs = [], []
    for t in range(len(dense)):
        if has_images:
            frame = np.asarray(video["texture"][first + t])
        else:
            frame = drawn(np.asarray(video["dense"][first + t]), view, texture)[0]
        inputs.append(frame)
        if changed[t]:
            image, mask = drawn(dense[t], view, texture)
            out = frame.copy()
            out[mask] = image[mask]
            outputs.append(out)
        else:
            outputs.append(frame)
    return np.stack(inputs), np.stack(outputs)


def strip(inputs: np.ndarray, dense: np.ndarray, outputs: np.ndarray, view: VideoView) -> list:
    """Frames of input | edited dense mesh (shaded) | edited image, each (H, 3W, 3), a
    field's rows doubled so that it looks like a frame."""
    frames = []
    for t in range(len(dense)):
        row = np.concatenate([inputs[t], drawn(dense[t], view, None)[0], outputs[t]], 1)
        frames.append(np.repeat(row, view.row_scale, axis=0))
    return frames
