"""The fit of a real head scan (menpo3d's "james", tests/data/menpo3d-james), registered from
its LJSON landmarks: how close the dense and coarse fits lie to the scan's surface, the nose
as the cheeks, the feature vertices to the landmarks, and the dense fit to the coarse one
where they share a vertex. The bounds are the issue's targets (dense p95 <= 1.0 mm, nose
dense and coarse medians <= 1.0 mm, landmarks median <= 1.5 mm), today's figures with a
margin elsewhere (measured: dense 0.11 / 0.35 mm, coarse 0.12 / 0.37 mm, nose dense 0.13 mm
and coarse 0.20 mm, cheeks dense 0.10 mm, landmarks 0.22 mm, 9.2 mm at worst: a brow)."""

from __future__ import annotations

import numpy as np
import pytest
from realscan import VIDEO, james_folder, surface_distance

from gem3d.tools.capture.scans import ScanFolder, read_mesh
from gem3d.tools.face.topology import generic_model
from gem3d.tools.register.frame_fit import vertex_normals
from gem3d.tools.register.scanned_video import register_scan_video

MODEL = generic_model()


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    root = james_folder(tmp_path_factory.mktemp("james"))
    with ScanFolder(root) as scans:
        reg = register_scan_video(scans, VIDEO)
    V, F = read_mesh(next(root.rglob("0000.obj")))
    return reg, V, F


def test_the_real_scans_fit_lies_on_it(fitted):
    reg, V, F = fitted
    assert reg.reason.tolist() == [0] and reg.attrs["scan_layout"] == "landmarks"
    dense = surface_distance(reg.dense[0], V, F)
    coarse = surface_distance(reg.coarse[0], V, F)
    marks = np.linalg.norm(reg.dense[0][MODEL.dense_features] - reg.landmarks[0], axis=1)
    figures = {
        "dense median": np.median(dense), "dense p95": np.percentile(dense, 95),
        "coarse median": np.median(coarse), "coarse p95": np.percentile(coarse, 95),
        "nose dense median": np.median(dense[MODEL.dense_regions["nose"]]),
        "cheeks dense median": np.median(dense[MODEL.dense_regions["cheeks"]]),
        "nose coarse median": np.median(coarse[MODEL.coarse_regions["nose"]]),
        "landmarks median": np.median(marks), "landmarks max": marks.max(),
    }  # fmt: skip
    print({k: round(float(v), 2) for k, v in figures.items()})
    assert figures["dense median"] < 0.2 and figures["dense p95"] <= 1.0
    assert figures["coarse median"] < 0.25 and figures["coarse p95"] < 0.75
    assert figures["nose dense median"] <= 1.0 and figures["nose coarse median"] <= 1.0
    assert figures["nose dense median"] < 2 * figures["cheeks dense median"]  # as the cheeks
    assert figures["landmarks median"] <= 1.5 and figures["landmarks max"] < 11.0


def test_where_the_dense_fit_has_a_coarse_vertex_it_is_the_coarse_fits(fitted):
    """They agree within 0.001 mm (the database's float32), far inside the fit's own accuracy
    (0.1 mm median from the scan); they were 0.38 mm median, 3.2 mm at worst, apart."""
    reg, _, _ = fitted
    apart = np.linalg.norm(reg.dense[0][MODEL.coarse_to_dense] - reg.coarse[0], axis=1)
    assert apart.max() <= 1e-3, apart.max()


def _folded(vertices: np.ndarray, faces: np.ndarray) -> int:
    """Quads facing against their corners' mean normal: the mesh folds over there."""
    q = vertices[faces]
    normals = np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 1])
    return int(((normals * vertex_normals(vertices, faces)[faces].mean(axis=1)).sum(1) < 0).sum())


def test_following_the_landmarks_folds_no_quad(fitted):
    """The brows are followed loosely: pulled onto iBUG's brow points (the eyebrow's ends, not
    the model's points on the orbital rim) the mesh folds at their outer ends."""
    reg, _, _ = fitted
    assert _folded(reg.coarse[0].astype(np.float64), MODEL.coarse_faces) == 0
    assert _folded(reg.dense[0].astype(np.float64), MODEL.dense_faces) == 0


def test_three_copies_of_the_real_scan_get_the_same_intensity_near_zero(tmp_path):
    """A face held still: the fits of the three copies differ by under 0.1 mm, which a
    per-video stretch read as intensities 0, 0.47 and 1; they are all 0."""
    with ScanFolder(james_folder(tmp_path, "gem3d22", frames=3)) as scans:
        reg = register_scan_video(scans, VIDEO)
    assert reg.reason.tolist() == [0, 0, 0] and reg.intensity_source == "derived"
    assert np.ptp(reg.intensity) <= 0.05 and reg.intensity.max() <= 0.05
