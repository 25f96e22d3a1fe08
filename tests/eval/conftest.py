"""Fixtures shared by the eval tests: small registered videos with their truth."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gem3d.tools.face.topology import generic_model
from gem3d.tools.register.registered import RegisteredVideo


def _registered_video(rng, error_mm: float = 0.0, unseen_far: bool = False) -> RegisteredVideo:
    model = generic_model()
    T = 4
    coarse = model.coarse_vertices.astype(np.float64)
    dense = model.dense_vertices.astype(np.float64)
    local_c = np.stack([coarse + t * 0.5 * rng.normal(size=coarse.shape) for t in range(T)])
    local_d = np.stack([dense for _ in range(T)])
    R = Rotation.from_rotvec(rng.normal(0, 0.05, (T, 3))).as_matrix()
    tr = np.array([0.0, -30.0, 750.0]) + rng.normal(0, 2.0, (T, 3))
    posed_c = np.einsum("tij,tvj->tvi", R, local_c) + tr[:, None]
    posed_d = np.einsum("tij,tvj->tvi", R, local_d) + tr[:, None]
    fit = posed_c + error_mm * rng.normal(size=posed_c.shape)
    seen_points = posed_c[:, : len(coarse) // 2] if unseen_far else posed_c
    features = rng.uniform(100, 500, (T, 22, 2))
    truth = {
        "coarse": local_c, "dense": local_d, "rotation": R, "translation": tr,
        "feature_points": features, "intensity": np.linspace(0, 1, T),
    }  # fmt: skip
    return RegisteredVideo(
        video_id="S01_anger", attrs={"expression": "anger"}, texture=None,
        range_points=list(seen_points), range_pixels=None, feature_points=features,
        coarse=fit, dense=posed_d, rotation=R, translation=tr, intensity=np.linspace(0, 1, T),
        intensity_source="derived", apex_frame=0, valid=np.ones(T, bool),
        reason=np.zeros(T, np.uint8), ground_truth=truth,
    )  # fmt: skip


@pytest.fixture
def registered_video():
    """make(rng, error_mm=0, unseen_far=False) -> a 4-frame RegisteredVideo of the generic
    model posed and deforming, its fit off by `error_mm` per coordinate; with `unseen_far`
    the range points cover only half the vertices."""
    return _registered_video


@pytest.fixture(scope="session")
def loso_runs(direct_db, tmp_path_factory):
    """The paper's method (small parameters; it edits) and nn-raw run leave-one-subject-out
    on the direct database: {name: results path}."""
    from gem3d.dataset import GemFile
    from gem3d.eval.baselines import NearestNeighbour
    from gem3d.eval.manifold_methods import ManifoldMethod
    from gem3d.eval.protocols import protocol
    from gem3d.eval.run import run_protocol

    folder = tmp_path_factory.mktemp("loso-runs")
    with GemFile(direct_db) as f:
        drawn = protocol(f, "loso")
    small = {"length": 20, "n_clusters": 12, "n_components": 20, "n_neighbors": 8}
    runs = {"gem3d": (ManifoldMethod(**small), "gem3d"), "nn-raw": (NearestNeighbour(), "nn-raw")}
    paths = {}
    for name, (method, spec) in runs.items():
        paths[name] = folder / f"{name}.json"
        run_protocol(direct_db, method, spec, drawn, paths[name])
    return paths
