"""Checking and rescoring a submission: metrics are never taken on trust.

A results file is checked against the database it names (schema, content id, the protocol
drawn again by name, every held-out video present with one posterior per frame) and scored
again from its posteriors. The truth comes from the database's labels, or, for a copy
published with its test labels withheld (`gem3d publish --withhold-labels`), from the answer
key the publication wrote beside it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gem3d.dataset.reader import GemFile

from .bootstrap import bootstrap_interval
from .editing import TRIGGER, edits_folder
from .editing_metrics import NoGroundTruth, score_edits, summary
from .protocols import ProtocolError, protocol
from .recognition_metrics import DEFAULT_PARAMS, MetricParams, Pair, VideoTruth, per_subject, score
from .results_file import STORED_TOLERANCE, Results
from .run import PredictionError, checked_posterior, held_out_videos

#: the metrics given with a confidence interval over subjects
INTERVAL_METRICS = ("frame_accuracy", "sequence_accuracy_apex", "sequence_accuracy_last_half")


class AnswerKeyError(ValueError):
    """An answer key that does not cover the videos it must (one line)."""


def read_key(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """The videos of an answer key (`gem3d publish --key`)."""
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)["videos"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise AnswerKeyError(f"{path}: not an answer key ({exc})") from None


def video_truth(
    f: GemFile, video_id: str, key: dict[str, dict[str, Any]] | None
) -> VideoTruth | None:
    """A video's ground truth: its labels in the database, or its entry in the key where the
    database withholds them; None for a transition or blend without per-frame expression
    weights (labels derived from a built database's fits say how intense a frame is, not
    which of the two expressions it shows), which is not scored."""
    video = f.video(video_id)
    a = video.attrs
    if a.get("labels_withheld"):
        if key is None or video_id not in key:
            raise AnswerKeyError(f"{video_id}: labels withheld and not in the answer key (--key)")
        entry = key[video_id]
        expression, intensity = entry.get("expression"), entry["intensity"]
        apex, weights = entry["apex_frame"], entry.get("expression_weights")
    else:
        expression, intensity = a.get("expression"), video["labels/intensity"][()]
        apex = video["labels"].attrs["apex_frame"]
        labels = video["labels"]
        weights = labels["expression_weights"][()] if "expression_weights" in labels else None
    if a.get("kind", "basic") != "basic" and weights is None:
        return None
    return VideoTruth(
        video_id=video_id,
        subject=video.subject,
        kind=a.get("kind", "basic"),
        expression=expression if a.get("kind", "basic") == "basic" else None,
        intensity=np.asarray(intensity, np.float64),
        apex_frame=int(apex),
        weights=None if weights is None else np.asarray(weights, np.float64),
    )


def problems(results: Results, f: GemFile) -> list[str]:
    """Why `results` is not a complete submission on the open database `f` (empty: it is)."""
    found = []
    if results.protocol.database_content_id != (f.content_id or ""):
        found.append(
            f"made on database {results.protocol.database_content_id}, not on this one "
            f"({f.content_id})"
        )
    try:
        drawn = protocol(f, results.protocol.name)
    except (ProtocolError, ValueError) as exc:
        return [*found, str(exc)]
    if drawn.folds != results.protocol.folds:
        found.append(f"its folds are not protocol {drawn.name}'s on this database")
    fold_of = drawn.test_subjects()
    expected = set(held_out_videos(f, list(fold_of)))
    missing, extra = sorted(expected - set(results.videos)), sorted(set(results.videos) - expected)
    if missing:
        found.append(f"{len(missing)} held-out videos missing (first {missing[0]})")
    if extra:
        found.append(f"{len(extra)} videos that are not held out (first {extra[0]})")
    for vid in sorted(expected & set(results.videos)):
        entry = results.videos[vid]
        subject = f.video(vid).subject
        if entry["subject"] != subject or entry["fold"] != fold_of[subject]:
            found.append(f"{vid}: subject or fold differs from the protocol's")
            continue
        try:
            posterior = results.posterior(vid)
        except (ValueError, TypeError):
            found.append(f"{vid}: posterior is not a table of numbers")
            continue
        try:
            checked_posterior(posterior, f.video(vid).n_frames, vid, STORED_TOLERANCE)
        except PredictionError as exc:
            found.append(str(exc))
    return found


def edit_problems(results: Results, path: str | os.PathLike, f: GemFile) -> list[str]:
    """Why the edits of a submission are incomplete (empty: every listed edit is there)."""
    if results.edits is None:
        return []
    folder = edits_folder(path)
    found = []
    for vid, fired in sorted(results.edits["fired"].items()):
        if vid not in results.videos:
            found.append(f"an edit of {vid}, which is not a held-out video")
        elif fired and not (folder / f"{vid}.h5").exists():
            found.append(f"the edit of {vid} is missing from {folder}")
    return found


def editing_scores(
    results: Results, path: str | os.PathLike, f: GemFile, subjects: str | os.PathLike | None = None
) -> dict | None:
    """The editing metrics of a submission that edits, where the database has the truth (or
    the `subjects` file it was built from gives it)."""
    if results.edits is None:
        return None
    try:
        scores = score_edits(results, Path(path), f, subjects)
    except NoGroundTruth:
        return None
    triggers = sum(
        1
        for vid in results.videos
        if f.video(vid).attrs.get("kind") == "basic" and f.video(vid).expression == TRIGGER
    )
    return summary(scores, triggers)


@dataclass
class Scores:
    """A submission scored again: overall, with intervals, and per subject."""

    overall: dict[str, float]
    intervals: dict[str, tuple[float, float]]
    subjects: dict[str, dict[str, float]]


def pairs_of(
    results: Results,
    f: GemFile,
    key: dict[str, dict[str, Any]] | None = None,
    cache: dict[str, VideoTruth] | None = None,
) -> list[Pair]:
    """(truth, posterior) of every scored video of a checked submission; the truths read
    once into `cache` where one is given (several submissions on one database)."""
    cache = {} if cache is None else cache
    pairs = []
    for vid in sorted(results.videos):
        if vid not in cache:
            cache[vid] = video_truth(f, vid, key)
        if cache[vid] is not None:
            pairs.append((cache[vid], _renormalised(results.posterior(vid))))
    return pairs


def _renormalised(posterior: np.ndarray) -> np.ndarray:
    """A stored posterior's rows summing to 1 again (they were rounded)."""
    return posterior / posterior.sum(axis=1, keepdims=True)


def rescore(
    pairs: list[Pair], params: MetricParams = DEFAULT_PARAMS, *, n_resamples: int = 1000
) -> Scores:
    """Every metric from the posteriors, with 95% bootstrap intervals over subjects."""
    intervals = {}
    for metric in INTERVAL_METRICS:
        _, low, high = bootstrap_interval(pairs, metric, n_resamples=n_resamples, params=params)
        intervals[metric] = (low, high)
    return Scores(score(pairs, params), intervals, per_subject(pairs, params))
