"""Deformation transfer (Eqs. 1-4) against closed-form cases, with the shipped pinning."""

from __future__ import annotations

import numpy as np
import pytest

from gem3d.tools.face.topology import generic_model
from gem3d.tools.manifold.training import PINNED, pinned_vertices
from gem3d.tools.manifold.transfer import DeformationTransfer, cholmod_available
from gem3d.tools.synth.identity import neutral_face, sample_identity

MODEL = generic_model()
SOLVERS = ["splu", pytest.param("cholmod", marks=pytest.mark.skipif(
    not cholmod_available(), reason="scikit-sparse (CHOLMOD) not installed"))]  # fmt: skip


def meshes(resolution: str):
    """Two different faces of one topology: the mean face and a sampled identity."""
    identity = sample_identity(np.random.default_rng(3), "female")
    dense = np.asarray(neutral_face(MODEL, identity), float)
    if resolution == "coarse":
        other = dense[MODEL.coarse_to_dense]
        return np.asarray(MODEL.coarse_vertices, float), other, MODEL.coarse_faces
    return np.asarray(MODEL.dense_vertices, float), dense, MODEL.dense_faces


def pin(resolution: str) -> int:
    coarse, dense = pinned_vertices(PINNED)
    return coarse if resolution == "coarse" else dense


def rotation(a: float, b: float) -> np.ndarray:
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    return np.array([[ca, -sa, 0], [sa, ca, 0], [0, 0, 1]]) @ np.array(
        [[1, 0, 0], [0, cb, -sb], [0, sb, cb]]
    )


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("resolution", ["coarse", "dense"])
def test_the_identity_deformation_leaves_the_target_unchanged(resolution, solver):
    source, target, faces = meshes(resolution)
    transfer = DeformationTransfer(pinned=pin(resolution), solver=solver).fit(source, target, faces)
    assert transfer.solver_ == solver
    np.testing.assert_allclose(transfer.transfer(source), target, atol=1e-8)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("resolution", ["coarse", "dense"])
def test_a_global_similarity_is_reproduced_exactly(resolution, solver):
    source, target, faces = meshes(resolution)
    k = pin(resolution)
    transfer = DeformationTransfer(pinned=k, solver=solver).fit(source, target, faces)
    R, s = rotation(0.4, -0.3), 1.15
    out = transfer.transfer(s * source @ R.T + [5.0, -2.0, 7.0])
    expected = s * (target - target[k]) @ R.T + target[k]  # about the pinned vertex
    np.testing.assert_allclose(out, expected, atol=1e-7)


def test_a_general_affine_map_is_not_reproduced_with_the_normal_vertex():
    source, target, faces = meshes("coarse")
    k = pin("coarse")
    transfer = DeformationTransfer(pinned=k).fit(source, target, faces)
    M = np.array([[1.3, 0.2, 0.0], [0.0, 0.8, 0.3], [0.1, 0.0, 1.1]])
    out = transfer.transfer(source @ M.T)
    assert np.abs(out - ((target - target[k]) @ M.T + target[k])).max() > 0.1


def test_a_subjects_deformation_transferred_onto_itself_is_reproduced():
    _, face, faces = meshes("coarse")
    rng = np.random.default_rng(0)
    k = pin("coarse")
    deformed = face + rng.normal(0, 1.5, face.shape)
    deformed += face[k] - deformed[k]  # the pinned vertex stays where it is
    transfer = DeformationTransfer(pinned=k).fit(face, face, faces)
    np.testing.assert_allclose(transfer.transfer(deformed), deformed, atol=1e-8)


def noisy_sequence(source: np.ndarray, n: int = 24, seed: int = 0) -> np.ndarray:
    """A smile-like smooth deformation with noise on every vertex."""
    rng = np.random.default_rng(seed)
    ramp = np.sin(np.linspace(0, np.pi, n))[:, None, None]
    bulge = np.zeros_like(source)
    bulge[:, 1] = 0.05 * source[:, 0] ** 2 / 10
    return source + ramp * bulge + rng.normal(0, 0.4, (n, *source.shape))


def test_sigma_to_zero_equals_the_per_frame_solve():
    source, target, faces = meshes("coarse")
    frames = noisy_sequence(source)
    per_frame = DeformationTransfer(pinned=pin("coarse")).fit(source, target, faces)
    tiny = DeformationTransfer(pinned=pin("coarse"), sigma=1e-12).fit(source, target, faces)
    expected = np.stack([per_frame.transfer(f) for f in frames])
    np.testing.assert_allclose(tiny.transform(frames), expected, atol=1e-6)
    np.testing.assert_allclose(per_frame.transform(frames), expected, atol=1e-10)


def test_a_larger_sigma_smooths_a_noisy_sequence():
    source, target, faces = meshes("coarse")
    frames = noisy_sequence(source)

    def acceleration(sigma: float) -> float:
        transfer = DeformationTransfer(pinned=pin("coarse"), sigma=sigma).fit(source, target, faces)
        out = transfer.transform(frames)
        return float(np.linalg.norm(np.diff(out, 2, axis=0), axis=2).mean())

    accelerations = [acceleration(sigma) for sigma in (0.0, 3e-5, 1e-4, 1e-3)]
    assert accelerations == sorted(accelerations, reverse=True)  # smoother as sigma grows
    assert accelerations[1] < 0.97 * accelerations[0]  # the default already smooths
    assert accelerations[-1] < 0.85 * accelerations[0]


def test_bad_input_is_refused():
    source, target, faces = meshes("coarse")
    with pytest.raises(ValueError, match="one shape"):
        DeformationTransfer(pinned=0).fit(source, target[:-1], faces)
    with pytest.raises(ValueError, match="not a vertex"):
        DeformationTransfer(pinned=len(source)).fit(source, target, faces)
    with pytest.raises(ValueError, match="finite"):
        DeformationTransfer(pinned=0).fit(source * np.nan, target, faces)
    with pytest.raises(ValueError, match="unknown solver"):
        DeformationTransfer(pinned=0, solver="magic").fit(source, target, faces)
    transfer = DeformationTransfer(pinned=0).fit(source, target, faces)
    with pytest.raises(ValueError, match="shape"):
        transfer.transfer(source[:10])
