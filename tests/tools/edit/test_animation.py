"""Animated GIF and MP4 files of RGB frames."""

from __future__ import annotations

import cv2
import numpy as np
from PIL import Image

from gem3d.tools.edit import animation

FRAMES = [np.full((31, 45, 3), 40 * k, np.uint8) for k in range(5)]  # odd sizes on purpose


def test_a_gif_has_every_frame(tmp_path):
    animation.write_gif(tmp_path / "a.gif", FRAMES)
    with Image.open(tmp_path / "a.gif") as im:
        assert im.n_frames == 5 and im.size == (45, 31)


def test_an_mp4_has_every_frame_padded_to_even_sizes(tmp_path):
    assert animation.ffmpeg_executable() is not None  # imageio-ffmpeg is a dependency
    assert animation.write_mp4(tmp_path / "a.mp4", FRAMES)
    video = cv2.VideoCapture(str(tmp_path / "a.mp4"))
    frames = []
    while (got := video.read())[0]:
        frames.append(got[1])
    assert len(frames) == 5 and frames[0].shape == (32, 46, 3)
    assert abs(float(frames[3][:31, :45].mean()) - 120) < 4  # the frame's grey, encoded
    assert [p.name for p in tmp_path.iterdir()] == ["a.mp4"]


def test_no_ffmpeg_writes_no_mp4(tmp_path, monkeypatch):
    monkeypatch.setattr(animation, "ffmpeg_executable", lambda: None)
    assert not animation.write_mp4(tmp_path / "a.mp4", FRAMES)
    assert not any(tmp_path.iterdir())
