"""The standard model: the training subjects' average neutral face (paper Sec. 6).

The paper morphs the training faces into their average; here all neutrals share one
topology, so the average is vertex-wise: the generalised-Procrustes mean of the training
subjects' neutral coarse meshes (each aligned to the mean by a similarity, the mean
recomputed, until it settles), with each subject's similarity applied to its dense neutral
to average those too. The mean is kept in the first subject's head frame and at the
subjects' mean size, so it stays in millimetres.
"""

from __future__ import annotations

import numpy as np

from gem3d.tools.face.pose import umeyama


def _centroid_size(mesh: np.ndarray) -> float:
    return float(np.sqrt(((mesh - mesh.mean(axis=0)) ** 2).sum(axis=1).mean()))


class StandardModel:
    """Generalised-Procrustes mean of neutral meshes, coarse and dense.

    Parameters
    ----------
    iterations : int, default 20
        At most this many rounds of aligning to the mean and averaging.
    tol : float, default 1e-6
        Stop when the coarse mean moves less than this (mm, RMS).

    Attributes
    ----------
    coarse_ : ndarray of shape (n_coarse, 3)
    dense_ : ndarray of shape (n_dense, 3)
    n_iter_ : int
    """

    def __init__(self, *, iterations: int = 20, tol: float = 1e-6) -> None:
        self.iterations = iterations
        self.tol = tol

    def fit(self, coarse: np.ndarray, dense: np.ndarray) -> StandardModel:
        """Average the neutrals of the training subjects.

        Parameters
        ----------
        coarse : ndarray of shape (n_subjects, n_coarse, 3)
        dense : ndarray of shape (n_subjects, n_dense, 3)
        """
        coarse, dense = np.asarray(coarse, np.float64), np.asarray(dense, np.float64)
        if coarse.ndim != 3 or dense.ndim != 3 or len(coarse) != len(dense) or not len(coarse):
            raise ValueError(
                "expected the neutrals of one or more subjects, (S, V, 3) coarse and dense,"
                f" got {coarse.shape} and {dense.shape}"
            )
        if not (np.isfinite(coarse).all() and np.isfinite(dense).all()):
            raise ValueError("the neutral meshes must be finite")
        size = np.mean([_centroid_size(m) for m in coarse])
        mean = coarse[0]
        self.n_iter_ = 0
        for _ in range(self.iterations):
            self.n_iter_ += 1
            fits = [umeyama(m, mean) for m in coarse]
            new = np.mean([s * m @ R.T + t for (s, R, t), m in zip(fits, coarse, strict=True)], 0)
            s, R, t = umeyama(new, coarse[0])  # held in the first subject's frame
            new = s * new @ R.T + t
            new = (new - new.mean(0)) * (size / _centroid_size(new)) + new.mean(0)
            moved = np.sqrt(((new - mean) ** 2).sum(axis=1).mean())
            mean = new
            if moved < self.tol:
                break
        # each subject's coarse and dense neutral moved alike, so the dense mean's coarse
        # vertices are the coarse mean
        fits = [umeyama(m, mean) for m in coarse]
        aligned = zip(fits, coarse, dense, strict=True)
        moved = [(s * c @ R.T + t, s * d @ R.T + t) for (s, R, t), c, d in aligned]
        self.coarse_ = np.mean([c for c, _ in moved], axis=0)
        self.dense_ = np.mean([d for _, d in moved], axis=0)
        return self
