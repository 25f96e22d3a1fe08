"""Baselines without the manifold, on each subject's raw local coarse deformation.

The feature of a frame is its coarse mesh in the head frame minus its subject's neutral
(nothing transferred). Training frames are those of the training subjects' basic videos whose
intensity label reaches ``min_intensity``, labelled with their video's expression.
``nn-raw`` gives each frame the expression of its nearest training frame (a posterior of
``1 - eps`` there, the rest shared); ``pca-linear`` projects onto principal components and
reads a multinomial logistic regression per frame, smoothed over time by an exponential
moving average (causal, as a live capture would have it).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from sklearn.decomposition import PCA
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from gem3d.dataset.reader import GemFile
from gem3d.dataset.schema import EXPRESSIONS
from gem3d.tools.manifold.local_deformation import local_meshes, neutral_meshes
from gem3d.tools.manifold.training import training_videos

from .method import Method, Recognizer


def raw_deformation(f: GemFile, video_id: str) -> np.ndarray:
    """A video's frames as raw local deformation vectors (T, 3V), float32."""
    video = f.video(video_id)
    local = local_meshes(video, "coarse") - neutral_meshes(f, video.subject)[0]
    return local.reshape(len(local), -1).astype(np.float32)


def training_frames(
    f: GemFile, subjects: Sequence[str], min_intensity: float
) -> tuple[np.ndarray, np.ndarray]:
    """The training subjects' expressive frames (N, 3V) and their expression indices (N,),
    read video by video."""
    features, labels = [], []
    for vid in training_videos(f, subjects):
        intense = np.asarray(f.video(vid)["labels/intensity"][()]) >= min_intensity
        features.append(raw_deformation(f, vid)[intense])
        labels.append(np.full(int(intense.sum()), EXPRESSIONS.index(f.video(vid).expression)))
    return np.concatenate(features), np.concatenate(labels)


class NearestFrame(Recognizer):
    def __init__(self, X: np.ndarray, y: np.ndarray, eps: float) -> None:
        self.X, self.y, self.eps = X, y, eps
        self.norms = (X.astype(np.float64) ** 2).sum(axis=1)

    def predict(self, f: GemFile, video_id: str) -> np.ndarray:
        q = raw_deformation(f, video_id)
        d2 = self.norms[None] - 2.0 * (q @ self.X.T)  # |q|^2 is the same for every candidate
        nearest = self.y[np.argmin(d2, axis=1)]
        posterior = np.full((len(q), len(EXPRESSIONS)), self.eps / (len(EXPRESSIONS) - 1))
        posterior[np.arange(len(q)), nearest] = 1.0 - self.eps
        return posterior


class NearestNeighbour(Method):
    name: ClassVar[str] = "nn-raw"
    summary: ClassVar[str] = "baseline: 1-nearest-neighbour frame on raw local deformation"
    defaults: ClassVar[dict[str, Any]] = {"min_intensity": 0.3, "eps": 0.05}

    def fit(self, f: GemFile, subjects: Sequence[str]) -> NearestFrame:
        X, y = training_frames(f, subjects, self.parameters["min_intensity"])
        return NearestFrame(X, y, self.parameters["eps"])


class SmoothedClassifier(Recognizer):
    def __init__(self, pipeline: Any, classes: np.ndarray, alpha: float) -> None:
        self.pipeline, self.classes, self.alpha = pipeline, classes, alpha

    def predict(self, f: GemFile, video_id: str) -> np.ndarray:
        return self.predict_features(raw_deformation(f, video_id))

    def predict_features(self, features: np.ndarray) -> np.ndarray:
        """The posterior (T, 6) of a video's raw local deformation vectors (T, 3V)."""
        per_frame = np.zeros((len(features), len(EXPRESSIONS)))
        per_frame[:, self.classes] = self.pipeline.predict_proba(features)
        smoothed = np.empty_like(per_frame)
        state = per_frame[0]
        for t, p in enumerate(per_frame):  # exponential moving average, causal
            state = p if t == 0 else self.alpha * p + (1 - self.alpha) * state
            smoothed[t] = state
        return smoothed / smoothed.sum(axis=1, keepdims=True)


class PcaLinear(Method):
    name: ClassVar[str] = "pca-linear"
    summary: ClassVar[str] = "baseline: PCA + logistic regression per frame, smoothed in time"
    defaults: ClassVar[dict[str, Any]] = {
        "min_intensity": 0.3,
        "n_components": 30,
        "C": 1.0,
        "alpha": 0.3,
        "seed": 0,
    }

    def fit(self, f: GemFile, subjects: Sequence[str]) -> SmoothedClassifier:
        p = self.parameters
        X, y = training_frames(f, subjects, p["min_intensity"])
        pipeline = make_pipeline(
            StandardScaler(),
            PCA(min(p["n_components"], *X.shape), random_state=p["seed"]),
            LogisticRegression(C=p["C"], max_iter=2000),
        ).fit(X, y)
        return SmoothedClassifier(pipeline, pipeline.classes_, p["alpha"])
