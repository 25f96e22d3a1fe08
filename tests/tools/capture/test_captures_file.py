"""Captures files: filming synthetic subjects, decoding them back, bad input."""

import json
import shutil

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from gem3d.dataset import GemFileError, open_file, validate
from gem3d.eval.accuracy_capture import clips, film_and_score
from gem3d.tools.capture.captures_file import decode_video, session_rig
from gem3d.tools.capture.field_sim import CaptureParams
from gem3d.tools.cli.main import cli
from gem3d.tools.face.topology import generic_model

VIDEO = "S01_happiness"


@pytest.fixture(scope="module")
def captures(tiny_captures):
    return tiny_captures(2, [VIDEO])


def decoded(path):
    with open_file(path) as f:
        return list(decode_video(f, VIDEO))


def test_captures_file_is_valid_and_annotated(captures):
    path = captures / "captures.h5"
    assert validate(path) == []
    with open_file(path) as f:
        video = f.video(VIDEO)
        assert video["raw_fields"].shape[1:] == (2, 240, 640, 3)
        assert video.attrs["session"] == "simulated" and video.expression == "happiness"
        truth = video["ground_truth/feature_points"][0]
        error = np.linalg.norm(video["annotation/feature_points"][()] - truth, axis=1)
        assert 1.0 < np.sqrt((error**2).mean()) < 4.5  # hand-annotation noise of 2-3 px
        assert video["annotation/names"][()][0] == "right_brow_inner"


def test_ground_truth_is_taken_where_the_geometry_was_measured(captures):
    """The truth's mesh and pose are halfway between a frame's two fields, like the
    decoded geometry and the feature points' truth: they project onto each other."""
    with open_file(captures / "captures.h5") as f:
        video = f.video(VIDEO)
        gt = {k: video[f"ground_truth/{k}"][()].astype(np.float64) for k in video["ground_truth"]}
        field0 = session_rig(f, video.attrs["session"]).camera_field(0)
    features = list(generic_model().coarse_features)
    camera = np.einsum("tij,tvj->tvi", gt["rotation"], gt["coarse"][:, features])
    projected = np.stack([field0.project(x) for x in camera + gt["translation"][:, None]])
    error = np.linalg.norm(projected - gt["feature_points"], axis=2)
    assert error.max() < 0.05  # field px; at the first field's time it was up to ~0.5 px


def test_decoding_reads_no_ground_truth(captures, tmp_path):
    stripped = tmp_path / "stripped.h5"
    shutil.copy(captures / "captures.h5", stripped)
    with h5py.File(stripped, "r+") as f:
        del f[f"videos/{VIDEO}/ground_truth"]
    a, b = decoded(captures / "captures.h5"), decoded(stripped)
    assert [x.status for x in a] == [x.status for x in b]
    assert a[0].status == "first_frame" and all(x.ok for x in a[1:])
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x.points, y.points) and np.array_equal(x.texture, y.texture)
        assert np.array_equal(x.boundary, y.boundary)


def test_dropped_frame_and_missing_calibration(captures, tmp_path):
    path = tmp_path / "dropped.h5"
    shutil.copy(captures / "captures.h5", path)
    with h5py.File(path, "r+") as f:
        n = f[f"videos/{VIDEO}/raw_fields"].shape[0]
        dropped = np.zeros(n, bool)
        dropped[5] = True
        f[f"videos/{VIDEO}"].create_dataset("dropped", data=dropped)
        f[f"videos/{VIDEO}/raw_fields"][5] = 0
    frames = decoded(path)
    assert frames[5].status == "missing_frame" and frames[6].ok and frames[-1].ok
    with h5py.File(path, "r+") as f:
        del f["sessions/simulated/calibration/projector"]
    with open_file(path) as f, pytest.raises(GemFileError, match="calibration unusable"):
        next(decode_video(f, VIDEO))


def test_capture_accuracy_on_a_moving_face():
    clip = clips(seed=1, n_subjects=1)[0]
    result = film_and_score(clip, CaptureParams(), speed=1.0, n_frames=5, seed=0)
    assert result["correct_share"] > 0.85 and result["wrong_share"] < 0.005
    assert result["depth_rms_mm"] < 0.5


def test_capture_commands(captures, tmp_path):
    runner = CliRunner()
    out = tmp_path / "c.h5"
    args = [
        "-q",
        "capture",
        "simulate",
        str(captures / "subjects.h5"),
        "-o",
        str(out),
        "--video",
        VIDEO,
    ]
    assert runner.invoke(cli, args).exit_code == 0
    png, ply = tmp_path / "f.png", tmp_path / "f.ply"
    result = runner.invoke(
        cli, ["-q", "capture", "decode", str(out), "--png", str(png), "--ply", str(ply)]
    )
    assert result.exit_code == 0 and VIDEO in result.output
    assert png.stat().st_size > 10_000 and ply.stat().st_size > 1000
    bad = runner.invoke(cli, ["capture", "decode", str(captures / "subjects.h5")])
    assert bad.exit_code == 1 and "this needs a 'captures' file" in bad.output


def test_calibration_import(tmp_path):
    calib = {
        "camera_matrix": [[1500, 0, 319.5], [0, 1500, 239.5], [0, 0, 1]],
        "dist_coeffs": [0, 0, 0, 0, 0],
        "projector_matrix": [[1792, 0, 511.5], [0, 1792, 383.5], [0, 0, 1]],
        "R": np.eye(3).tolist(),
        "T": [250, 0, 0],
    }
    (tmp_path / "rig.json").write_text(json.dumps(calib))
    runner = CliRunner()
    out = tmp_path / "lab.h5"
    base = ["capture", "calibration", "import", str(tmp_path / "rig.json"), "-o", str(out)]
    assert runner.invoke(cli, [*base, "--session", "day1"]).exit_code == 0
    assert runner.invoke(cli, [*base, "--session", "day2", "--date", "2026-02-02"]).exit_code == 0
    assert validate(out) == []
    with open_file(out) as f:
        assert set(f.sessions) == {"day1", "day2"}
        assert f["sessions/day2/calibration/camera/matrix"][0, 0] == 1500
    dup = runner.invoke(cli, [*base, "--session", "day1"])
    assert dup.exit_code == 1 and "duplicate session id 'day1'" in dup.output
    del calib["R"]
    (tmp_path / "bad.json").write_text(json.dumps(calib))
    bad = runner.invoke(
        cli,
        [
            "capture",
            "calibration",
            "import",
            str(tmp_path / "bad.json"),
            "-o",
            str(tmp_path / "x.h5"),
            "--session",
            "s",
        ],
    )
    assert (
        bad.exit_code == 1
        and "missing calibration key 'R'" in bad.output
        and not (tmp_path / "x.h5").exists()
    )
