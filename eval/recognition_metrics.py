"""Recognition metrics: how well per-frame expression posteriors follow a held-out video's truth.

A recogniser gives every held-out video a posterior (T, 6) over EXPRESSIONS; a metric takes a
list of (truth, posterior) pairs and pools over them (frames over all videos, not a mean of
per-video scores). Every metric here except macro-F1 is a ratio of sums of per-video
statistics (`video_statistics`), and macro-F1 is a function of the summed confusion matrix, so
the subject bootstrap (`gem3d.eval.bootstrap`) can resample by weighting per-video sums.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from sklearn.metrics import f1_score

from gem3d.dataset.schema import EXPRESSIONS

N_CLASSES = len(EXPRESSIONS)
KINDS = ("basic", "transition", "blend")
ROW_SUM_TOLERANCE = 1e-6
PROBABILITY_FLOOR = 1e-12  # -log of a zero posterior would be infinite
# metrics that are num / den of per-video sums (statistic (2,)), and macro-F1 (confusion (6, 6))
RATIO_METRICS = (
    "frame_accuracy",
    "sequence_accuracy_apex",
    "sequence_accuracy_last_half",
    "nll",
    "brier",
    "detection_delay",
    "detection_rate",
    "switch_delay",
    "switch_rate",
)
DECOMPOSABLE = (*RATIO_METRICS, "macro_f1")


@dataclass(frozen=True)
class VideoTruth:
    """A held-out video's ground truth: `expression` for basic videos, `weights` (T, 6) the
    per-frame intensity of each expression for transition and blend videos."""

    video_id: str
    subject: str
    kind: str
    expression: str | None
    intensity: np.ndarray
    apex_frame: int
    weights: np.ndarray | None = None


@dataclass(frozen=True)
class MetricParams:
    """Which frames count: scored frames have truth intensity (or max weight) at least
    `intensity_threshold`; onset is the first frame at `onset_threshold`; a posterior of the
    true expression at `follow_threshold` counts as detected / followed."""

    intensity_threshold: float = 0.3
    onset_threshold: float = 0.1
    follow_threshold: float = 0.5


DEFAULT_PARAMS = MetricParams()
Pair = tuple[VideoTruth, np.ndarray]


def check_pair(truth: VideoTruth, posterior: np.ndarray) -> np.ndarray:
    """The posterior as float64 (T, 6), after checking it and the truth agree; ValueError
    naming the video otherwise."""
    vid = truth.video_id
    intensity = np.asarray(truth.intensity)
    if intensity.ndim != 1:
        raise ValueError(f"{vid}: intensity must be (T,), got shape {intensity.shape}")
    T = len(intensity)
    p = np.asarray(posterior, dtype=np.float64)
    if p.shape != (T, N_CLASSES):
        raise ValueError(f"{vid}: posterior must be ({T}, {N_CLASSES}), got shape {p.shape}")
    if not np.isfinite(p).all():
        raise ValueError(f"{vid}: posterior has non-finite values")
    worst = np.abs(p.sum(axis=1) - 1.0).max(initial=0.0)
    if worst > ROW_SUM_TOLERANCE:
        raise ValueError(f"{vid}: posterior rows must sum to 1 (off by up to {worst:.3g})")
    if truth.kind not in KINDS:
        raise ValueError(f"{vid}: kind must be one of {KINDS}, got {truth.kind!r}")
    if truth.kind == "basic" and truth.expression not in EXPRESSIONS:
        raise ValueError(f"{vid}: a basic video needs an expression of {EXPRESSIONS}")
    if truth.weights is not None and np.shape(truth.weights) != (T, N_CLASSES):
        raise ValueError(f"{vid}: weights must be ({T}, {N_CLASSES})")
    if truth.kind != "basic" and truth.weights is None:
        raise ValueError(f"{vid}: a {truth.kind} video needs weights")
    if not 0 <= truth.apex_frame < T:
        raise ValueError(f"{vid}: apex_frame {truth.apex_frame} outside 0..{T - 1}")
    return p


def frame_labels(truth: VideoTruth, params: MetricParams = DEFAULT_PARAMS) -> np.ndarray:
    """The true expression index per frame (T,), -1 where the frame is not scored (too close
    to neutral): basic videos use their expression and intensity, others argmax of weights."""
    if truth.kind == "basic":
        code = EXPRESSIONS.index(truth.expression)
        high = np.asarray(truth.intensity) >= params.intensity_threshold
        return np.where(high, code, -1)
    if truth.weights is None:
        raise ValueError(f"{truth.video_id}: a {truth.kind} video needs weights")
    w = np.asarray(truth.weights, dtype=np.float64)
    return np.where(w.max(axis=1) >= params.intensity_threshold, w.argmax(axis=1), -1)


def _onset_delay(truth: VideoTruth, p: np.ndarray, params: MetricParams) -> tuple[bool, float]:
    """(eligible, delay): a basic video reaching the onset threshold is eligible; delay is the
    frames from onset to the true expression's posterior reaching follow (NaN if never)."""
    if truth.kind != "basic":
        return False, np.nan
    onset = np.flatnonzero(np.asarray(truth.intensity) >= params.onset_threshold)
    if len(onset) == 0:
        return False, np.nan
    return True, _frames_until(p[:, EXPRESSIONS.index(truth.expression)], onset[0], params)


def _frames_until(track: np.ndarray, start: int, params: MetricParams) -> float:
    """Frames from `start` to the first frame at or after it where `track` >= follow."""
    hits = np.flatnonzero(track[start:] >= params.follow_threshold)
    return float(hits[0]) if len(hits) else np.nan


def switch_frame(truth: VideoTruth, params: MetricParams = DEFAULT_PARAMS) -> tuple[int, int, int]:
    """(A, B, change) of a transition video, change -1 if there is none: A has the largest
    weight over the first half of the high-intensity frames (max weight >= threshold), B is the
    other expression with the largest peak weight, change the first frame after A's peak where
    B's weight exceeds A's."""
    w = np.asarray(truth.weights, dtype=np.float64)
    high = np.flatnonzero(w.max(axis=1) >= params.intensity_threshold)
    if len(high) == 0:
        return -1, -1, -1
    a = int(w[high[: max(1, len(high) // 2)]].max(axis=0).argmax())
    peaks = w.max(axis=0)
    peaks[a] = -np.inf
    b = int(peaks.argmax())
    after = np.arange(len(w)) > int(w[:, a].argmax())
    change = np.flatnonzero(after & (w[:, b] > w[:, a]))
    return a, b, int(change[0]) if len(change) else -1


def _switch_delay(truth: VideoTruth, p: np.ndarray, params: MetricParams) -> tuple[bool, float]:
    """(eligible, delay): a transition video with a change is eligible; delay is the frames
    from the change to B's posterior reaching follow (NaN if never)."""
    if truth.kind != "transition":
        return False, np.nan
    _, b, change = switch_frame(truth, params)
    if change < 0:
        return False, np.nan
    return True, _frames_until(p[:, b], change, params)


def _frame_nll(labels: np.ndarray, p: np.ndarray) -> np.ndarray:
    """-log p_true per scored frame (labels >= 0 only)."""
    return -np.log(np.maximum(p[np.arange(len(labels)), labels], PROBABILITY_FLOOR))


def _frame_brier(labels: np.ndarray, p: np.ndarray) -> np.ndarray:
    """sum_k (p_k - onehot_k)^2 per scored frame."""
    return ((p - np.eye(N_CLASSES)[labels]) ** 2).sum(axis=1)


def _confusion(labels: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    """(6, 6) int counts, rows truth, columns prediction."""
    flat = np.bincount(labels * N_CLASSES + predicted, minlength=N_CLASSES**2)
    return flat.reshape(N_CLASSES, N_CLASSES)


def video_statistics(
    truth: VideoTruth, posterior: np.ndarray, params: MetricParams = DEFAULT_PARAMS
) -> dict[str, np.ndarray]:
    """One video's sufficient statistics: for each of RATIO_METRICS (numerator, denominator),
    for "macro_f1" its (6, 6) frame confusion; summed over videos, `from_statistics` turns
    them into the pooled metric."""
    p = check_pair(truth, posterior)
    labels = frame_labels(truth, params)
    scored = labels >= 0
    y, ps = labels[scored], p[scored]
    n = float(len(y))
    stats = {
        "frame_accuracy": [float((ps.argmax(axis=1) == y).sum()), n],
        "nll": [float(_frame_nll(y, ps).sum()), n],
        "brier": [float(_frame_brier(y, ps).sum()), n],
        "sequence_accuracy_apex": [0.0, 0.0],
        "sequence_accuracy_last_half": [0.0, 0.0],
    }
    if truth.kind == "basic":
        code = EXPRESSIONS.index(truth.expression)
        last_half = p[len(p) // 2 :].mean(axis=0)
        stats["sequence_accuracy_apex"] = [float(p[truth.apex_frame].argmax() == code), 1.0]
        stats["sequence_accuracy_last_half"] = [float(last_half.argmax() == code), 1.0]
    for name, (eligible, delay) in (
        ("detection", _onset_delay(truth, p, params)),
        ("switch", _switch_delay(truth, p, params)),
    ):
        hit = eligible and np.isfinite(delay)
        stats[f"{name}_delay"] = [delay if hit else 0.0, float(hit)]
        stats[f"{name}_rate"] = [float(hit), float(eligible)]
    out = {key: np.asarray(value, dtype=np.float64) for key, value in stats.items()}
    out["macro_f1"] = _confusion(y, ps.argmax(axis=1)).astype(np.float64)
    return out


def total_statistics(
    pairs: Sequence[Pair], params: MetricParams = DEFAULT_PARAMS
) -> dict[str, np.ndarray]:
    """The per-video statistics of `video_statistics`, summed over all pairs."""
    totals = {key: np.zeros(2) for key in RATIO_METRICS}
    totals["macro_f1"] = np.zeros((N_CLASSES, N_CLASSES))
    for truth, posterior in pairs:
        for key, value in video_statistics(truth, posterior, params).items():
            totals[key] += value
    return totals


def from_statistics(key: str, totals: np.ndarray) -> np.ndarray:
    """The metric `key` from summed statistics, vectorised over leading axes: num / den (NaN
    where den is 0) for RATIO_METRICS, macro-F1 of a confusion (..., 6, 6) (NaN if empty)."""
    totals = np.asarray(totals, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        if key == "macro_f1":
            tp = np.diagonal(totals, axis1=-2, axis2=-1)
            # per class 2tp / (2tp + fp + fn), 0 when undefined: sklearn's zero_division=0
            denominator = totals.sum(axis=-1) + totals.sum(axis=-2)
            f1 = np.where(denominator > 0, 2 * tp / denominator, 0.0).mean(axis=-1)
            return np.where(totals.sum(axis=(-2, -1)) > 0, f1, np.nan)
        if key not in RATIO_METRICS:
            raise ValueError(f"not a decomposable metric: {key!r}; choose from {DECOMPOSABLE}")
        num, den = totals[..., 0], totals[..., 1]
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)


def _ratio(key: str, pairs: Sequence[Pair], params: MetricParams) -> float:
    return float(from_statistics(key, total_statistics(pairs, params)[key]))


def _pooled_frames(pairs: Sequence[Pair], params: MetricParams) -> tuple[np.ndarray, np.ndarray]:
    """(true labels, predicted labels) of the scored frames of all pairs."""
    truth_parts, predicted_parts = [np.zeros(0, int)], [np.zeros(0, int)]
    for truth, posterior in pairs:
        p = check_pair(truth, posterior)
        labels = frame_labels(truth, params)
        scored = labels >= 0
        truth_parts.append(labels[scored])
        predicted_parts.append(p[scored].argmax(axis=1))
    return np.concatenate(truth_parts), np.concatenate(predicted_parts)


def frame_accuracy(pairs: Sequence[Pair], params: MetricParams = DEFAULT_PARAMS) -> float:
    """Share of scored frames whose posterior argmax is the true expression (NaN if none)."""
    return _ratio("frame_accuracy", pairs, params)


def macro_f1(pairs: Sequence[Pair], params: MetricParams = DEFAULT_PARAMS) -> float:
    """Macro-F1 over the 6 classes of the pooled scored frames (NaN if none); a class absent
    from both truth and prediction scores 0 (sklearn's zero_division=0)."""
    y, predicted = _pooled_frames(pairs, params)
    if len(y) == 0:
        return np.nan
    labels = list(range(N_CLASSES))
    return float(f1_score(y, predicted, average="macro", labels=labels, zero_division=0))


def confusion(pairs: Sequence[Pair], params: MetricParams = DEFAULT_PARAMS) -> np.ndarray:
    """(6, 6) int frame counts of the scored frames, rows truth, columns prediction."""
    return _confusion(*_pooled_frames(pairs, params))


def sequence_accuracy_apex(pairs: Sequence[Pair], params: MetricParams = DEFAULT_PARAMS) -> float:
    """Share of basic videos whose posterior argmax at the apex frame is their expression."""
    return _ratio("sequence_accuracy_apex", pairs, params)


def sequence_accuracy_last_half(
    pairs: Sequence[Pair], params: MetricParams = DEFAULT_PARAMS
) -> float:
    """Share of basic videos whose mean posterior over frames t >= T // 2 peaks at their
    expression."""
    return _ratio("sequence_accuracy_last_half", pairs, params)


def negative_log_likelihood(pairs: Sequence[Pair], params: MetricParams = DEFAULT_PARAMS) -> float:
    """Mean over scored frames of -log max(p_true, 1e-12)."""
    return _ratio("nll", pairs, params)


def brier(pairs: Sequence[Pair], params: MetricParams = DEFAULT_PARAMS) -> float:
    """Mean over scored frames of sum_k (p_k - onehot_k)^2 (0 perfect, 2 confidently wrong)."""
    return _ratio("brier", pairs, params)


def detection_delay(
    pairs: Sequence[Pair], params: MetricParams = DEFAULT_PARAMS
) -> tuple[float, float]:
    """(mean delay in frames over detected videos, share detected) of the basic videos that
    reach the onset threshold: delay from onset to the true posterior reaching follow."""
    totals = total_statistics(pairs, params)
    return (
        float(from_statistics("detection_delay", totals["detection_delay"])),
        float(from_statistics("detection_rate", totals["detection_rate"])),
    )


def switch_delay(
    pairs: Sequence[Pair], params: MetricParams = DEFAULT_PARAMS
) -> tuple[float, float]:
    """(mean delay in frames over followed videos, share followed) of the transition videos
    with a change (`switch_frame`): delay from the change to B's posterior reaching follow;
    (NaN, NaN) when there are none."""
    totals = total_statistics(pairs, params)
    return (
        float(from_statistics("switch_delay", totals["switch_delay"])),
        float(from_statistics("switch_rate", totals["switch_rate"])),
    )


def score(pairs: Sequence[Pair], params: MetricParams = DEFAULT_PARAMS) -> dict[str, float]:
    """Every scalar metric, keyed by name (RATIO_METRICS and "macro_f1"), with "n_videos" and
    "n_frames" (scored frames); NaN where a metric has nothing to score."""
    totals = total_statistics(pairs, params)
    out = {key: float(from_statistics(key, totals[key])) for key in RATIO_METRICS}
    out["macro_f1"] = macro_f1(pairs, params)
    out["n_videos"] = float(len(pairs))
    out["n_frames"] = float(totals["frame_accuracy"][1])
    return out


def per_subject(
    pairs: Sequence[Pair], params: MetricParams = DEFAULT_PARAMS
) -> dict[str, dict[str, float]]:
    """`score` of each subject's videos, keyed by subject id (sorted)."""
    by_subject: dict[str, list[Pair]] = {}
    for pair in pairs:
        by_subject.setdefault(pair[0].subject, []).append(pair)
    return {subject: score(by_subject[subject], params) for subject in sorted(by_subject)}
