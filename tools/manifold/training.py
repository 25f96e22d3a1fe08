"""Training the generalized expression manifold from a database's training subjects.

The paper's steps in order: the standard model from the training subjects' neutrals; each
training video's local coarse deformation transferred onto it with the temporal constraint
(Eqs. 1-4); each video's standard-model deformation vectors resampled to a common length;
the Lipschitz embedding with geodesic distance on the apex frames of each expression; the
clusters and probability tables of Sec. 5.1 (transitions counted on native frames). Only the
training subjects' neutrals and videos are read, video by video; held-out subjects never
reach training. Only basic videos (neutral, apex, neutral) train: transitions and blends are
probes.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from gem3d.dataset.errors import GemFileError
from gem3d.dataset.reader import GemFile
from gem3d.dataset.schema import EXPRESSIONS
from gem3d.tools.face.topology import generic_model

from .expression_model import ExpressionModel
from .lipschitz import LipschitzEmbedding
from .local_deformation import local_meshes, neutral_meshes
from .resample import resample
from .standard_model import StandardModel
from .transfer import DeformationTransfer

# the inner corner of the right eye: the medial canthal tendon ties it to the bone, so no
# expression moves it (the head frame's origin lies between the two inner corners)
PINNED = "right_eye_inner"

Progress = Callable[[str, int, int], None]  # (stage, done, total)


@dataclass(frozen=True)
class TrainingParams:
    """Every choice of training, stored in the model file (the paper leaves them open)."""

    sigma: float = 3e-5  # temporal weight of the transfer, relative to mean diag(Am'Am)
    length: int = 50  # resampled points per training video
    apex_intensity: float = 0.9  # reference sets: resampled points at least this intense
    n_neighbors: int = 10  # k of the geodesic neighbour graph
    n_components: int | None = 50  # principal components the distances are taken in
    n_clusters: int = 36  # r, K-means clusters
    delta: float = 1e-4  # p(c_n2 | c_n1) of a transition never seen
    neutral_floor: float = 0.05  # least intensity of a cluster for every expression
    seed: int = 0  # K-means and the randomised PCA
    pinned: str = PINNED  # feature point held fixed by deformation transfer
    solver: str = "auto"  # sparse factorisation: auto, cholmod or splu
    metric: str = "geodesic"  # of the embedding; euclidean is an ablation
    transfer: bool = True  # False: each subject's own deformation (an ablation)

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> TrainingParams:
        return cls(**json.loads(text))


@dataclass
class TrainedManifold:
    """What training learns: everything a model file holds."""

    params: TrainingParams
    subjects: list[str]
    held_out: list[str]
    videos: list[str]
    video_expression: np.ndarray  # (Nv,) index into EXPRESSIONS
    video_frames: np.ndarray  # (Nv,)
    standard_coarse: np.ndarray
    standard_dense: np.ndarray
    embedding: LipschitzEmbedding
    expression_model: ExpressionModel
    point_video: np.ndarray  # (M,)
    point_frame: np.ndarray  # (M,)
    point_expression: np.ndarray  # (M,)
    point_intensity: np.ndarray  # (M,)
    reference: np.ndarray  # (M, 6)
    solver: str
    database_content_id: str = ""
    split: str | None = None
    fold: str | None = None
    source_ids: list[str] = field(default_factory=list)

    def deformation_vectors(self, standard_frames: np.ndarray) -> np.ndarray:
        """Coarse standard-model frames (T, V, 3) as deformation vectors (T, 3V)."""
        return (np.asarray(standard_frames) - self.standard_coarse).reshape(
            len(standard_frames), -1
        )


def pinned_vertices(name: str) -> tuple[int, int]:
    """The coarse and dense vertex of the feature point deformation transfer pins."""
    model = generic_model()
    if name not in model.feature_names:
        raise ValueError(f"unknown feature point {name!r} to pin")
    coarse = int(model.feature(name))
    return coarse, int(model.coarse_to_dense[coarse])


class OwnDeformation:
    """The ablation without deformation transfer: a subject's own local deformation laid on
    the target unchanged, ``target + (frame - neutral)``; the interface of a fitted
    `DeformationTransfer`."""

    solver_ = "none"

    def __init__(self, neutral: np.ndarray, target: np.ndarray) -> None:
        self.neutral, self.target_ = np.asarray(neutral, np.float64), np.asarray(target)

    def transform(self, frames: np.ndarray) -> np.ndarray:
        return self.target_ + (np.asarray(frames, np.float64) - self.neutral)

    def transfer(self, frame: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
        return self.target_ + (np.asarray(frame, np.float64) - self.neutral)


def coarse_transfer(
    source_neutral: np.ndarray, target: np.ndarray, params: TrainingParams
) -> DeformationTransfer | OwnDeformation:
    """The coarse transfer from a subject's neutral onto `target`, with the temporal weight
    (the subject's own deformation where ``params.transfer`` is off)."""
    if not params.transfer:
        return OwnDeformation(source_neutral, target)
    pin = pinned_vertices(params.pinned)[0]
    transfer = DeformationTransfer(pinned=pin, sigma=params.sigma, solver=params.solver)
    return transfer.fit(source_neutral, target, generic_model().coarse_faces)


def training_videos(f: GemFile, subjects: Sequence[str]) -> list[str]:
    """The basic videos of `subjects`, sorted, each with labels and an expression."""
    chosen = set(subjects)
    out = []
    for vid, video in sorted(f.videos.items()):
        a = video.attrs
        if a.get("subject") in chosen and a.get("kind") == "basic" and not a.get("labels_withheld"):
            out.append(vid)
    return out


def train(
    f: GemFile,
    subjects: Sequence[str],
    params: TrainingParams | None = None,
    progress: Progress | None = None,
) -> TrainedManifold:
    """Train on the basic videos of `subjects` in the open database `f`."""
    params = params or TrainingParams()
    step = progress or (lambda stage, done, total: None)
    subjects = sorted(subjects)
    if len(subjects) < 1:
        raise ValueError("training needs at least one subject")
    missing = [s for s in subjects if s not in f.subjects]
    if missing:
        raise GemFileError(f.path, f"no subject {missing[0]!r}", "/subjects")
    videos = training_videos(f, subjects)
    assert all(f.video(v).subject in subjects for v in videos)  # held-out subjects stay out
    expressions = [f.video(v).expression for v in videos]
    for expr in EXPRESSIONS:
        if expr not in expressions:
            raise GemFileError(f.path, f"no training video of {expr}: every expression needs one")
    neutrals = {s: neutral_meshes(f, s) for s in subjects}
    standard = StandardModel().fit(
        np.stack([neutrals[s][0] for s in subjects]), np.stack([neutrals[s][1] for s in subjects])
    )
    vectors, native, frames, times, intensity, video_index = [], [], [], [], [], []
    transfers: dict[str, DeformationTransfer] = {}
    solver = "splu"
    for i, vid in enumerate(videos):
        video = f.video(vid)
        s = video.subject
        if s not in transfers:
            transfers[s] = coarse_transfer(neutrals[s][0], standard.coarse_, params)
            solver = transfers[s].solver_
        moved = transfers[s].transform(local_meshes(video, "coarse"))
        v = (moved - standard.coarse_).reshape(len(moved), -1)
        resampled, t = resample(v, params.length)
        labels = np.asarray(video["labels/intensity"][()], np.float64)
        vectors.append(resampled)
        native.append(v.astype(np.float32))
        frames.append(len(v))
        times.append(t)
        intensity.append(np.interp(t, np.arange(len(labels)), labels))
        video_index.append(np.full(params.length, i, np.int32))
        step("transfer", i + 1, len(videos))
    X = np.concatenate(vectors)
    point_intensity = np.concatenate(intensity)
    video_expression = np.array([EXPRESSIONS.index(e) for e in expressions], np.uint8)
    point_video = np.concatenate(video_index)
    point_expression = video_expression[point_video]
    reference = np.zeros((len(X), len(EXPRESSIONS)), bool)
    apex = point_intensity >= params.apex_intensity
    reference[np.flatnonzero(apex), point_expression[apex]] = True
    step("embed", 0, 1)
    embedding = LipschitzEmbedding(
        n_neighbors=params.n_neighbors,
        n_components=params.n_components,
        seed=params.seed,
        metric=params.metric,
    ).fit(X, reference)
    step("embed", 1, 1)
    sequences = [embedding.transform(v) for v in native]
    model = ExpressionModel(
        n_clusters=params.n_clusters,
        delta=params.delta,
        neutral_floor=params.neutral_floor,
        seed=params.seed,
    ).fit(embedding.embedding_, point_expression, point_intensity, sequences)
    step("clusters", 1, 1)
    return TrainedManifold(
        params=params,
        subjects=list(subjects),
        held_out=sorted(set(f.subjects) - set(subjects)),
        videos=videos,
        video_expression=video_expression,
        video_frames=np.array(frames, np.int64),
        standard_coarse=standard.coarse_,
        standard_dense=standard.dense_,
        embedding=embedding,
        expression_model=model,
        point_video=point_video,
        point_frame=np.concatenate(times),
        point_expression=point_expression,
        point_intensity=point_intensity,
        reference=reference,
        solver=solver,
        database_content_id=f.content_id or "",
        source_ids=[f.content_id] if f.content_id else [],
    )
