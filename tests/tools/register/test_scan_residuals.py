"""The residuals a scanned fit keeps (fit quality without ground truth), on the real scan's
one-frame build: stored, finite, and what an independent computation finds."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from realscan import james_database, surface_distance

from gem3d.dataset.reader import GemFile
from gem3d.tools.capture.scans import read_mesh
from gem3d.tools.face.topology import generic_model
from gem3d.tools.register.scan_residuals import ScanSurface

MODEL = generic_model()


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    db = james_database(tmp_path_factory.mktemp("james"))
    with GemFile(db, ("database",)) as f:
        (vid,) = f.videos
        v = f.video(vid)
        arrays = {k: v[f"residuals/{k}"].read() for k in v["residuals"]}
        fit = {k: v[k].read()[0].astype(np.float64) for k in ("coarse", "dense", "landmarks")}
    V, F = read_mesh(next(db.parent.rglob("0000.obj")))
    return arrays, fit, V, F


def plain_distance(p: np.ndarray, V: np.ndarray, F: np.ndarray) -> float:
    """Distance of one point to the scan, computed another way: over every triangle with a
    vertex within 20 mm, the foot of the perpendicular on its plane when inside it (by
    barycentric coordinates), else the nearest point of its three edges."""
    tri = V[F[(np.linalg.norm(V[F] - p, axis=2) < 20).any(axis=1)]]
    a, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    n = np.cross(e1, e2)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    foot = p - ((p - a) * n).sum(1)[:, None] * n
    uvw = np.linalg.solve(np.stack([e1, e2, n], axis=2), (foot - a)[:, :, None])[:, :, 0]
    inside = (uvw[:, 0] >= 0) & (uvw[:, 1] >= 0) & (uvw[:, 0] + uvw[:, 1] <= 1)
    best = np.linalg.norm(foot[inside] - p, axis=1).min(initial=np.inf)
    for s, t in ((0, 1), (1, 2), (2, 0)):
        start, edge = tri[:, s], tri[:, t] - tri[:, s]
        along = np.clip(((p - start) * edge).sum(1) / (edge * edge).sum(1), 0, 1)
        best = min(best, np.linalg.norm(start + along[:, None] * edge - p, axis=1).min())
    return float(best)


def test_every_residual_is_stored_and_finite(built):
    arrays, *_ = built
    names = {f"{m}_to_scan_{s}" for m in ("coarse", "dense") for s in ("median", "p95", "on_scan")}
    assert set(arrays) == names | {"landmarks_median", "landmarks_max"}
    for name, value in arrays.items():
        assert value.shape == (1,) and value.dtype == np.float32 and np.isfinite(value).all(), name
    assert arrays["dense_to_scan_on_scan"][0] > 0.9 and arrays["coarse_to_scan_on_scan"][0] > 0.9


def test_the_distances_are_the_scans_surface_distances(built):
    _, fit, V, F = built
    points = fit["dense"][np.linspace(0, len(fit["dense"]) - 1, 12).astype(int)]
    points = np.vstack([points, points[:3] + [[0, 0, 2.0]]])  # and some off the surface
    mine = ScanSurface(V, F).distances(points)
    brute = np.array([plain_distance(p, V, F) for p in points])
    ok = np.isfinite(mine)  # a vertex over the scan's border is not measured
    assert ok.sum() >= 12
    assert np.allclose(mine[ok], brute[ok], atol=1e-6)


def test_the_stored_figures_are_the_fits(built):
    arrays, fit, V, F = built
    for mesh in ("dense", "coarse"):
        d = surface_distance(fit[mesh], V, F)  # the real-scan test's own computation
        measured = ScanSurface(V, F).distances(fit[mesh])
        ok = np.isfinite(measured)
        assert np.allclose(measured[ok], d[ok], atol=1e-4)
        assert arrays[f"{mesh}_to_scan_median"][0] == pytest.approx(np.median(d[ok]), abs=1e-4)
        assert arrays[f"{mesh}_to_scan_p95"][0] == pytest.approx(np.percentile(d[ok], 95), abs=1e-4)
    marks = np.linalg.norm(fit["dense"][MODEL.dense_features] - fit["landmarks"], axis=1)
    assert arrays["landmarks_median"][0] == pytest.approx(np.median(marks), abs=1e-4)
    assert arrays["landmarks_max"][0] == pytest.approx(marks.max(), abs=1e-4)
    print({k: round(float(v[0]), 3) for k, v in arrays.items()})


def test_a_point_over_the_border_or_not_finite_is_not_measured():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])
    F = np.array([[0, 1, 2], [1, 3, 2]])
    d = ScanSurface(V, F).distances(np.array([[0.5, 0.5, 1.0], [np.nan, 0, 0]]))
    assert np.isnan(d).all()  # every vertex of a lone quad is on its border


def test_a_textured_build_keeps_its_scans_residuals_and_a_registered_one_none(scan_builds):
    with h5py.File(scan_builds("textured").output) as f:
        (v,) = f["videos"].values()
        res = {k: d[()] for k, d in v["residuals"].items()}
        valid = v["flags/valid"][()]
    assert "landmarks_median" not in res  # tracked in the images: no 3D landmarks given
    assert np.isfinite(res["dense_to_scan_median"][valid]).all()
    assert np.nanmedian(res["dense_to_scan_median"]) < 2.0
    assert (res["dense_to_scan_on_scan"][valid] > 0.5).all()
    with h5py.File(scan_builds("registered").output) as f:
        (v,) = f["videos"].values()
        assert "residuals" not in v  # the scans are the fit
