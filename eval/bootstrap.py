"""Confidence intervals of recognition metrics by resampling held-out subjects.

Videos of one subject are not independent (same face, same session), so the unit resampled is
the subject: every video of a drawn subject enters, twice if it is drawn twice. A metric is
either the name of a decomposable metric (`recognition_metrics.DECOMPOSABLE`: the fast path,
per-subject sums of per-video statistics weighted by how often each subject is drawn) or any
callable on a list of (truth, posterior) pairs (the generic path, called once per resample).
Both paths see the same draws for the same seed, so they agree exactly.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .recognition_metrics import (
    DECOMPOSABLE,
    DEFAULT_PARAMS,
    MetricParams,
    Pair,
    from_statistics,
    total_statistics,
    video_statistics,
)

Metric = str | Callable[[list[Pair]], float]


def _subjects(pairs: Sequence[Pair]) -> tuple[list[str], np.ndarray]:
    """(sorted subject ids, each video's index into them)."""
    if len(pairs) == 0:
        raise ValueError("no videos to resample")
    subjects = sorted({truth.subject for truth, _ in pairs})
    index = {s: i for i, s in enumerate(subjects)}
    return subjects, np.array([index[truth.subject] for truth, _ in pairs])


def _draws(n_subjects: int, n_resamples: int, seed: int) -> np.ndarray:
    """(n_resamples, n_subjects) subject indices drawn with replacement."""
    if n_resamples < 1:
        raise ValueError(f"n_resamples must be at least 1, got {n_resamples}")
    return np.random.default_rng(seed).integers(0, n_subjects, (n_resamples, n_subjects))


def _check_metric(metric: Metric) -> None:
    if isinstance(metric, str) and metric not in DECOMPOSABLE:
        raise ValueError(f"not a decomposable metric: {metric!r}; choose from {DECOMPOSABLE}")
    if not isinstance(metric, str) and not callable(metric):
        raise TypeError("metric must be a metric name or a callable on a list of pairs")


def _point(pairs: Sequence[Pair], metric: Metric, params: MetricParams) -> float:
    if isinstance(metric, str):
        return float(from_statistics(metric, total_statistics(pairs, params)[metric]))
    return float(metric(list(pairs)))


def _resampled(
    pairs: Sequence[Pair],
    subject_of: np.ndarray,
    draws: np.ndarray,
    metric: Metric,
    params: MetricParams,
) -> np.ndarray:
    """The metric (n_resamples,) on each resample of subjects (rows of `draws`)."""
    n_resamples, n_subjects = draws.shape
    if isinstance(metric, str):
        stats = np.stack([video_statistics(t, p, params)[metric] for t, p in pairs])
        per_subject = np.zeros((n_subjects, *stats.shape[1:]))
        np.add.at(per_subject, subject_of, stats)
        counts = np.zeros((n_resamples, n_subjects))
        np.add.at(counts, (np.arange(n_resamples)[:, None], draws), 1.0)
        return from_statistics(metric, np.tensordot(counts, per_subject, axes=1))
    by_subject: list[list[Pair]] = [[] for _ in range(n_subjects)]
    for pair, s in zip(pairs, subject_of, strict=True):
        by_subject[s].append(pair)
    return np.array([float(metric([pair for s in row for pair in by_subject[s]])) for row in draws])


def _percentiles(values: np.ndarray, confidence: float) -> tuple[float, float]:
    """The central `confidence` percentile interval of the finite values (NaN, NaN if none)."""
    finite = values[np.isfinite(values)]
    if len(finite) == 0:
        return np.nan, np.nan
    tail = (1.0 - confidence) / 2.0
    low, high = np.quantile(finite, [tail, 1.0 - tail])
    return float(low), float(high)


def _check_confidence(confidence: float) -> None:
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")


def bootstrap_interval(
    pairs: Sequence[Pair],
    metric: Metric,
    *,
    n_resamples: int = 1000,
    confidence: float = 0.95,
    seed: int = 0,
    params: MetricParams = DEFAULT_PARAMS,
) -> tuple[float, float, float]:
    """(point, low, high): the metric on all pairs and its percentile interval over subject
    resamples; resamples where the metric is NaN (nothing to score) are ignored. `params`
    applies to named metrics (bind it into a callable yourself)."""
    _check_metric(metric)
    _check_confidence(confidence)
    subjects, subject_of = _subjects(pairs)
    draws = _draws(len(subjects), n_resamples, seed)
    values = _resampled(pairs, subject_of, draws, metric, params)
    return (_point(pairs, metric, params), *_percentiles(values, confidence))


def _aligned(pairs_a: Sequence[Pair], pairs_b: Sequence[Pair]) -> list[Pair]:
    """`pairs_b` in the video order of `pairs_a`; ValueError unless both hold the same videos
    (each once) of the same subjects."""
    ids_a = [truth.video_id for truth, _ in pairs_a]
    ids_b = [truth.video_id for truth, _ in pairs_b]
    for name, ids in (("a", ids_a), ("b", ids_b)):
        if len(set(ids)) != len(ids):
            raise ValueError(f"pairs_{name} holds a video more than once")
    if set(ids_a) != set(ids_b):
        missing = sorted(set(ids_a) ^ set(ids_b))
        raise ValueError(f"the two methods cover different videos, e.g. {missing[:3]}")
    by_id = {truth.video_id: (truth, p) for truth, p in pairs_b}
    aligned = [by_id[vid] for vid in ids_a]
    for (truth_a, _), (truth_b, _) in zip(pairs_a, aligned, strict=True):
        if truth_a.subject != truth_b.subject:
            raise ValueError(f"{truth_a.video_id}: subjects differ between the methods")
    return aligned


def paired_bootstrap(
    pairs_a: Sequence[Pair],
    pairs_b: Sequence[Pair],
    metric: Metric,
    *,
    n_resamples: int = 1000,
    confidence: float = 0.95,
    seed: int = 0,
    params: MetricParams = DEFAULT_PARAMS,
) -> dict[str, float]:
    """Method a against method b on the same videos, each resample of subjects shared by both:
    "difference" metric(a) - metric(b), its percentile interval "low".."high", and a two-sided
    "p_value" 2 min(share of differences <= 0, share >= 0) clipped to 1 (NaN differences
    ignored)."""
    _check_metric(metric)
    _check_confidence(confidence)
    pairs_b = _aligned(pairs_a, pairs_b)
    subjects, subject_of = _subjects(pairs_a)
    draws = _draws(len(subjects), n_resamples, seed)
    differences = _resampled(pairs_a, subject_of, draws, metric, params) - _resampled(
        pairs_b, subject_of, draws, metric, params
    )
    low, high = _percentiles(differences, confidence)
    finite = differences[np.isfinite(differences)]
    if len(finite):
        p_value = min(1.0, 2.0 * min(np.mean(finite <= 0), np.mean(finite >= 0)))
    else:
        p_value = np.nan
    return {
        "difference": _point(pairs_a, metric, params) - _point(pairs_b, metric, params),
        "low": low,
        "high": high,
        "p_value": float(p_value),
    }
