"""The camera a database video is drawn with: its session's, its own, or a default one."""

from __future__ import annotations

import numpy as np

from gem3d.dataset import GemFile
from gem3d.tools.capture.video_camera import DEFAULT_CAMERA, video_view


def test_a_captured_video_is_drawn_by_its_session_field_camera(direct_db):
    with GemFile(direct_db) as f:
        view = video_view(f, "S01_anger")
    assert not view.default and view.row_scale == 2
    assert (view.camera.width, view.camera.height) == (640, 240)
    assert np.array_equal(view.rotation, np.eye(3)) and not view.translation.any()


def test_a_textured_scan_is_drawn_by_its_own_camera(scan_builds):
    with GemFile(scan_builds("textured").output) as f:
        video = next(iter(f.videos))
        view = video_view(f, video)
        height, width = f.video(video)["texture"].shape[1:3]
    assert not view.default and view.row_scale == 1
    assert (view.camera.width, view.camera.height) == (width, height)


def test_a_scan_without_camera_gets_a_default_one_facing_its_head(scan_builds):
    with GemFile(scan_builds("landmarks").output) as f:
        video = f.video(next(iter(f.videos)))
        view = video_view(f, video.id)
        neutral = f[f"subjects/{video.subject}/neutral"]
        R, t = neutral.array("rotation").astype(float), neutral.array("translation")
        head = neutral.array("dense").astype(float) @ R.T + t  # the scanner's frame
    assert view.default and view.camera == DEFAULT_CAMERA
    out_of_the_face = view.rotation @ R @ [0.0, 0.0, 1.0]
    np.testing.assert_allclose(out_of_the_face, [0, 0, -1], atol=1e-6)  # toward the camera
    seen = view(head)
    x = view.camera.fx * seen[:, 0] / seen[:, 2] + view.camera.cx
    y = view.camera.fy * seen[:, 1] / seen[:, 2] + view.camera.cy
    assert (x > 0).all() and (x < view.camera.width).all()
    assert (y > 0).all() and (y < view.camera.height).all()
    assert abs(np.median(x) - view.camera.cx) < 20  # the face in the middle
