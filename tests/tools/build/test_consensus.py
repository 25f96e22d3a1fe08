"""A subject's neutral agreed by its videos: the aligned mean of their reference fits."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gem3d.dataset import GemFileError
from gem3d.tools.build.consensus import (
    MIN_VIDEOS,
    agreed_neutral,
    read_consensus,
    subject_consensus,
    write_consensus,
)
from gem3d.tools.face.pose import rigid_align


def moved(mesh: np.ndarray, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    R = Rotation.from_rotvec(rng.normal(0, 0.3, 3)).as_matrix()
    return mesh @ R.T + rng.normal(0, 50, 3)


def rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(((rigid_align(a, b) - b) ** 2).sum(axis=1).mean()))


def test_the_agreed_neutral_averages_out_each_fits_own_error():
    rng = np.random.default_rng(0)
    face = rng.normal(0, 40, (300, 3))
    errors = [rng.normal(0, 1.0, face.shape) for _ in range(4)]
    fits = [moved(face + e, k) for k, e in enumerate(errors)]
    mean = agreed_neutral(fits)
    assert rms(mean, face) < 0.95  # about 1/sqrt(4) of each fit's 1.73 mm
    assert all(rms(fit, face) > 1.5 for fit in fits)
    np.testing.assert_allclose(agreed_neutral([fits[0]] * 3), fits[0], atol=1e-9)
    in_place = np.sqrt(((mean - fits[0]) ** 2).sum(axis=1).mean())
    assert in_place < 2.0 and np.abs(fits[1] - fits[0]).max() > 50  # in the first fit's frame


def test_only_subjects_filmed_more_than_once_without_a_hand_fit_agree():
    rng = np.random.default_rng(1)
    mesh = {v: rng.normal(0, 40, (50, 3)) for v in ("A1", "A2", "B1", "C1", "C2", "D1", "D2")}
    fits = dict(mesh, D2=None)  # D2 had no reference frame: D is left with one fit
    consensus = subject_consensus(fits, lambda v: v[0], hand_fitted=["C"])
    assert MIN_VIDEOS == 2 and sorted(consensus) == ["A"]
    np.testing.assert_allclose(consensus["A"], agreed_neutral([mesh["A1"], mesh["A2"]]))


def test_consensus_file_round_trips_and_a_bad_one_is_one_error(tmp_path):
    rng = np.random.default_rng(2)
    neutrals = {s: rng.normal(size=(5, 3)) for s in ("S01", "S-02.b", "file", "allow_pickle")}
    path = tmp_path / "consensus.npz"
    write_consensus(path, neutrals)
    back = read_consensus(path)
    assert sorted(back) == sorted(neutrals)
    for s in neutrals:
        np.testing.assert_array_equal(back[s], neutrals[s])
    write_consensus(path, {})
    assert read_consensus(path) == {}
    assert [p.name for p in tmp_path.iterdir()] == ["consensus.npz"]
    path.write_bytes(b"not a numpy file")
    with pytest.raises(GemFileError, match="consensus"):
        read_consensus(path)
