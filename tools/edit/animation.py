"""Animated files of RGB frames: a GIF always, an H.264 MP4 where ffmpeg exists.

ffmpeg is the one on the PATH, else the static build the `imageio-ffmpeg` wheel ships (a
dependency, so that MP4 needs no system package); without either, MP4 is skipped.
"""

from __future__ import annotations

import os
import shutil
import subprocess

import numpy as np

from gem3d.dataset.atomic import atomic_path


def write_gif(path: str | os.PathLike, frames: list[np.ndarray], fps: float = 15.0) -> None:
    """An animated GIF of RGB frames (H, W, 3) uint8, written atomically."""
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    with atomic_path(path, overwrite=True) as tmp:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                       duration=int(1000 / fps), loop=0)  # fmt: skip


def ffmpeg_executable() -> str | None:
    """The ffmpeg to encode MP4 with, or None."""
    found = shutil.which("ffmpeg")
    if found:
        return found
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError:
        return None


class VideoEncodingError(RuntimeError):
    """ffmpeg refused or failed."""


def write_mp4(path: str | os.PathLike, frames: list[np.ndarray], fps: float = 15.0) -> bool:
    """An H.264 MP4 (yuv420p, plays in browsers) of RGB frames, written atomically; False
    (nothing written) where there is no ffmpeg."""
    ffmpeg = ffmpeg_executable()
    if ffmpeg is None:
        return False
    h, w = frames[0].shape[:2]
    command = [
        ffmpeg, "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24",
        "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-",
        "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-pix_fmt", "yuv420p",
        "-movflags", "+faststart", "-f", "mp4",
    ]  # fmt: skip
    data = b"".join(np.ascontiguousarray(f, np.uint8).tobytes() for f in frames)
    with atomic_path(path, overwrite=True) as tmp:
        done = subprocess.run([*command, str(tmp)], input=data, capture_output=True)
        if done.returncode != 0:
            lines = done.stderr.decode(errors="replace").strip().splitlines()
            reason = lines[-1] if lines else f"exit {done.returncode}"
            raise VideoEncodingError(f"{path}: ffmpeg failed: {reason}")
    return True
