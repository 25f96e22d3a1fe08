"""Scoring edits against the simulator's truth (the evaluation's editing metrics).

The headline is the ground-truth error: the mean per-vertex distance (mm) between an edited
dense mesh and the simulator's mesh of the same subject performing the target expression at
the input frame's ground-truth intensity and head pose, in whichever of the expression's
styles is closest, one style per fired segment (a run of consecutive fired frames). The
subject is drawn again from the generator's plan the database records (`synthetic_plan`,
written by `--direct` databases) or, for a database built from captures, that of the
subjects file it was made from (`--subjects FILE`, checked against the database's
`source_ids`); the pose and intensity are the input frame's ground truth, copied along by
the build. The target mesh holds the expression alone (no blinks or involuntary motion). It
is compared on the same frames against two baselines: the input unedited ("no edit"), and a
random training apex of the target expression transferred onto the subject and posed as the
input ("random apex"). Secondary: the target-hit rate (the share of fired frames an
independent classifier, PCA + logistic regression trained on the fold's training subjects,
reads as the target), temporal smoothness (mean vertex acceleration over the changed frames,
edited and input), identity preservation (how far the rigid vertices move from the input)
and whether every frame outside the edit and its fade is the input, bit for bit.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gem3d.dataset.reader import GemFile
from gem3d.dataset.schema import EXPRESSIONS
from gem3d.tools.edit.editor import DenseTransfers
from gem3d.tools.face.topology import generic_model
from gem3d.tools.manifold.local_deformation import neutral_meshes
from gem3d.tools.manifold.standard_model import StandardModel
from gem3d.tools.manifold.training import TrainingParams, training_videos
from gem3d.tools.synth import population
from gem3d.tools.synth.expressions import STYLES

from .baselines import PcaLinear
from .editing import TARGET, TRIGGER, edits_folder
from .results_file import Results

RANDOM_APEX_SEED = 0


class NoGroundTruth(ValueError):
    """The database cannot give an edit's truth (not written straight from a plan)."""


def segments(mask: np.ndarray) -> list[slice]:
    """The runs of consecutive True frames."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [slice(a, b) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def target_meshes(
    subject: population.Subject, expression: str, intensity: np.ndarray,
    rotation: np.ndarray, translation: np.ndarray,
) -> dict[str, np.ndarray]:  # fmt: skip
    """The subject performing `expression` at each intensity (n,) and pose, per style:
    camera-frame dense meshes (n, Vd, 3)."""
    out = {}
    for style in STYLES[expression]:
        right, left = subject.performance.apex(expression, style)
        local = np.stack(
            [subject.neutral + subject.units.displacement(w * right, w * left) for w in intensity]
        )
        out[style] = np.einsum("tij,tvj->tvi", rotation, local) + translation[:, None]
    return out


def mean_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Mean per-vertex distance per frame (n,) between meshes (n, V, 3)."""
    return np.linalg.norm(a - b, axis=2).mean(axis=1)


def closest_style(errors: dict[str, np.ndarray], frames: list[slice]) -> tuple[np.ndarray, list]:
    """Per-frame error (n,) taking, for each segment, the style with the least mean error."""
    total = np.empty(len(next(iter(errors.values()))))
    chosen = []
    for seg in frames:
        style = min(errors, key=lambda s: errors[s][seg].mean())
        total[seg] = errors[style][seg]
        chosen.append(style)
    return total, chosen


def acceleration(meshes: np.ndarray) -> float:
    """Mean vertex acceleration (mm / frame^2) over a run of meshes (n, V, 3)."""
    if len(meshes) < 3:
        return float("nan")
    return float(np.linalg.norm(np.diff(meshes, 2, axis=0), axis=2).mean())


@dataclass
class EditScore:
    """One edited video's scores (over its fired frames)."""

    video: str
    fired: int
    error: float  # mm, the edit against the truth
    error_no_edit: float
    error_random_apex: float
    styles: list[str]
    hit_rate: float
    acceleration: float
    acceleration_input: float
    rigid_motion: float  # mm, rigid vertices moved from the input
    outside_identical: bool
    random_apex_video: str = ""


class WrongSubjectsFile(ValueError):
    """A subjects file that is not the one the database was made from."""


def plan_of(f: GemFile, subjects: str | os.PathLike | None = None) -> population.Plan:
    """The generator's plan a database was made from: the plan a `--direct` database records,
    or that of the subjects file it was built from (`subjects`; checked against the content
    ids the database names as its sources)."""
    if subjects is None:
        text = f.attrs.get("synthetic_plan")
        if not text:
            raise NoGroundTruth(
                f"{f.path}: no generator plan recorded (not a --direct database; give the "
                "subjects file it was built from with --subjects)"
            )
        return population.Plan.from_json(text)
    with GemFile(subjects, ("subjects",)) as s:
        cid, text = s.content_id, s.attrs.get("synthetic_plan")
    if not text:
        raise WrongSubjectsFile(f"{subjects}: no generator plan recorded (not a synthetic one)")
    sources = list(f.attrs.get("source_ids", []))
    if cid not in sources:
        raise WrongSubjectsFile(
            f"{subjects}: not the subjects file {f.path} was made from (its content id "
            f"{str(cid)[:19]} is not among the database's source_ids)"
        )
    return population.Plan.from_json(text)


def score_edit(
    f: GemFile, edit_path: Path, plan: population.Plan, train: list[str], classifier: Any,
    standard: np.ndarray,
) -> EditScore:  # fmt: skip
    """Score the edit file of one held-out video against the truth."""
    with GemFile(edit_path, ("edit",)) as e:
        vid = e["edit"].attrs["video"]
        dense, fired = e["edit/dense"].read().astype(np.float64), e["edit/fired"].read()
        changed = e["edit/changed"].read()
    video = f.video(vid)
    if "ground_truth" not in video:
        raise NoGroundTruth(f"{f.path}: {vid} carries no ground truth")
    truth = video["ground_truth"]
    idx = np.flatnonzero(fired)
    intensity = np.asarray(truth["intensity"][()], np.float64)[idx]
    R_true = np.asarray(truth["rotation"][()], np.float64)[idx]
    t_true = np.asarray(truth["translation"][()], np.float64)[idx]
    subject = population.subject(plan, video.subject)
    targets = target_meshes(subject, TARGET, intensity, R_true, t_true)
    # each fired segment as a slice of the fired frames
    local_runs = [slice(int(np.searchsorted(idx, r.start)), int(np.searchsorted(idx, r.stop)))
                  for r in segments(fired)]  # fmt: skip
    inputs = np.asarray(video["dense"][()], np.float64)
    errors = {s: mean_distance(dense[idx], m) for s, m in targets.items()}
    error, styles = closest_style(errors, local_runs)
    no_edit, _ = closest_style({s: mean_distance(inputs[idx], m) for s, m in targets.items()},
                               local_runs)  # fmt: skip
    pasted, source = random_apex(f, vid, train, TARGET, idx, standard)
    apex_error, _ = closest_style({s: mean_distance(pasted, m) for s, m in targets.items()},
                                  local_runs)  # fmt: skip
    R = np.asarray(video["pose/rotation"][()], np.float64)[idx]
    t = np.asarray(video["pose/translation"][()], np.float64)[idx]
    model = generic_model()
    local = np.einsum("tvj,tji->tvi", dense[idx][:, model.coarse_to_dense] - t[:, None], R)
    features = (local - neutral_meshes(f, video.subject)[0]).reshape(len(idx), -1)
    read = classifier.predict_features(features.astype(np.float32)).argmax(axis=1)
    moved = np.flatnonzero(changed)
    span = slice(max(moved[0] - 1, 0), moved[-1] + 2)  # the changed frames and one either side
    rigid = model.dense_rigid
    return EditScore(
        video=vid,
        fired=len(idx),
        error=float(error.mean()),
        error_no_edit=float(no_edit.mean()),
        error_random_apex=float(apex_error.mean()),
        styles=styles,
        hit_rate=float(np.mean(read == EXPRESSIONS.index(TARGET))),
        acceleration=acceleration(dense[span]),
        acceleration_input=acceleration(inputs[span]),
        rigid_motion=float(mean_distance(dense[idx][:, rigid], inputs[idx][:, rigid]).mean()),
        outside_identical=bool(np.array_equal(dense[~changed], inputs[~changed])),
        random_apex_video=source,
    )


def standard_dense(f: GemFile, train: Sequence[str]) -> np.ndarray:
    """The training subjects' standard dense model."""
    neutrals = [neutral_meshes(f, s) for s in sorted(train)]
    model = StandardModel().fit(np.stack([n[0] for n in neutrals]),
                                np.stack([n[1] for n in neutrals]))  # fmt: skip
    return model.dense_


def random_apex(
    f: GemFile, video_id: str, train: list[str], expression: str, frames: np.ndarray,
    standard: np.ndarray,
) -> tuple[np.ndarray, str]:  # fmt: skip
    """A random training apex of `expression`, transferred onto the video's subject (through
    the training subjects' standard model) and posed as the input at `frames`."""
    candidates = [v for v in training_videos(f, train) if f.video(v).expression == expression]
    rng = np.random.default_rng([RANDOM_APEX_SEED, *map(ord, video_id)])
    source = candidates[int(rng.integers(len(candidates)))]
    params = TrainingParams()
    transfers = DenseTransfers(f, standard, params.pinned, params.solver,
                               f.video(video_id).subject)  # fmt: skip
    apex = int(f.video(source)["labels"].attrs["apex_frame"])
    local = transfers.deformation(source, apex)
    video = f.video(video_id)
    R = np.asarray(video["pose/rotation"][()], np.float64)[frames]
    t = np.asarray(video["pose/translation"][()], np.float64)[frames]
    return np.einsum("tij,vj->tvi", R, local) + t[:, None], source


def score_edits(
    results: Results, results_path: Path, f: GemFile, subjects: str | os.PathLike | None = None
) -> list[EditScore]:
    """Every edit of a submission made on a held-out trigger-expression video, scored against
    the truth regenerated from the database's plan (or the `subjects` file's)."""
    if results.edits is None:
        return []
    plan = plan_of(f, subjects)
    folder = edits_folder(results_path)
    folds = results.protocol.folds
    scored = [
        vid
        for vid, n in results.edits["fired"].items()
        if n and f.video(vid).attrs.get("kind") == "basic" and f.video(vid).expression == TRIGGER
    ]
    scores = []
    for fold, (train, _) in folds.items():
        videos = sorted(v for v in scored if results.videos[v]["fold"] == fold)
        if not videos:
            continue
        classifier = PcaLinear(alpha=1.0).fit(f, train)  # independent of the method under test
        standard = standard_dense(f, train)
        scores += [score_edit(f, folder / f"{v}.h5", plan, train, classifier, standard)
                   for v in videos]  # fmt: skip
    return sorted(scores, key=lambda s: s.video)


def summary(scores: list[EditScore], n_trigger_videos: int) -> dict[str, float]:
    """Frame-weighted means over every fired frame of the scored edits."""
    w = np.array([s.fired for s in scores], np.float64)

    def mean(attr: str) -> float:
        values = np.array([getattr(s, attr) for s in scores], np.float64)
        ok = np.isfinite(values)
        return float(np.average(values[ok], weights=w[ok])) if ok.any() else float("nan")

    return {
        "edited_videos": len(scores),
        "trigger_videos": n_trigger_videos,
        "fired_frames": int(w.sum()),
        "error_mm": mean("error"),
        "error_no_edit_mm": mean("error_no_edit"),
        "error_random_apex_mm": mean("error_random_apex"),
        "hit_rate": mean("hit_rate"),
        "acceleration": mean("acceleration"),
        "acceleration_input": mean("acceleration_input"),
        "rigid_motion_mm": mean("rigid_motion"),
        "outside_identical": float(all(s.outside_identical for s in scores)) if scores else 1.0,
    }
