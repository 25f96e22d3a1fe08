"""Reading a folder of per-frame scans: layout, names, frames in order, formats, clear errors."""

import json
from pathlib import Path

import numpy as np
import pytest

from gem3d.dataset import GemFileError
from gem3d.tools.capture.rig import PinholeIntrinsics
from gem3d.tools.capture.scan_writers import (
    write_image,
    write_json,
    write_landmarks,
    write_scan_mesh,
)
from gem3d.tools.capture.scans import (
    ScanCamera,
    ScanFolder,
    ScanUnreadable,
    expression_of,
    read_annotation,
    read_camera,
    read_landmarks,
    read_mesh,
    subject_sex,
)
from gem3d.tools.face.topology import generic_model

NAMES = generic_model().feature_names


def plane(n: int = 6, z: float = 700.0) -> tuple[np.ndarray, np.ndarray]:
    """A small grid mesh (n*n vertices) in the plane Z = z, a face's size (200 mm across)."""
    y, x = np.mgrid[0:n, 0:n].astype(float) * 40.0
    V = np.column_stack([x.ravel(), y.ravel(), np.full(n * n, z)])
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1], i[:-1, 1:], i[1:, 1:], i[1:, :-1]
    F = np.concatenate([np.stack([a, d, c], -1), np.stack([a, c, b], -1)]).reshape(-1, 3)
    return V, F


def video_folder(root, subject="F001", expression="Angry", frames=(0, 1, 2), fmt="ply"):
    folder = root / subject / expression
    folder.mkdir(parents=True)
    V, F = plane()
    for k in frames:
        write_scan_mesh(folder / f"{k:04d}.{fmt}", V + [0, 0, k], F)
    return folder


@pytest.mark.parametrize("fmt", ["ply", "obj", "wrl"])
def test_each_mesh_format_reads_back(tmp_path, fmt):
    V, F = plane()
    path = write_scan_mesh(tmp_path / f"scan.{fmt}", V, F)
    V2, F2 = read_mesh(path)
    np.testing.assert_allclose(V2, V, atol=1e-3)  # VRML keeps 6 significant digits
    assert V2.shape == V.shape and np.array_equal(F2, F)


@pytest.mark.parametrize(
    "content", [b"", b"garbage\n", b"ply\nformat ascii 1.0\nelement vertex 3\nend_header\n1 2\n"]
)
def test_a_mesh_that_does_not_parse_is_scan_unreadable(tmp_path, monkeypatch, content):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "0000.ply").write_bytes(content)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScanUnreadable, match="0000.ply"):
        read_mesh(Path("sub") / "0000.ply")
    assert Path.cwd() == tmp_path  # meshlab's failed load leaves its folder; we do not


def test_expression_folder_names():
    assert [expression_of(n) for n in ("Angry", "Disgust", "Fear", "Happy", "Sad", "Surprise")] == [
        "anger", "disgust", "fear", "happiness", "sadness", "surprise",
    ]  # fmt: skip
    assert expression_of("happiness") == "happiness" and expression_of("SURPRISED") == "surprise"
    assert expression_of("Neutral") is None
    assert subject_sex("F001") == "female" and subject_sex("M012") == "male"
    assert subject_sex("subject7") == "unknown"


def test_videos_are_found_in_order_with_their_frames(tmp_path):
    video_folder(tmp_path, "M002", "Surprise")
    video_folder(tmp_path, "F001", "Happy", frames=(3, 4, 6))  # 5 is missing
    video_folder(tmp_path, "F001", "Angry", fmt="wrl")
    (tmp_path / "F001" / "Angry" / "notes.txt").write_text("ignored")
    (tmp_path / "README").write_text("ignored")
    with ScanFolder(tmp_path) as scans:
        assert scans.videos == ["F001_anger", "F001_happiness", "M002_surprise"]
        assert scans.subjects == ["F001", "M002"] and scans.fps == 25.0
        happy = scans.video("F001_happiness")
        assert happy.layout == "registered" and happy.numbers == (3, 4, 5, 6)
        assert happy.meshes[2] is None and happy.relative == "F001/Happy"
        frames = list(happy.read_frames(NAMES))
        assert [f.reason for f in frames] == ["ok", "ok", "missing_frame", "ok"]
        np.testing.assert_allclose(frames[3].vertices[:, 2], 706.0)


def test_layout_follows_the_files(tmp_path):
    textured = video_folder(tmp_path, "F001", "Angry")
    camera = ScanCamera(PinholeIntrinsics(500.0, 500.0, 159.5, 119.5, 320, 240))
    write_json(textured / "camera.json", camera.to_json())
    marked = video_folder(tmp_path, "F001", "Fear")
    write_landmarks(marked / "0001.landmarks.txt", NAMES, np.zeros((22, 3)))
    with ScanFolder(tmp_path) as scans:
        assert scans.video("F001_anger").layout == "textured"
        assert scans.video("F001_fear").layout == "landmarks"


def test_unparsable_frames_are_flagged_not_fatal(tmp_path):
    folder = video_folder(tmp_path, frames=(0, 1, 2, 3))
    (folder / "0002.ply").write_bytes(b"ply\ntruncated")
    write_landmarks(folder / "0001.landmarks.txt", NAMES, np.ones((22, 3)))
    (folder / "0003.landmarks.txt").write_text("right_eye_outer 1 2\n")
    with ScanFolder(tmp_path) as scans:
        frames = list(scans.video("F001_anger").read_frames(NAMES))
    # frame 0 has no landmark file: missing; frame 2's mesh does not parse (and it has none)
    reasons = ["missing_frame", "ok", "scan_unreadable", "scan_unreadable"]
    assert [f.reason for f in frames] == reasons
    assert frames[0].why == "no landmark file numbered 0" and frames[0].has_mesh
    assert (
        frames[2].why.startswith("0002.ply: does not parse") and "no landmark file" in frames[2].why
    )
    assert "line 1" in frames[3].why
    assert frames[1].landmarks.shape == (22, 3) and frames[0].landmarks is None


def test_a_frame_without_its_image_is_missing_and_keeps_its_mesh(tmp_path):
    folder = video_folder(tmp_path, frames=(0, 1, 2, 3))
    camera = ScanCamera(PinholeIntrinsics(500.0, 500.0, 159.5, 119.5, 320, 240))
    write_json(folder / "camera.json", camera.to_json())
    image = np.full((240, 320, 3), 128, np.uint8)
    for k in (0, 1, 3):  # no 0002.png
        write_image(folder / f"{k:04d}.png", image)
    (folder / "0003.ply").unlink()  # a frame with an image but no scan
    with ScanFolder(tmp_path) as scans:
        video = scans.video("F001_anger")
        assert video.layout == "textured"
        frames = list(video.read_frames(NAMES))
    assert [f.reason for f in frames] == ["ok", "ok", "missing_frame", "missing_frame"]
    assert frames[2].why == "no image numbered 2" and frames[2].has_mesh
    assert frames[2].texture is None and frames[1].texture.shape == (240, 320, 3)
    assert frames[3].why == "no scan numbered 3" and frames[3].texture is not None


def test_landmarks_are_read_by_name(tmp_path):
    path = tmp_path / "0000.landmarks.txt"
    path.write_text(
        "# a detector's output\n\nnose_tip 1 2 3\nleft_ear 9 9 9\nright_eye_outer nan nan nan\n"
    )
    marks = read_landmarks(path, NAMES)
    assert marks.shape == (22, 3)
    np.testing.assert_array_equal(marks[NAMES.index("nose_tip")], [1, 2, 3])
    assert np.isnan(marks[NAMES.index("right_eye_outer")]).all()
    assert np.isnan(marks[NAMES.index("chin")]).all()  # not in the file: missing
    points = np.arange(66.0).reshape(22, 3)
    write_landmarks(path, NAMES, points)
    np.testing.assert_allclose(read_landmarks(path, NAMES), points)
    for line in ("nose_tip inf 2 3", "nose_tip nan 2 3"):  # not finite, yet not "not found"
        path.write_text(line + "\n")
        with pytest.raises(ScanUnreadable, match="line 1 is not finite"):
            read_landmarks(path, NAMES)


def test_camera_round_trips_and_bad_ones_are_one_line(tmp_path):
    camera = ScanCamera(
        PinholeIntrinsics(900.0, 905.0, 320.0, 240.0, 640, 480, k1=-0.1),
        np.diag([1.0, -1.0, -1.0]), np.array([0.0, -30.0, 750.0]), fps=25.0,
    )  # fmt: skip
    path = write_json(tmp_path / "camera.json", camera.to_json())
    back = read_camera(path)
    assert back.intrinsics == camera.intrinsics and back.fps == 25.0
    np.testing.assert_allclose(back.to_camera([[0.0, 0.0, 0.0]]), [[0.0, -30.0, 750.0]])
    for bad in ({"width": 640}, {**camera.to_json(), "rotation": [[2, 0, 0]] * 3}, [1, 2]):
        path.write_text(json.dumps(bad))
        with pytest.raises(GemFileError, match="not a scan camera file") as err:
            read_camera(path)
        assert "\n" not in str(err.value)


def test_annotation_needs_every_feature_point(tmp_path):
    path = tmp_path / "annotation.json"
    points = {n: [float(i), 2.0 * i] for i, n in enumerate(NAMES)}
    path.write_text(json.dumps({"frame": 0, "points": points}))
    frame, xy, source = read_annotation(path, NAMES)
    assert frame == 0 and source == "hand" and xy.shape == (22, 2) and xy[3, 1] == 6.0
    del points["chin"]
    path.write_text(json.dumps({"frame": 0, "points": points}))
    with pytest.raises(GemFileError, match="no chin"):
        read_annotation(path, NAMES)


def test_unknown_expression_folder_is_one_clear_error(tmp_path):
    video_folder(tmp_path, "F001", "Angry")
    video_folder(tmp_path, "F001", "Bored")
    with pytest.raises(GemFileError) as err:
        ScanFolder(tmp_path)
    text = str(err.value)
    assert "unknown expression folder 'Bored'" in text and "Angry, Disgust" in text
    assert "or Neutral" in text
    assert str(tmp_path / "F001" / "Bored") in text and "\n" not in text


def test_a_neutral_folder_is_its_subjects_neutral_not_a_video(tmp_path):
    video_folder(tmp_path, "F001", "Happy")
    video_folder(tmp_path, "F001", "neutral", frames=(0, 1))  # any case
    video_folder(tmp_path, "M002", "Sad")
    with ScanFolder(tmp_path) as scans:
        assert scans.videos == ["F001_happiness", "M002_sadness"]
        assert scans.subjects == ["F001", "M002"] and scans.neutral_subjects == ["F001"]
        neutral = scans.neutral("F001")
        assert (neutral.subject, neutral.expression, neutral.relative) == (
            "F001", "neutral", "F001/neutral",
        )  # fmt: skip
        assert neutral.layout == "registered" and neutral.numbers == (0, 1)
        with pytest.raises(GemFileError, match="no Neutral folder"):
            scans.neutral("M002")
        with pytest.raises(GemFileError, match="no video 'F001_neutral'"):
            scans.video("F001_neutral")
        before = scans.fingerprint()
    V, F = plane()
    write_scan_mesh(tmp_path / "F001" / "neutral" / "0002.ply", V, F)
    with ScanFolder(tmp_path) as scans:
        assert scans.fingerprint() != before  # the build reads the Neutral folder too


@pytest.mark.parametrize("case", ["second", "alone"])
def test_a_second_neutral_folder_or_one_without_videos_is_one_error(tmp_path, case):
    video_folder(tmp_path, "F001", "Neutral")
    video_folder(tmp_path, "F001", "NEUTRAL" if case == "second" else "Angry")
    if case == "alone":
        video_folder(tmp_path, "M002", "Neutral")
    with pytest.raises(GemFileError) as err:
        ScanFolder(tmp_path)
    text = str(err.value)
    if case == "second":
        assert "a second neutral folder" in text and "\n" not in text
    else:
        assert str(tmp_path / "M002") in text and "no expression folder beside it" in text


@pytest.mark.parametrize("make", ["empty", "flat", "subject", "file"])
def test_not_a_scan_layout(tmp_path, make):
    target = tmp_path / "scans"
    target.mkdir()
    if make == "flat":
        (target / "0000.ply").write_text("a frame, but no SUBJECT/EXPRESSION folders")
    elif make == "subject":  # one subject's folder given instead of the folder above it
        video_folder(tmp_path, "scans", "Angry")
    elif make == "file":
        target = tmp_path / "scans.txt"
        target.write_text("")
    with pytest.raises(GemFileError, match="not a (scan layout|folder of scans)") as err:
        ScanFolder(target)
    if make == "subject":
        assert "one subject's folder" in str(err.value)


def test_two_files_for_one_frame_is_an_error(tmp_path):
    folder = video_folder(tmp_path)
    V, F = plane()
    write_scan_mesh(folder / "0001.obj", V, F)
    with ScanFolder(tmp_path) as scans, pytest.raises(GemFileError, match="two files"):
        scans.video("F001_anger")
