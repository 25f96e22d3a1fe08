"""`gem3d export mesh --coords camera|head|scan`: a scanned fit exported in its scan's own
frame lies on that scan (the real scan; a simulated textured scan whose files are in another
frame than its camera's), and --coords head is the deprecated --local."""

from __future__ import annotations

import shutil

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from realscan import VIDEO, james_database
from scipy.spatial import cKDTree

from gem3d.tools.capture.scans import read_mesh
from gem3d.tools.cli.main import cli
from gem3d.tools.register.scan_residuals import ScanSurface


def export(db, *args, code=0):
    result = CliRunner().invoke(cli, ["export", "mesh", str(db), *map(str, args)])
    assert result.exit_code == code, result.output
    return result


def vertices(path) -> np.ndarray:
    return read_mesh(path, faces=False)[0]


def nearest_median(points: np.ndarray, scan: np.ndarray) -> float:
    return float(np.median(cKDTree(scan).query(points)[0]))


@pytest.fixture(scope="module")
def james_db(tmp_path_factory):
    return james_database(tmp_path_factory.mktemp("james"))


def test_the_real_scans_fit_in_its_scans_frame_lies_on_it(james_db, tmp_path):
    export(james_db, "--video", VIDEO, "--coords", "scan", "-o", tmp_path / "scan.ply")
    V, F = read_mesh(next(james_db.parent.rglob("0000.obj")))
    fit = vertices(tmp_path / "scan.ply")
    assert nearest_median(fit, V) < 3.0  # the scan's vertices are ~3 mm apart
    assert np.nanmedian(ScanSurface(V, F).distances(fit)) < 0.5  # and its surface closer


def test_coords_head_is_the_deprecated_local_and_camera_the_default(james_db, tmp_path):
    export(james_db, "--video", VIDEO, "--coords", "head", "-o", tmp_path / "head.ply")
    old = export(james_db, "--video", VIDEO, "--local", "-o", tmp_path / "local.ply")
    assert "deprecated" in old.output and "--coords head" in old.output
    assert np.array_equal(vertices(tmp_path / "head.ply"), vertices(tmp_path / "local.ply"))
    export(james_db, "--video", VIDEO, "-o", tmp_path / "default.ply")
    export(james_db, "--video", VIDEO, "--coords", "camera", "-o", tmp_path / "camera.ply")
    with h5py.File(james_db) as f:
        stored = f[f"videos/{VIDEO}/dense"][0]
    assert np.allclose(vertices(tmp_path / "default.ply"), stored, atol=1e-4)
    assert np.array_equal(vertices(tmp_path / "default.ply"), vertices(tmp_path / "camera.ply"))
    assert not np.allclose(vertices(tmp_path / "head.ply"), stored, atol=1.0)
    bad = export(james_db, "--video", VIDEO, "--local", "--coords", "scan", "-o", "x.ply", code=2)
    assert "--local is --coords head" in bad.output


def test_the_scan_frame_undoes_the_builds_unit(james_db, tmp_path):
    cm = shutil.copy(james_db, tmp_path / "cm.h5")
    with h5py.File(cm, "r+") as f:
        f[f"videos/{VIDEO}"].attrs["scan_units"] = "cm"  # as if built with --units cm
    export(james_db, "--video", VIDEO, "--coords", "scan", "-o", tmp_path / "mm.ply")
    export(cm, "--video", VIDEO, "--coords", "scan", "-o", tmp_path / "cm.ply")
    assert np.allclose(vertices(tmp_path / "cm.ply") * 10, vertices(tmp_path / "mm.ply"), atol=1e-3)


def test_a_textured_fit_goes_back_into_the_frame_of_its_scan_files(scan_builds, scans, tmp_path):
    db = scan_builds("textured").output
    with h5py.File(db) as f:
        (vid,) = f["videos"]
        folder = f[f"videos/{vid}"].attrs["scan_folder"]
        R = f[f"videos/{vid}/camera/scan_rotation"][()]
    assert not np.allclose(R, np.eye(3))  # the simulated scans are in the world frame
    scan = vertices(scans("textured", "ply") / folder / "0000.ply")
    export(db, "--video", vid, "--coords", "scan", "-o", tmp_path / "scan.ply")
    export(db, "--video", vid, "--coords", "camera", "-o", tmp_path / "camera.ply")
    assert nearest_median(vertices(tmp_path / "scan.ply"), scan) < 3.0
    assert nearest_median(vertices(tmp_path / "camera.ply"), scan) > 50.0
