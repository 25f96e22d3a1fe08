"""Editing a probe video's expression (paper Sec. 5.3): search, transfer back, blend, pose.

For every frame where F fires (`mapping`), the new likelihoods ``q = F(p)`` pick the cluster
whose ``p(S | c)`` is closest to ``q``, and in it the training frame nearest the input
frame's embedding (among the cluster's frames of q's most likely expression, where it has
any). That frame's local dense deformation is taken from the database (the raw frame nearest
its resampled position), transferred onto the standard model and back onto the probe
subject's dense neutral, each with one factorised solve (sigma = 0: the blend supplies the
temporal smoothing). Each edited frame is blended with the previous output frame, as the
paper does; where an edit starts, its first frames fade in, and after it ends the last
edit's displacement fades out over the same number of frames. The output is posed with the
input frame's head pose. Frames before an edit and after its fade-out are the input, bit for
bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gem3d.dataset.reader import GemFile
from gem3d.tools.face.topology import generic_model
from gem3d.tools.manifold.local_deformation import local_meshes, neutral_meshes
from gem3d.tools.manifold.training import TrainedManifold, pinned_vertices
from gem3d.tools.manifold.transfer import DeformationTransfer
from gem3d.tools.recognize.recognizer import ExpressionRecognizer

from .mapping import ExpressionMap


@dataclass(frozen=True)
class EditParams:
    """How edits are blended into the video."""

    blend: float = 0.5  # the previous output frame's share in an edited frame
    crossfade: int = 3  # frames over which an edit fades in, and out after it ends


@dataclass
class EditedVideo:
    """An edited video: its dense meshes and which training frame each fired frame used."""

    video_id: str
    dense: np.ndarray  # (T, Vd, 3) camera frame, as the database's
    fired: np.ndarray  # (T,) bool: F fired
    changed: np.ndarray  # (T,) bool: differs from the input (fired, fading in or out)
    posterior: np.ndarray  # (T, 6) p(S_t | I_0:t) of the input
    target: np.ndarray  # (T, 6) q = F(p) where fired, NaN elsewhere
    cluster: np.ndarray  # (T,) cluster chosen, -1 where not fired
    source_video: list[str]  # (T,) training video used, "" where not fired
    source_frame: np.ndarray  # (T,) its raw frame, -1 where not fired
    source_point: np.ndarray  # (T,) the training point chosen, -1 where not fired


def nearest_cluster(model: TrainedManifold, q: np.ndarray) -> int:
    """The cluster whose ``p(S | c)`` is closest to ``q`` (Euclidean)."""
    table = model.expression_model.expression_given_cluster_
    return int(np.argmin(((table - q) ** 2).sum(axis=1)))


def nearest_member(model: TrainedManifold, cluster: int, point: np.ndarray, target: int) -> int:
    """The training point of `cluster` nearest the embedded `point` (6,), among the cluster's
    points of the `target` expression where it has any (so the replacement carries it)."""
    members = np.flatnonzero(model.expression_model.labels_ == cluster)
    of_target = members[model.point_expression[members] == target]
    if len(of_target):
        members = of_target
    d = ((model.embedding.embedding_[members] - point) ** 2).sum(axis=1)
    return int(members[np.argmin(d)])


class DenseTransfers:
    """Dense transfers, each factorised once: training subjects onto the standard model, and
    the standard model back onto the probe subject (sigma = 0)."""

    def __init__(
        self, f: GemFile, standard_dense: np.ndarray, pinned: str, solver: str, probe_subject: str
    ) -> None:
        self.f, self.standard = f, standard_dense
        self.faces = generic_model().dense_faces
        self.pin, self.solver = pinned_vertices(pinned)[1], solver
        self.onto_standard: dict[str, DeformationTransfer] = {}
        self.back = self._fit(standard_dense, neutral_meshes(f, probe_subject)[1])

    def _fit(self, source: np.ndarray, target: np.ndarray) -> DeformationTransfer:
        transfer = DeformationTransfer(pinned=self.pin, solver=self.solver)
        return transfer.fit(source, target, self.faces)

    def deformation(self, video_id: str, frame: int) -> np.ndarray:
        """A training frame's local dense deformation, transferred onto the probe (Vd, 3)."""
        video = self.f.video(video_id)
        subject = video.subject
        if subject not in self.onto_standard:
            neutral = neutral_meshes(self.f, subject)[1]
            self.onto_standard[subject] = self._fit(neutral, self.standard)
        local = local_meshes(video, "dense", slice(frame, frame + 1))[0]
        return self.back.transfer(self.onto_standard[subject].transfer(local))


def edit_video(
    f: GemFile,
    video_id: str,
    model: TrainedManifold,
    mapping: ExpressionMap,
    params: EditParams | None = None,
) -> EditedVideo:
    """Edit `video_id` of the open database `f` with `mapping`."""
    params = params or EditParams()
    if not 0 <= params.blend < 1 or params.crossfade < 0:
        raise ValueError("blend must be in [0, 1) and crossfade at least 0")
    video = f.video(video_id)
    subject = video.subject
    local_coarse = local_meshes(video, "coarse")
    recognizer = ExpressionRecognizer(model)
    posterior = recognizer.predict_proba(local_coarse, neutral_meshes(f, subject)[0])
    embedded = np.array(recognizer.points_)
    T = len(posterior)
    fired = np.array([mapping.fires(p) for p in posterior])
    target = np.full((T, 6), np.nan)
    cluster = np.full(T, -1)
    point = np.full(T, -1)
    source_frame = np.full(T, -1)
    source_video = [""] * T
    input_dense = np.asarray(video["dense"][()])
    local_dense = local_meshes(video, "dense")
    rotation = np.asarray(video["pose/rotation"][()], np.float64)
    translation = np.asarray(video["pose/translation"][()], np.float64)
    transfers = None
    if fired.any():
        p = model.params
        transfers = DenseTransfers(f, model.standard_dense, p.pinned, p.solver, subject)
    displacement = np.zeros_like(local_dense)  # edited minus input, local frame
    weight = np.zeros(T)
    previous: np.ndarray | None = None
    run = 0  # fired frames so far in the current edit
    for t in range(T):
        if fired[t]:
            q = mapping(posterior[t])
            target[t] = q
            cluster[t] = nearest_cluster(model, q)
            point[t] = nearest_member(model, cluster[t], embedded[t], int(np.argmax(q)))
            train_video = model.videos[model.point_video[point[t]]]
            n = int(model.video_frames[model.point_video[point[t]]])
            source_frame[t] = min(int(round(model.point_frame[point[t]])), n - 1)
            source_video[t] = train_video
            edited = transfers.deformation(train_video, int(source_frame[t]))
            if previous is not None:  # blended with the previous output frame
                edited = params.blend * previous + (1 - params.blend) * edited
            displacement[t] = edited - local_dense[t]
            run += 1
            weight[t] = min(1.0, run / (params.crossfade + 1))
            previous = local_dense[t] + weight[t] * displacement[t]
        else:
            if run:  # an edit just ended: its last displacement fades out
                last, fade = displacement[t - 1], weight[t - 1]
                for k in range(1, params.crossfade + 1):
                    if t + k - 1 >= T or fired[t + k - 1]:
                        break
                    displacement[t + k - 1] = last
                    weight[t + k - 1] = fade * (1 - k / (params.crossfade + 1))
            run = 0
            previous = None
    changed = weight > 0
    dense = input_dense.copy()
    out_local = local_dense[changed] + weight[changed, None, None] * displacement[changed]
    posed = np.einsum("tij,tvj->tvi", rotation[changed], out_local) + translation[changed, None]
    dense[changed] = posed.astype(dense.dtype)
    return EditedVideo(
        video_id=video_id,
        dense=dense,
        fired=fired,
        changed=changed,
        posterior=posterior,
        target=target,
        cluster=cluster,
        source_video=source_video,
        source_frame=source_frame,
        source_point=point,
    )
