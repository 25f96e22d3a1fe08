"""The subject bootstrap: intervals around the point, the fast and generic paths agreeing, and
paired comparisons that tell a better method from the same one."""

import time

import numpy as np
import pytest

from gem3d.dataset.schema import EXPRESSIONS
from gem3d.eval.bootstrap import bootstrap_interval, paired_bootstrap
from gem3d.eval.recognition_metrics import (
    VideoTruth,
    brier,
    frame_accuracy,
    macro_f1,
    negative_log_likelihood,
    sequence_accuracy_apex,
    switch_delay,
)

K = len(EXPRESSIONS)


def _truths(n_subjects: int, T: int = 30) -> list[VideoTruth]:
    """One basic video per expression per subject."""
    intensity = np.sin(np.pi * np.arange(T) / (T - 1))
    return [
        VideoTruth(
            video_id=f"S{s:03d}_{e}",
            subject=f"S{s:03d}",
            kind="basic",
            expression=e,
            intensity=intensity,
            apex_frame=int(intensity.argmax()),
            weights=None,
        )  # fmt: skip
        for s in range(n_subjects)
        for e in EXPRESSIONS
    ]


def _posteriors(truths: list[VideoTruth], skill: float, seed: int) -> list[np.ndarray]:
    """Noisy posteriors (noise seeded by `seed`) leaning toward the truth by `skill` plus a
    per-subject offset, the same for every method: some subjects are harder than others."""
    subject_rng, rng = np.random.default_rng(12345), np.random.default_rng(seed)
    offset = {t.subject: subject_rng.normal(0, 1.0) for t in truths}
    out = []
    for t in truths:
        logits = rng.normal(0, 1.0, (len(t.intensity), K))
        logits[:, EXPRESSIONS.index(t.expression)] += skill + offset[t.subject]
        p = np.exp(logits - logits.max(axis=1, keepdims=True))
        out.append(p / p.sum(axis=1, keepdims=True))
    return out


def _pairs(n_subjects: int, skill: float = 1.5, seed: int = 0, T: int = 30):
    truths = _truths(n_subjects, T)
    return list(zip(truths, _posteriors(truths, skill, seed), strict=True))


def test_the_interval_holds_the_point_and_narrows_with_more_subjects():
    widths = []
    for n_subjects in (8, 64):
        point, low, high = bootstrap_interval(_pairs(n_subjects), "frame_accuracy", seed=3)
        assert low < point < high
        assert point == pytest.approx(frame_accuracy(_pairs(n_subjects)))
        widths.append(high - low)
    assert widths[1] < 0.6 * widths[0]  # ~1/sqrt(8) in theory


@pytest.mark.parametrize(
    "key, function",
    [
        ("frame_accuracy", frame_accuracy),
        ("macro_f1", macro_f1),
        ("nll", negative_log_likelihood),
        ("brier", brier),
        ("sequence_accuracy_apex", sequence_accuracy_apex),
    ],
)
def test_the_fast_path_equals_the_generic_path(key, function):
    pairs = _pairs(6, skill=0.5)
    fast = bootstrap_interval(pairs, key, n_resamples=60, seed=7)
    generic = bootstrap_interval(pairs, function, n_resamples=60, seed=7)
    assert fast == pytest.approx(generic, rel=1e-12)
    assert fast[1] < fast[2]


def test_a_drawn_subject_brings_all_its_videos_as_often_as_it_is_drawn():
    pairs = _pairs(2)
    pairs = pairs[:1] + pairs[6:]  # S000 has one video, S001 six
    _, low, high = bootstrap_interval(pairs, len, n_resamples=200, confidence=0.99)
    assert (low, high) == (2, 12)  # S000 twice .. S001 twice; 7 in between


def test_resamples_with_nothing_to_score_are_ignored():
    pairs = _pairs(5)
    w = np.zeros((30, K))
    w[:, 0] = np.r_[np.linspace(0, 1, 10), np.linspace(1, 0, 20)]
    w[:, 1] = np.r_[np.zeros(10), np.linspace(0, 1, 15), np.linspace(1, 0, 5)]
    transition = VideoTruth("S000_t", "S000", "transition", None, w.max(axis=1), 9, w)
    posterior = np.eye(K)[w.argmax(axis=1)]
    pairs.append((transition, posterior))  # only S000 has a transition video
    point, low, high = bootstrap_interval(pairs, "switch_delay", n_resamples=200)
    assert point == switch_delay(pairs)[0] and np.isfinite([low, high]).all()
    assert np.isnan(bootstrap_interval(pairs[:-1], "switch_rate", n_resamples=10)[1])


def test_a_method_against_itself_differs_by_nothing():
    pairs = _pairs(10)
    for metric in ("frame_accuracy", macro_f1):
        result = paired_bootstrap(pairs, pairs[::-1], metric, n_resamples=100)
        assert result == {"difference": 0.0, "low": 0.0, "high": 0.0, "p_value": 1.0}


def test_a_clearly_better_method_has_an_interval_excluding_zero():
    truths = _truths(20)
    better = list(zip(truths, _posteriors(truths, 2.5, seed=1), strict=True))
    worse = list(zip(truths, _posteriors(truths, 1.5, seed=2), strict=True))
    result = paired_bootstrap(better, worse, "frame_accuracy")
    assert result["difference"] > 0 and 0 < result["low"] < result["difference"] < result["high"]
    assert result["p_value"] < 0.01
    flipped = paired_bootstrap(worse, better, "frame_accuracy")
    assert flipped["difference"] == pytest.approx(-result["difference"]) and flipped["high"] < 0


def test_mismatched_video_sets_are_refused():
    pairs = _pairs(3)
    with pytest.raises(ValueError, match="different videos"):
        paired_bootstrap(pairs, pairs[:-1], "frame_accuracy")
    moved = VideoTruth(**{**pairs[0][0].__dict__, "subject": "S999"})
    with pytest.raises(ValueError, match="subjects differ"):
        paired_bootstrap(pairs, [(moved, pairs[0][1]), *pairs[1:]], "frame_accuracy")
    with pytest.raises(ValueError, match="more than once"):
        paired_bootstrap(pairs + pairs[:1], pairs + pairs[:1], "frame_accuracy")
    with pytest.raises(ValueError, match="not a decomposable metric"):
        bootstrap_interval(pairs, "accuracy")


def test_the_fast_path_is_fast_at_full_size():
    pairs = _pairs(100, T=90)  # 600 videos of 90 frames
    start = time.perf_counter()
    point, low, high = bootstrap_interval(pairs, "macro_f1", n_resamples=1000)
    elapsed = time.perf_counter() - start
    assert low < point < high and elapsed < 10.0  # about a second; generous for a busy CPU
