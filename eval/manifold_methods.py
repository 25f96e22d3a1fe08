"""The paper's method and its ablations as scored methods.

``gem3d`` is the paper's method: the generalized expression manifold (`gem3d train`) and the
filter of Eqs. 5-6 (`gem3d recognize`). Each ablation changes one part, to show what it is
worth: ``gem3d-euclidean`` embeds by Euclidean instead of geodesic distance,
``gem3d-no-transfer`` trains on each subject's own deformation instead of its transfer onto
the standard model, ``gem3d-no-filter`` decides each frame alone (Eq. 6 without Eq. 5's
prediction from the previous frame).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict
from typing import Any, ClassVar

import numpy as np

from gem3d.dataset.reader import GemFile
from gem3d.tools.edit.editor import EditedVideo, edit_video
from gem3d.tools.edit.mapping import ExpressionMap
from gem3d.tools.manifold.local_deformation import local_meshes, neutral_meshes
from gem3d.tools.manifold.training import TrainedManifold, TrainingParams, train
from gem3d.tools.recognize.recognizer import ExpressionRecognizer

from .method import Method, Recognizer

TRAINING_DEFAULTS = asdict(TrainingParams())


class ManifoldRecognizer(Recognizer):
    """A trained manifold and its filter (or the per-frame decision)."""

    def __init__(self, model: TrainedManifold, filtered: bool, edits: bool) -> None:
        self.model, self.filtered, self.edits = model, filtered, edits

    def predict(self, f: GemFile, video_id: str) -> np.ndarray:
        video = f.video(video_id)
        recognizer = ExpressionRecognizer(self.model)
        neutral = neutral_meshes(f, video.subject)[0]
        posterior = recognizer.predict_proba(local_meshes(video, "coarse"), neutral)
        if self.filtered:
            return posterior
        alone = recognizer.filter
        return np.array([alone.reset() or alone.update(p) for p in recognizer.points_])

    def edit(self, f: GemFile, video_id: str, mapping: ExpressionMap) -> EditedVideo:
        """The video edited with F (paper Sec. 5.3), by this fold's model."""
        return edit_video(f, video_id, self.model, mapping)


class ManifoldMethod(Method):
    name: ClassVar[str] = "gem3d"
    summary: ClassVar[str] = "the paper: generalized manifold (geodesic), transfer, filter"
    defaults: ClassVar[dict[str, Any]] = {**TRAINING_DEFAULTS, "filter": True}
    edits: ClassVar[bool] = True  # the ablations are of recognition: only the paper's edits

    def fit(self, f: GemFile, subjects: Sequence[str]) -> ManifoldRecognizer:
        params = {k: v for k, v in self.parameters.items() if k != "filter"}
        model = train(f, subjects, TrainingParams(**params))
        return ManifoldRecognizer(model, self.parameters["filter"], self.edits)


class EuclideanManifold(ManifoldMethod):
    name = "gem3d-euclidean"
    summary = "ablation: the manifold with Euclidean instead of geodesic distance"
    defaults = {**ManifoldMethod.defaults, "metric": "euclidean"}
    edits = False


class NoTransferManifold(ManifoldMethod):
    name = "gem3d-no-transfer"
    summary = "ablation: each subject's own deformation, no transfer to the standard model"
    defaults = {**ManifoldMethod.defaults, "transfer": False}
    edits = False


class UnfilteredManifold(ManifoldMethod):
    name = "gem3d-no-filter"
    summary = "ablation: each frame decided alone, without the temporal filter"
    defaults = {**ManifoldMethod.defaults, "filter": False}
    edits = False
