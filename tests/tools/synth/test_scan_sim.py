"""The scan simulator: BU-4DFE-like folders of per-frame scans, noisy as scanners are, seeded."""

import json
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from gem3d.dataset import GemFileError, open_file
from gem3d.tools.capture.scans import ScanFolder, read_camera, read_landmarks, read_mesh, read_truth
from gem3d.tools.face import scene
from gem3d.tools.face.topology import generic_model, triangulate
from gem3d.tools.synth.scan_sim import ScanParams, depth_scan, grid_mesh, simulate_scans

VIDEO = "S01_happiness"  # the scans fixture's default video


def truth_world(subjects, video_id):
    """The posed dense faces (T, Vd, 3) of a subjects-file video, in the world frame."""
    with open_file(subjects) as f:
        v = f.video(video_id)
        return scene.posed(v["dense"][()], v["pose/rotation"][()], v["pose/translation"][()])


def on_surface(points: np.ndarray, dense: np.ndarray) -> np.ndarray:
    """Distance (n,) of points to a dense face (Vd, 3), sampled every ~0.3 mm."""
    tris = triangulate(generic_model().dense_faces)
    k = 8
    a, b = np.meshgrid(np.arange(k + 1), np.arange(k + 1))
    keep = a + b <= k
    w = np.stack([a[keep], b[keep], k - a[keep] - b[keep]], 1) / k  # barycentric grid
    samples = np.einsum("sk,tkd->tsd", w, dense[tris]).reshape(-1, 3)
    return cKDTree(samples).query(points)[0]


def test_textured_layout(scans, scan_subjects):
    folder = scans("textured", "ply")
    video = folder / "F001" / "Happy"
    names = sorted(p.name for p in video.iterdir())
    assert {"0000.ply", "0000.png", "camera.json", "annotation.json", "ground_truth.npz"} <= set(
        names
    )
    info = json.loads((folder / "scans.json").read_text())
    assert info["fps"] == 30.0 and info["subjects"] == {"F001": "S01", "M002": "S02"}
    camera = read_camera(video / "camera.json")
    assert camera.intrinsics.width == 320 and camera.intrinsics.fx == 500.0
    world = truth_world(scan_subjects, VIDEO)
    V, F = read_mesh(video / "0005.ply")
    distance = on_surface(V, world[5])  # scan vertices lie on the true face, noisy
    assert 0.1 < np.median(distance) < 0.4 and len(F) > len(V)
    # seen from the camera: every triangle faces it
    c = camera.to_camera(V)
    normal = np.cross(c[F[:, 1]] - c[F[:, 0]], c[F[:, 2]] - c[F[:, 0]])
    assert ((normal * c[F[:, 0]]).sum(axis=1) < 0).all()
    truth = read_truth(video / "ground_truth.npz")
    T = len(truth["intensity"])
    assert truth["feature_points"].shape == (T, 22, 2) and truth["dense"].shape == (T, 4856, 3)
    ann = json.loads((video / "annotation.json").read_text())["points"]
    error = np.linalg.norm(np.array(list(ann.values())) - truth["feature_points"][0], axis=1)
    assert 0.5 < np.sqrt((error**2).mean()) < 5.0  # like a careful hand annotation (~2.5 px)


def test_depth_noise_and_holes(small_scanner):
    model = generic_model()
    camera_vertices = scene.world_to_camera(model.dense_vertices.astype(np.float64))
    quiet = replace(small_scanner, depth_noise_mm=0.0, dropouts_per_frame=0.0)
    rng = np.random.default_rng(0)
    V0, _, _ = depth_scan(camera_vertices, model, quiet.camera(), quiet, rng)
    V1, _, _ = depth_scan(camera_vertices, model, small_scanner.camera(), small_scanner, rng)
    d0, _ = cKDTree(V0).query(V1)  # the same grid: noise moves points along their rays
    assert 0.1 < np.median(d0) < 0.4 and len(V1) <= len(V0)
    steep = replace(quiet, max_slope_deg=45.0)
    V2, _, _ = depth_scan(camera_vertices, model, steep.camera(), steep, rng)
    assert len(V2) < 0.8 * len(V0)  # grazing skin is not measured


def test_grid_mesh_cuts_depth_jumps():
    depth = np.full((3, 3), 700.0)
    depth[:, 2] = 720.0  # a step between columns 1 and 2
    depth[0, 0] = np.nan
    y, x = np.mgrid[0:3, 0:3].astype(float)
    V, F = grid_mesh(np.stack([x, y, depth], -1), depth, jump=6.0)
    assert len(F) == 2 and len(V) == 4  # the one cell left of the step without the hole


def test_landmarks_layout(scans, scan_subjects):
    folder = scans("landmarks", "obj")
    video = folder / "F001" / "Happy"
    assert not (video / "camera.json").exists() and not (video / "0000.png").exists()
    world = truth_world(scan_subjects, VIDEO)
    features = np.asarray(generic_model().dense_features)
    names = generic_model().feature_names
    errors = []
    for t in range(len(world)):
        marks = read_landmarks(video / f"{t:04d}.landmarks.txt", names)
        errors.append(np.linalg.norm(marks - world[t][features], axis=1))
    errors = np.concatenate(errors)
    rms = np.sqrt(np.nanmean(errors**2))
    assert 0.6 < rms < 1.5 and np.isnan(errors).mean() < 0.1  # ~1 mm, a few missed
    V, _ = read_mesh(video / "0000.obj")
    assert np.median(on_surface(V, world[0])) < 0.4


def test_registered_layout_keeps_the_model_topology(scan_subjects, tmp_path):
    out = simulate_scans(
        scan_subjects, tmp_path / "reg", layout="registered", fmt="wrl", videos=["S02_fear"],
        params=ScanParams(topology="coarse"), seed=3,
    )  # fmt: skip
    assert out.videos == {"S02_fear": "M002/Fear"}
    V, _ = read_mesh(tmp_path / "reg" / "M002" / "Fear" / "0004.wrl", faces=False)
    world = truth_world(scan_subjects, "S02_fear")
    error = np.linalg.norm(V - world[4][generic_model().coarse_to_dense], axis=1)
    assert V.shape == (268, 3) and np.sqrt((error**2).mean()) < 0.3
    with ScanFolder(tmp_path / "reg") as f:
        assert f.videos == ["M002_fear"] and f.video("M002_fear").layout == "registered"


def test_same_seed_same_scans(scan_subjects, small_scanner, tmp_path):
    args = dict(layout="landmarks", fmt="ply", videos=["S02_fear"], params=small_scanner)
    a = simulate_scans(scan_subjects, tmp_path / "a", seed=5, **args)
    simulate_scans(scan_subjects, tmp_path / "b", seed=5, **args)
    simulate_scans(scan_subjects, tmp_path / "c", seed=6, **args)
    assert a.frames > 10
    for name in ("0003.ply", "0003.landmarks.txt"):
        same = [(tmp_path / x / "M002" / "Fear" / name).read_bytes() for x in "abc"]
        assert same[0] == same[1] != same[2]


def test_bad_requests_are_clear(scan_subjects, tmp_path):
    with pytest.raises(GemFileError, match="no video 'S09_anger'"):
        simulate_scans(scan_subjects, tmp_path / "x", videos=["S09_anger"])
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("mine")
    with pytest.raises(GemFileError, match="not empty"):
        simulate_scans(scan_subjects, tmp_path / "full", videos=["S01_anger"])
    assert (tmp_path / "full" / "keep.txt").read_text() == "mine"
    with pytest.raises(ValueError, match="layout"):
        simulate_scans(scan_subjects, tmp_path / "y", layout="photos")
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()
