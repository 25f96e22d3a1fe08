"""Recognising the expression of a probe video with a trained manifold (paper Sec. 5.2).

Each frame's local coarse deformation (relative to its subject's neutral, as in training) is
transferred onto the standard model, progressively with the model's temporal weight, embedded
out of sample, and filtered (`expression_filter`). `ExpressionRecognizer` takes frames one at
a time, as a live capture would; `recognize_video` takes a whole video of a database.
"""

from __future__ import annotations

import numpy as np

from gem3d.dataset.reader import GemFile
from gem3d.dataset.schema import EXPRESSIONS
from gem3d.tools.manifold.local_deformation import local_meshes, neutral_meshes
from gem3d.tools.manifold.training import TrainedManifold, coarse_transfer

from .expression_filter import ExpressionFilter


class ExpressionRecognizer:
    """Streaming recognition: ``start`` with the subject's neutral, then ``update`` per frame.

    Attributes
    ----------
    deformation_ : list of float
        Each frame's deformation on the standard model (mm, RMS over the vertices), the
        weight of its posterior in `decision`.
    points_ : list of ndarray of shape (6,)
        Each frame's embedding.
    """

    def __init__(self, model: TrainedManifold) -> None:
        self.model = model
        self.filter = ExpressionFilter.of_model(model.expression_model)

    def start(self, neutral_coarse: np.ndarray) -> ExpressionRecognizer:
        """Begin a video of the subject whose neutral coarse mesh (V, 3) is given."""
        self.transfer_ = coarse_transfer(
            neutral_coarse, self.model.standard_coarse, self.model.params
        )
        self.previous_ = self.transfer_.target_
        self.filter.reset()
        self.deformation_: list[float] = []
        self.points_: list[np.ndarray] = []
        return self

    def update(self, local_coarse: np.ndarray) -> np.ndarray:
        """Take one frame's local coarse mesh (V, 3); return ``p(S_t | I_0:t)`` (6,)."""
        self.previous_ = self.transfer_.transfer(local_coarse, self.previous_)
        vector = self.model.deformation_vectors(self.previous_[None])
        self.deformation_ += rms_deformation(vector).tolist()
        self.points_.append(self.model.embedding.transform(vector)[0])
        return self.filter.update(self.points_[-1])

    def predict_proba(self, local_coarse: np.ndarray, neutral_coarse: np.ndarray) -> np.ndarray:
        """The posterior (T, 6) of a whole video's local coarse meshes (T, V, 3)."""
        self.start(neutral_coarse)
        moved = self.transfer_.transform(local_coarse)
        vectors = self.model.deformation_vectors(moved)
        self.deformation_ = rms_deformation(vectors).tolist()
        self.points_ = list(self.model.embedding.transform(vectors))
        return self.filter.run(np.array(self.points_))


def rms_deformation(vectors: np.ndarray) -> np.ndarray:
    """Each deformation vector's (T, 3V) RMS vertex displacement (T,), mm."""
    return np.sqrt((vectors**2).reshape(len(vectors), -1, 3).sum(axis=2).mean(axis=1))


def decision(posterior: np.ndarray, deformation: np.ndarray) -> str:
    """The video's expression: the posterior summed over frames, each weighted by how far its
    face is deformed (a neutral frame says nothing of the expression)."""
    weights = np.asarray(deformation, np.float64)
    if not weights.sum() > 0:
        weights = np.ones(len(posterior))
    return EXPRESSIONS[int(np.argmax(weights @ np.asarray(posterior)))]


def recognize_video(
    f: GemFile, video_id: str, model: TrainedManifold
) -> tuple[np.ndarray, np.ndarray]:
    """Posterior (T, 6) and per-frame deformation (T,) of a database video."""
    video = f.video(video_id)
    neutral = neutral_meshes(f, video.subject)[0]
    recognizer = ExpressionRecognizer(model)
    posterior = recognizer.predict_proba(local_meshes(video, "coarse"), neutral)
    return posterior, np.asarray(recognizer.deformation_)
