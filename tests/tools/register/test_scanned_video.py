"""Registering scanned videos: every layout builds a valid database, close to the truth;
bad scans are flagged and bridged; the truth beside the scans is only copied along.

Measured (seed 2 subjects, seed 0 scans, S01_happiness, 20 frames, the small 320 x 240
scanner): coarse RMS after rigid alignment textured 1.9 mm, landmarks 1.3 mm (1.9 and 1.25
before the scans' own fit weights, `scan_fit`), registered 0.17 mm; mean head rotation error
0.57, 0.51 (0.65, 0.61 before), 0.14 degrees.
"""

import json
import shutil

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from gem3d.dataset import GemFileError, open_file, validate
from gem3d.tools.build.database import build
from gem3d.tools.build.shards import shard_folder
from gem3d.tools.capture.rig import PinholeIntrinsics
from gem3d.tools.capture.scan_writers import write_scan_mesh
from gem3d.tools.capture.scans import ScanFolder, read_mesh
from gem3d.tools.cli.main import cli
from gem3d.tools.face.pose import rigid_align
from gem3d.tools.register.annotations import annotations_in, write_annotations
from gem3d.tools.register.scanned_video import (
    ClosestPointSurface,
    RaySurface,
    border_vertices,
    register_scan_reference,
)

VIDEO = "F001_happiness"  # S01_happiness in the scans folders
BOUNDS = {  # layout: coarse RMS (mm), rotation (degrees), intensity correlation
    "textured": (5.0, 3.0, 0.8),
    "landmarks": (3.5, 2.0, 0.8),
    "registered": (0.3, 0.5, 0.9),
}


def _angle(a, b):
    return float(np.degrees(np.arccos(np.clip((np.trace(a @ b.T) - 1) / 2, -1, 1))))


def errors(db_path, video_id=VIDEO):
    """Coarse RMS (local deformation, rigidly aligned), rotation (deg), intensity correlation."""
    with open_file(db_path) as db:
        v = db.video(video_id)
        R, t = v["pose/rotation"][()].astype(float), v["pose/translation"][()].astype(float)
        coarse, valid = v["coarse"][()].astype(float), v["flags/valid"][()]
        gt = {k: v[f"ground_truth/{k}"][()].astype(float) for k in v["ground_truth"]}
        intensity = v["labels/intensity"][()]
    local = np.einsum("tji,tvj->tvi", R, coarse - t[:, None])
    frames = np.flatnonzero(valid)
    e = [np.linalg.norm(rigid_align(local[k], gt["coarse"][k]) - gt["coarse"][k], axis=1)
         for k in frames]  # fmt: skip
    ref = frames[0]
    rot = [_angle(R[k] @ R[ref].T, gt["rotation"][k] @ gt["rotation"][ref].T) for k in frames]
    corr = np.corrcoef(intensity, gt["intensity"])[0, 1]
    return float(np.sqrt(np.mean(np.square(e)))), float(np.mean(rot)), float(corr)


@pytest.mark.parametrize(
    "layout, fmt", [("textured", "ply"), ("landmarks", "obj"), ("registered", "wrl")]
)
def test_each_layout_builds_a_valid_database_close_to_the_truth(scan_builds, layout, fmt):
    report = scan_builds(layout, fmt)
    assert validate(report.output) == [] and report.built == [VIDEO] and not report.skipped
    with open_file(report.output) as db:
        v = db.video(VIDEO)
        assert v.attrs["scanned"] and v.attrs["scan_layout"] == layout
        assert v.attrs["scan_folder"] == "F001/Happy" and v.expression == "happiness"
        assert "session" not in v.attrs and db.subjects["F001"].attrs["sex"] == "female"
        assert v["labels"].attrs["source"] == "derived"
        T = v.n_frames
        assert v["coarse"].shape == (T, 268, 3) and v["dense"].shape == (T, 4856, 3)
        assert ("texture" in v) == ("camera" in v) == (layout == "textured")
        assert ("range" in v) == (layout != "registered")  # already the fit: no range data
        assert ("landmarks" in v) == (layout == "landmarks")
        if layout == "textured":
            assert v["texture"].shape == (T, 240, 320, 3) and v["feature_points"].shape[1] == 22
            assert db["subjects/F001/neutral/texture"].shape == (240, 320, 3)
    coarse, rotation, corr = errors(report.output)
    max_coarse, max_rotation, min_corr = BOUNDS[layout]
    assert coarse < max_coarse and rotation < max_rotation and corr > min_corr, (
        coarse, rotation, corr,
    )  # fmt: skip


def test_bad_frames_are_flagged_bridged_and_the_build_goes_on(scans, tmp_path):
    folder = tmp_path / "scans"
    shutil.copytree(scans("textured", "ply"), folder)
    video = folder / "F001" / "Happy"
    (video / "0003.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\ncut short")
    (video / "0007.png").write_bytes(b"not an image")
    (video / "0009.ply").unlink()  # a gap in the numbering
    events = []
    report = build(folder, tmp_path / "db.h5", events=events.append)
    assert validate(report.output) == [] and report.built == [VIDEO]
    assert report.flagged["scan_unreadable"] == 2 and report.flagged["missing_frame"] == 1
    with open_file(report.output) as db:
        v = db.video(VIDEO)
        reason, valid = v["flags/reason"][()], v["flags/valid"][()]
        assert reason[3] == reason[7] == 9 and reason[9] == 1 and not valid[[3, 7, 9]].any()
        coarse = v["coarse"][()]
        bridged = 0.5 * (coarse[2] + coarse[4])
        np.testing.assert_allclose(coarse[3], bridged, atol=1e-3)  # from its neighbours
        assert v["range/offsets"][4] == v["range/offsets"][3]  # no range points for frame 3
    (outcome,) = [e[1] for e in events if e[0] == "done"]
    messages = outcome.messages
    assert any("frame 3: scan_unreadable (0003.ply: does not parse" in m for m in messages)
    assert any("frame 7: scan_unreadable (0007.png" in m for m in messages)


def test_an_image_of_another_size_flags_only_its_frame(scans, tmp_path):
    folder = tmp_path / "scans"
    shutil.copytree(scans("textured", "ply"), folder)
    video = folder / "F001" / "Happy"
    with Image.open(video / "0005.png") as image:  # 160 x 120 instead of the camera's 320 x 240
        image.resize((160, 120)).save(video / "0005.png")
    events = []
    report = build(folder, tmp_path / "db.h5", events=events.append)
    assert validate(report.output) == [] and report.built == [VIDEO]
    assert report.flagged == {"scan_unreadable": 1}
    with open_file(report.output) as db:
        v = db.video(VIDEO)
        reason, valid = v["flags/reason"][()], v["flags/valid"][()]
        assert reason[5] == 9 and not valid[5] and valid[[4, 6]].all()
        assert v["texture"].shape[1:] == (240, 320, 3)  # the frame's image is not stored
        tracked = np.isfinite(v["feature_points"][()][..., 0]).sum(axis=1)
        assert tracked[5] == 0 and (tracked[6:] >= 20).all()  # tracked on after it
        assert v["range/offsets"][6] > v["range/offsets"][5]  # its scan is still range data
        coarse = v["coarse"][()]
        np.testing.assert_allclose(coarse[5], 0.5 * (coarse[4] + coarse[6]), atol=1e-3)
    (outcome,) = [e[1] for e in events if e[0] == "done"]
    assert outcome.messages == (
        "frame 5: scan_unreadable (0005.png: 160x120 px, the camera's are 320x240)",
    )


def test_a_first_image_of_another_size_makes_the_video_unusable(scans, tmp_path):
    folder = tmp_path / "scans"
    shutil.copytree(scans("textured", "ply"), folder)
    shutil.copytree(folder / "F001" / "Happy", folder / "F001" / "Sad")
    first = folder / "F001" / "Sad" / "0000.png"
    with Image.open(first) as image:
        image.resize((640, 480)).save(first)
    report = build(folder, tmp_path / "db.h5")
    assert report.built == [VIDEO] and list(report.skipped) == ["F001_sadness"]
    why = report.skipped["F001_sadness"]
    assert "no valid first frame" in why and "0000.png: 640x480 px, the camera's are 320x240" in why


def test_cameras_of_different_image_sizes_are_one_line_before_any_work(scans, tmp_path):
    folder = tmp_path / "scans"
    shutil.copytree(scans("textured", "ply"), folder)
    shutil.copytree(folder / "F001" / "Happy", folder / "F001" / "Sad")
    camera = folder / "F001" / "Happy" / "camera.json"  # sadness comes first
    camera.write_text(json.dumps(json.loads(camera.read_text()) | {"width": 400, "height": 300}))
    out = tmp_path / "db.h5"
    with pytest.raises(GemFileError) as err:
        build(folder, out)
    text = str(err.value)
    assert text.startswith(str(camera)) and "\n" not in text
    assert "images of 400x300 px, but F001/Sad/camera.json has 320x240" in text
    assert not out.exists() and not shard_folder(out).exists()


def test_a_missing_image_is_a_missing_frame_and_the_rest_is_tracked(scans, scan_builds, tmp_path):
    folder = tmp_path / "scans"
    shutil.copytree(scans("textured", "ply"), folder)
    (folder / "F001" / "Happy" / "0006.png").unlink()
    events = []
    report = build(folder, tmp_path / "db.h5", events=events.append)
    assert validate(report.output) == [] and report.flagged == {"missing_frame": 1}
    with open_file(report.output) as db, open_file(scan_builds("textured", "ply").output) as ref:
        v, r = db.video(VIDEO), ref.video(VIDEO)
        reason, valid = v["flags/reason"][()], v["flags/valid"][()]
        assert reason[6] == 1 and not valid[6]  # missing_frame, not tracking_lost
        others = np.arange(len(valid)) != 6
        np.testing.assert_array_equal(valid[others], r["flags/valid"][()][others])
        tracked = np.isfinite(v["feature_points"][()][..., 0]).sum(axis=1)
        assert tracked[6] == 0 and (tracked[7:] >= 20).all()
        assert v["range/offsets"][7] > v["range/offsets"][6]  # its scan is kept
    (outcome,) = [e[1] for e in events if e[0] == "done"]
    assert outcome.messages == ("frame 6: missing_frame (no image numbered 6)",)


def test_landmarks_scans_are_stored_as_range_points(scan_builds, scans, tmp_path):
    report = scan_builds("landmarks", "obj")
    video = scans("landmarks", "obj") / "F001" / "Happy"
    with open_file(report.output) as db:
        v = db.video(VIDEO)
        assert sorted(v["range"]) == ["offsets", "points"] and v["range"].attrs["no_camera"]
        assert v["range/offsets"].shape == (v.n_frames + 1,)
        for t in (0, 7):
            V, _ = read_mesh(video / f"{t:04d}.obj")  # the scanner's frame: no camera
            np.testing.assert_allclose(v.range(t)["points"], V.astype(np.float32))
            assert list(v.range(t)) == ["points"] and list(v.frame(t)["range"]) == ["points"]
    assert validate(report.output) == []
    result = CliRunner().invoke(cli, ["validate", str(report.output)])
    assert result.exit_code == 0 and "valid" in result.output
    broken = tmp_path / "db.h5"  # without the attribute, the pixels are required again
    shutil.copy(report.output, broken)
    with h5py.File(broken, "r+") as f:
        del f[f"videos/{VIDEO}/range"].attrs["no_camera"]
    assert [(i.path, i.reason) for i in validate(broken)] == [
        (f"/videos/{VIDEO}/range/pixels", "missing required dataset")
    ]


def test_an_unusable_video_is_skipped_with_a_clear_message(scans, tmp_path):
    folder = tmp_path / "scans"
    shutil.copytree(scans("registered", "wrl"), folder)
    shutil.copytree(folder / "F001" / "Happy", folder / "F001" / "Sad")
    for scan in (folder / "F001" / "Sad").glob("*.wrl"):
        scan.write_text("#VRML V2.0 utf8\nbroken {")
    report = build(folder, tmp_path / "db.h5")
    assert report.built == [VIDEO] and list(report.skipped) == ["F001_sadness"]
    assert "no valid first frame" in report.skipped["F001_sadness"]
    assert report.flagged == {}  # the skipped video's frames are not in the database
    assert validate(report.output) == []


def test_the_truth_is_only_copied(scans, scan_builds, tmp_path):
    source = scans("landmarks", "obj")
    folder = tmp_path / source.name  # the database's description names the folder
    shutil.copytree(source, folder)
    (folder / "F001" / "Happy" / "ground_truth.npz").unlink()
    with_truth = scan_builds("landmarks", "obj")
    without = build(folder, tmp_path / "db.h5")
    assert without.content_id == with_truth.content_id  # content ids exclude ground_truth
    with open_file(without.output) as db:
        assert "ground_truth" not in db.video(VIDEO)
    with h5py.File(with_truth.output) as a, h5py.File(without.output) as b:
        for name in ("coarse", "dense", "pose/rotation", "labels/intensity", "landmarks"):
            np.testing.assert_array_equal(a[f"videos/{VIDEO}/{name}"], b[f"videos/{VIDEO}/{name}"])


def test_truth_pose_is_in_the_database_frame(scan_builds):
    """Textured scans: meshes and the copied true pose are in the camera frame."""
    with open_file(scan_builds("textured", "ply").output) as db:
        v = db.video(VIDEO)
        gt_R, gt_t = v["ground_truth/rotation"][0], v["ground_truth/translation"][0]
        truth = v["ground_truth/dense"][0] @ gt_R.T + gt_t
        fitted = v["dense"][0]
    assert np.median(np.linalg.norm(fitted - truth, axis=1)) < 5.0
    assert 700 < truth[:, 2].mean() < 800  # in front of the camera, not in the scanner frame


def test_wrong_annotation_is_one_line(scans, tmp_path):
    folder = tmp_path / "scans"
    shutil.copytree(scans("textured", "ply"), folder)
    (folder / "F001" / "Happy" / "annotation.json").write_text('{"points": {}}')
    with pytest.raises(GemFileError, match="not an annotation of the 22 feature points") as err:
        build(folder, tmp_path / "db.h5")
    assert "\n" not in str(err.value) and not (tmp_path / "db.h5").exists()


# ---------------------------------------------------------------------------- the surfaces


def plane(z=700.0, n=41, step=2.0, hole=False):
    y, x = (np.mgrid[0:n, 0:n].astype(float) - n // 2) * step
    V = np.column_stack([x.ravel(), y.ravel(), z + 0.1 * x.ravel()])
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1], i[:-1, 1:], i[1:, 1:], i[1:, :-1]
    F = np.concatenate([np.stack([a, d, c], -1), np.stack([a, c, b], -1)]).reshape(-1, 3)
    if hole:  # drop the triangles around the centre
        centre = V[F].mean(axis=1)
        F = F[np.linalg.norm(centre[:, :2], axis=1) > 8.0]
    return V, F


def test_ray_surface_follows_camera_rays():
    V, F = plane(hole=True)
    k = PinholeIntrinsics(500.0, 500.0, 159.5, 119.5, 320, 240)
    surface = RaySurface(V, F, k)
    p = surface.point_at(np.array([[159.5 + 20, 119.5], [159.5, 119.5], [0.0, 0.0]]))
    np.testing.assert_allclose(p[0, 2], 700.0 + 0.1 * p[0, 0], atol=1e-6)  # on the plane
    assert np.isnan(p[1]).all() and np.isnan(p[2]).all()  # the hole; off the scan
    q = surface.project_onto(np.array([[10.0, 10.0, 650.0]]))
    np.testing.assert_allclose(q[0] / q[0, 2], [10 / 650, 10 / 650, 1.0], atol=1e-9)  # same ray


def test_closest_point_surface_keeps_holes_open():
    V, F = plane(hole=True)
    surface = ClosestPointSurface(V, F, max_distance=5.0)
    q = surface.project_onto(np.array([[20.0, 20.0, 703.0], [0.0, 0.0, 701.0], [20, 20, 720.0]]))
    n = np.array([-0.1, 0.0, 1.0]) / np.linalg.norm([-0.1, 0.0, 1.0])
    np.testing.assert_allclose((q[0] - [20.0, 20.0, 702.0]) @ n, 0.0, atol=1e-6)  # on the plane
    assert np.isnan(q[1]).all()  # over the hole: its edge is no match
    assert np.isnan(q[2]).all()  # too far
    border = border_vertices(len(V), F)
    assert border[0] and border[40] and not border[30 * 41 + 30] and border.sum() > 4 * 40


def test_meshes_of_another_topology_without_camera_or_landmarks(tmp_path):
    folder = tmp_path / "scans" / "F001" / "Angry"
    folder.mkdir(parents=True)
    V, F = plane()
    for k in range(3):
        write_scan_mesh(folder / f"{k:03d}.wrl", V, F)  # BU-4DFE numbers frames 000, 001, ...
    with pytest.raises(GemFileError, match="not in the generic model's topology") as err:
        build(tmp_path / "scans", tmp_path / "db.h5")
    assert "camera" in str(err.value) and "\n" not in str(err.value)


def test_a_neutral_fitted_by_hand_starts_the_fit(scans, scan_builds, scan_subjects, tmp_path):
    with open_file(scan_subjects) as f:
        neutral = annotations_in(f)[1]["S01"]  # the generator's: a perfect hand fit
    write_annotations(tmp_path / "notes", {}, {"F001": neutral})
    report = build(scans("landmarks", "obj"), tmp_path / "db.h5", annotations=tmp_path / "notes")
    assert validate(report.output) == []
    with open_file(report.output) as db:
        assert db["subjects/F001/neutral"].attrs["source"] == "annotated"
    plain = scan_builds("landmarks", "obj").output
    assert errors(report.output)[0] < errors(plain)[0]

    def neutral_error(db_path):  # RMS of the database's neutral, rigidly aligned to the truth
        with open_file(db_path) as db:
            fitted = db["subjects/F001/neutral/coarse"][()].astype(float)
        return np.sqrt(np.mean(np.sum((rigid_align(fitted, neutral) - neutral) ** 2, axis=1)))

    assert neutral_error(report.output) < 0.8 * neutral_error(plain)


@pytest.mark.parametrize("layout, fmt", [("textured", "ply"), ("landmarks", "obj")])
def test_the_first_scan_alone_is_fitted_as_in_the_whole_video(scans, scan_builds, layout, fmt):
    with ScanFolder(scans(layout, fmt)) as folder:
        alone = register_scan_reference(folder, VIDEO)
    with open_file(scan_builds(layout, fmt).output) as db:
        whole = db.video(VIDEO)["coarse"][0]
        assert db["subjects/F001/neutral"].attrs["source"] == "first_frame"  # its only video
    np.testing.assert_allclose(alone, whole, atol=1e-3)


def test_a_subjects_scanned_videos_start_from_their_consensus(scans, tmp_path):
    both = ("S01_happiness", "S01_anger")
    folder = scans("landmarks", "obj", videos=both)
    with ScanFolder(scans("registered", "wrl")) as registered:
        assert register_scan_reference(registered, VIDEO) is None  # registered: not fitted
    report = build(folder, tmp_path / "db.h5")
    assert validate(report.output) == [] and sorted(report.built) == ["F001_anger", VIDEO]
    with open_file(report.output) as db:
        assert db["subjects/F001/neutral"].attrs["source"] == "consensus"
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as cluster:  # the first-frame fits on the cluster too
        on_dask = build(folder, tmp_path / "dask.h5", scheduler=cluster.scheduler_address)
    assert on_dask.content_id == report.content_id
