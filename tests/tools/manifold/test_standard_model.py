"""The standard model: the generalised-Procrustes mean of neutral meshes."""

from __future__ import annotations

import numpy as np
import pytest

from gem3d.tools.face.topology import generic_model
from gem3d.tools.manifold.standard_model import StandardModel
from gem3d.tools.synth.identity import neutral_face, sample_identity

MODEL = generic_model()


def faces(n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    dense = np.stack(
        [neutral_face(MODEL, sample_identity(rng, ("female", "male")[i % 2])) for i in range(n)]
    ).astype(float)
    return dense[:, MODEL.coarse_to_dense], dense


def test_the_mean_of_moved_copies_of_one_face_is_that_face():
    coarse, dense = faces(1)
    a = 0.2
    R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    moved_c = np.stack([coarse[0], coarse[0] @ R.T + [3, 1, 2], coarse[0] - 4.0])
    moved_d = np.stack([dense[0], dense[0] @ R.T + [3, 1, 2], dense[0] - 4.0])
    sm = StandardModel().fit(moved_c, moved_d)
    np.testing.assert_allclose(sm.coarse_, coarse[0], atol=1e-6)
    np.testing.assert_allclose(sm.dense_, dense[0], atol=1e-6)


def test_the_mean_lies_between_the_faces_and_its_resolutions_agree():
    coarse, dense = faces(4)
    sm = StandardModel().fit(coarse, dense)
    np.testing.assert_allclose(sm.dense_[MODEL.coarse_to_dense], sm.coarse_, atol=1e-9)
    spread = np.linalg.norm(coarse - coarse.mean(0), axis=2).mean()
    assert np.linalg.norm(sm.coarse_ - coarse.mean(0), axis=1).mean() < 0.2 * spread
    assert sm.n_iter_ < 20


def test_bad_input_is_refused():
    coarse, dense = faces(2)
    with pytest.raises(ValueError, match="neutrals"):
        StandardModel().fit(coarse, dense[:1])
    with pytest.raises(ValueError, match="finite"):
        StandardModel().fit(coarse * np.nan, dense)
