"""Recognition metrics on hand-built videos whose scores can be worked out by hand."""

import math

import numpy as np
import pytest
from sklearn.metrics import f1_score

from gem3d.dataset.schema import EXPRESSIONS
from gem3d.eval.recognition_metrics import (
    DECOMPOSABLE,
    MetricParams,
    VideoTruth,
    brier,
    confusion,
    detection_delay,
    frame_accuracy,
    frame_labels,
    from_statistics,
    macro_f1,
    negative_log_likelihood,
    per_subject,
    score,
    sequence_accuracy_apex,
    sequence_accuracy_last_half,
    switch_delay,
    switch_frame,
    total_statistics,
)

K = len(EXPRESSIONS)


def _basic(expression: str, intensity, vid: str = "v", subject: str = "S1") -> VideoTruth:
    intensity = np.asarray(intensity, dtype=float)
    return VideoTruth(
        video_id=vid, subject=subject, kind="basic", expression=expression,
        intensity=intensity, apex_frame=int(intensity.argmax()), weights=None,
    )  # fmt: skip


def _bump(T: int = 20) -> np.ndarray:
    """Neutral -> apex -> neutral."""
    return np.sin(np.pi * np.arange(T) / (T - 1))


def _onehot(codes) -> np.ndarray:
    return np.eye(K)[np.asarray(codes)]


def _predicting(codes) -> np.ndarray:
    """A posterior whose argmax per frame is `codes` (0.5 there, the rest spread)."""
    p = np.full((len(codes), K), 0.1)
    p[np.arange(len(codes)), codes] = 0.5
    return p


def _transition(vid: str = "t", subject: str = "S1") -> VideoTruth:
    """Anger (index 0) from frame 5, cross-fading to happiness (4) over frames 15..24: B's
    weight first exceeds A's at frame 20."""
    T = 30
    w = np.zeros((T, K))
    w[:5, 0] = np.arange(5) / 5
    w[5:15, 0] = 1.0
    fade = (np.arange(15, 25) - 14) / 10
    w[15:25, 0], w[15:25, 4] = 1 - fade, fade
    w[25:, 4] = 1 - (np.arange(25, 30) - 24) / 5
    return VideoTruth(
        video_id=vid, subject=subject, kind="transition", expression=None,
        intensity=w.max(axis=1), apex_frame=10, weights=w,
    )  # fmt: skip


def test_a_perfect_posterior_scores_perfectly():
    pairs = [(_basic(e, _bump(), vid=e), _onehot([i] * 20)) for i, e in enumerate(EXPRESSIONS)]
    s = score(pairs)
    assert s["frame_accuracy"] == 1.0 and s["macro_f1"] == 1.0
    assert s["nll"] == pytest.approx(0.0, abs=1e-12) and s["brier"] == 0.0
    assert s["sequence_accuracy_apex"] == 1.0 and s["sequence_accuracy_last_half"] == 1.0
    assert s["detection_delay"] == 0.0 and s["detection_rate"] == 1.0
    assert s["n_videos"] == 6 and s["n_frames"] == 6 * (_bump() >= 0.3).sum()
    assert np.array_equal(confusion(pairs), np.diag([s["n_frames"] / 6] * 6))


def test_a_uniform_posterior_has_nll_log6_and_brier_five_sixths():
    pairs = [(_basic(e, _bump(), vid=e), np.full((20, K), 1 / K)) for e in EXPRESSIONS]
    assert negative_log_likelihood(pairs) == pytest.approx(math.log(6))
    assert brier(pairs) == pytest.approx(5 / 6)


def test_a_zero_posterior_is_floored_not_infinite():
    pairs = [(_basic("fear", [0.0, 1.0, 0.0]), _onehot([0, 0, 0]))]
    assert negative_log_likelihood(pairs) == pytest.approx(-math.log(1e-12))
    assert brier(pairs) == pytest.approx(2.0)


def test_a_known_confusion_and_its_scores():
    intensity = [0.0, 0.5, 0.5, 0.5, 0.5, 0.1]  # frames 1..4 scored
    anger = (_basic("anger", intensity, vid="a"), _predicting([3, 0, 0, 1, 2, 5]))
    disgust = (_basic("disgust", intensity, vid="d"), _predicting([3, 1, 1, 1, 2, 5]))
    pairs = [anger, disgust]
    expected = np.zeros((K, K), int)
    expected[0, :3] = [2, 1, 1]
    expected[1, 1:3] = [3, 1]
    assert np.array_equal(confusion(pairs), expected)
    assert frame_accuracy(pairs) == pytest.approx(5 / 8)
    # F1: anger 2*2/(4+0+2) = 2/3, disgust 2*3/(6+1+1) = 3/4, the other four 0
    assert macro_f1(pairs) == pytest.approx((2 / 3 + 3 / 4) / 6)
    assert score(pairs)["n_frames"] == 8


def test_macro_f1_from_a_confusion_matches_sklearn():
    rng = np.random.default_rng(0)
    y, predicted = rng.integers(0, 4, 200), rng.integers(0, 5, 200)  # some classes absent
    counts = np.zeros((K, K))
    np.add.at(counts, (y, predicted), 1)
    expected = f1_score(y, predicted, average="macro", labels=range(K), zero_division=0)
    assert from_statistics("macro_f1", counts) == pytest.approx(expected)
    assert np.isnan(from_statistics("macro_f1", np.zeros((K, K))))


def test_frame_labels_follow_intensity_or_weights():
    params = MetricParams(intensity_threshold=0.3)
    basic = _basic("sadness", [0.0, 0.29, 0.3, 1.0, 0.2])
    assert frame_labels(basic, params).tolist() == [-1, -1, 3, 3, -1]
    with_weights = VideoTruth(**{**basic.__dict__, "weights": np.full((5, K), 0.9)})
    assert frame_labels(with_weights, params).tolist() == [-1, -1, 3, 3, -1]
    labels = frame_labels(_transition(), params)
    assert (labels[:2] == -1).all() and (labels[5:15] == 0).all() and (labels[20:25] == 4).all()


def test_sequence_accuracy_at_apex_and_over_the_last_half():
    intensity = [0.0, 0.4, 1.0, 0.4, 0.0, 0.0]  # apex frame 2, last half frames 3..5
    right_at_apex = _predicting([1, 1, 0, 1, 1, 1])
    pairs = [(_basic("anger", intensity), right_at_apex), (_transition(), _onehot([0] * 30))]
    assert sequence_accuracy_apex(pairs) == 1.0  # the transition video does not count
    assert sequence_accuracy_last_half(pairs) == 0.0
    assert np.isnan(sequence_accuracy_apex(pairs[1:]))


def test_detection_delay_counts_frames_from_onset():
    intensity = np.array([0, 0, 0, 0, 0.1, 0.3, 0.6, 1.0, 0.6, 0.3, 0])  # onset frame 4
    p_true = np.array([0.0, 0.0, 0.0, 0.0, 0.2, 0.3, 0.4, 0.5, 0.9, 0.9, 0.2])  # crosses at 7
    posterior = np.column_stack([1 - p_true, np.zeros((11, 4)), p_true])
    detected = (_basic("surprise", intensity, vid="seen"), posterior)
    missed = (_basic("surprise", intensity, vid="missed"), _onehot([0] * 11))
    never_onset = (_basic("surprise", np.zeros(11), vid="flat"), _onehot([0] * 11))
    assert detection_delay([detected]) == (3.0, 1.0)
    assert detection_delay([detected, missed, never_onset]) == (3.0, 0.5)
    delay, rate = detection_delay([missed])
    assert np.isnan(delay) and rate == 0.0


def test_switch_delay_on_a_constructed_transition():
    truth = _transition()
    assert switch_frame(truth) == (0, 4, 20)
    p_b = np.zeros(30)
    p_b[24:] = 0.8  # follows happiness four frames after the change
    followed = np.column_stack([1 - p_b, np.zeros((30, 3)), p_b, np.zeros(30)])
    ignored = np.full((30, K), 1 / K)
    lost = (_transition(vid="lost"), _onehot([0] * 30))
    pairs = [(truth, followed), lost, (_basic("fear", _bump(30), vid="b"), ignored)]
    assert switch_delay(pairs) == (4.0, 0.5)
    assert all(np.isnan(switch_delay(pairs[2:])))


def test_score_agrees_with_each_metric_and_is_nan_where_nothing_scores():
    rng = np.random.default_rng(1)
    pairs = []
    for i, e in enumerate(EXPRESSIONS):
        p = rng.dirichlet(np.ones(K), 20)
        pairs.append((_basic(e, _bump(), vid=f"b{i}"), p))
    pairs.append((_transition(), rng.dirichlet(np.ones(K), 30)))
    s = score(pairs)
    assert set(s) == {*DECOMPOSABLE, "n_videos", "n_frames"}
    assert s["frame_accuracy"] == pytest.approx(frame_accuracy(pairs))
    assert s["macro_f1"] == pytest.approx(macro_f1(pairs))
    assert (s["detection_delay"], s["detection_rate"]) == pytest.approx(detection_delay(pairs))
    assert s["macro_f1"] == pytest.approx(
        from_statistics("macro_f1", total_statistics(pairs)["macro_f1"])
    )
    only_transition = score(pairs[-1:])
    for key in ("sequence_accuracy_apex", "sequence_accuracy_last_half", "detection_rate"):
        assert np.isnan(only_transition[key])
    empty = score([])
    assert empty["n_videos"] == 0 and all(np.isnan(empty[k]) for k in DECOMPOSABLE)


def test_per_subject_scores_each_subject_alone():
    perfect = (_basic("fear", _bump(), vid="p", subject="S2"), _onehot([2] * 20))
    uniform = (_basic("fear", _bump(), vid="u", subject="S1"), np.full((20, K), 1 / K))
    result = per_subject([perfect, uniform])
    assert list(result) == ["S1", "S2"]
    assert result["S2"]["brier"] == 0.0 and result["S1"]["brier"] == pytest.approx(5 / 6)
    assert result["S1"]["n_videos"] == 1


@pytest.mark.parametrize(
    "posterior, message",
    [
        (np.full((19, K), 1 / K), "shape"),
        (np.full((20, 5), 1 / 5), "shape"),
        (np.where(np.eye(20, K) > 0, np.nan, 1 / K), "non-finite"),
        (np.full((20, K), 0.2), "sum to 1"),
    ],
)
def test_bad_posteriors_are_refused_naming_the_video(posterior, message):
    pairs = [(_basic("anger", _bump(), vid="S7_anger"), posterior)]
    with pytest.raises(ValueError, match=f"S7_anger.*{message}"):
        score(pairs)


def test_a_transition_without_weights_is_refused():
    truth = VideoTruth("t9", "S1", "transition", None, _bump(), 10, None)
    with pytest.raises(ValueError, match="t9"):
        frame_accuracy([(truth, np.full((20, K), 1 / K))])
