"""The realism figures of a `subjects` file (or a database), read video by video."""

from __future__ import annotations

import os

import numpy as np

from gem3d.dataset.reader import GemFile
from gem3d.dataset.schema import EXPRESSIONS

from . import realism

JAW_OPEN_STYLES = ("jaw_drop",)  # the reference's surprise is the jaw-open one


def _local(f: GemFile, video, key: str, frames: np.ndarray) -> np.ndarray:
    """Head-frame vertices (n, V, 3) of some frames (database: pose removed)."""
    X = video[key][frames.tolist()].astype(np.float64)
    if f.kind == "subjects":
        return X
    R, t = video["pose/rotation"][frames.tolist()], video["pose/translation"][frames.tolist()]
    return np.einsum("nji,nvj->nvi", R, X - t[:, None, :])  # R^T (X - t)


def _posed(f: GemFile, video, frames: np.ndarray) -> np.ndarray:
    X = video["coarse"][frames.tolist()].astype(np.float64)
    if f.kind != "subjects":
        return X
    R, t = video["pose/rotation"][frames.tolist()], video["pose/translation"][frames.tolist()]
    return np.einsum("nij,nvj->nvi", R, X) + t[:, None, :]


def realism_report(path: str | os.PathLike) -> realism.RealismReport:
    """Identity variation, apex displacement per expression, and LOSO 1-NN accuracies."""
    with GemFile(path, ("subjects", "database")) as f:
        faces = f["model/dense/faces"].read()
        areas = realism.vertex_areas(f["model/dense/vertices"].read().astype(np.float64), faces)
        neutral_dense = {
            s: n["neutral/dense"].read().astype(np.float64) for s, n in f.subjects.items()
        }
        neutral_coarse = {
            s: n["neutral/coarse"].read().astype(np.float64) for s, n in f.subjects.items()
        }
        rms: dict[str, list[float]] = {e: [] for e in EXPRESSIONS}
        peak: dict[str, list[float]] = {e: [] for e in EXPRESSIONS}
        raw, local, labels, groups = [], [], [], []
        subjects = sorted(f.subjects)
        for video in f.videos.values():
            a = video.attrs
            if a.get("kind") != "basic" or "labels" not in video or a.get("expression") is None:
                continue
            e, s = a["expression"], a["subject"]
            intensity = video["labels/intensity"][()]
            apex = np.flatnonzero(intensity >= intensity.max() - 1e-3)
            t = np.array([int(video["labels"].attrs["apex_frame"])])
            counted = (
                e != "surprise"
                or not a.get("style")
                or any(x in a["style"] for x in JAW_OPEN_STYLES)
            )
            if counted:
                d = _local(f, video, "dense", t)[0] - neutral_dense[s]
                rms[e].append(realism.weighted_rms(d, areas))
                peak[e].append(float(np.linalg.norm(d, axis=1).max()))
            local.append(_local(f, video, "coarse", apex) - neutral_coarse[s])
            raw.append(_posed(f, video, apex))
            labels += [e] * len(apex)
            groups += [subjects.index(s)] * len(apex)
        labels_a, groups_a = np.array(labels), np.array(groups)
        return realism.RealismReport(
            identity_rms=realism.identity_rms([neutral_dense[s] for s in subjects], areas),
            expression_rms={e: float(np.mean(v)) for e, v in rms.items() if v},
            expression_max={e: float(np.max(v)) for e, v in peak.items() if v},
            knn_raw=realism.nearest_neighbour_accuracy(np.concatenate(raw), labels_a, groups_a),
            knn_local=realism.nearest_neighbour_accuracy(np.concatenate(local), labels_a, groups_a),
            n_subjects=len(subjects),
            n_apex_frames=len(labels),
        )
