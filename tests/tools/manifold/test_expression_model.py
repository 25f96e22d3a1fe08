"""The probabilistic model's tables (Sec. 5.1) on small, known data."""

from __future__ import annotations

import numpy as np
import pytest

from gem3d.tools.manifold.expression_model import ExpressionModel, row_normalised_transitions


def test_unseen_transitions_get_delta_and_rows_sum_to_one():
    counts = np.array([[3, 1, 0], [0, 0, 0], [0, 2, 2]])
    p = row_normalised_transitions(counts, delta=0.01)
    np.testing.assert_allclose(p.sum(axis=1), 1.0)
    assert p[0, 2] == p[2, 0] == 0.01
    np.testing.assert_allclose(p[0, :2], np.array([3, 1]) * 0.99 / 4)  # T * scale
    np.testing.assert_allclose(p[1], 1 / 3)  # a row never left


def toy(seed: int = 0):
    """Six paths out of a neutral blob in 6-D, one per expression, along its own axis."""
    rng = np.random.default_rng(seed)
    points, expression, intensity, sequences = [], [], [], []
    for e in range(6):
        for _ in range(3):
            i = np.concatenate([np.linspace(0, 1, 15), np.linspace(1, 0, 15)])
            x = rng.normal(0, 0.05, (30, 6))
            x[:, e] += 3 * i
            points.append(x)
            sequences.append(x)
            expression.append(np.full(30, e))
            intensity.append(i)
    return np.concatenate(points), np.concatenate(expression), np.concatenate(intensity), sequences


def test_the_tables_are_distributions_and_neutral_clusters_say_nothing():
    points, expression, intensity, sequences = toy()
    m = ExpressionModel(n_clusters=13, seed=0).fit(points, expression, intensity, sequences)
    np.testing.assert_allclose(m.cluster_transition_.sum(axis=1), 1.0)
    np.testing.assert_allclose(m.cluster_given_expression_.sum(axis=1), 1.0)
    np.testing.assert_allclose(m.expression_given_cluster_.sum(axis=1), 1.0)
    np.testing.assert_allclose(m.expression_transition_.sum(axis=1), 1.0)
    assert m.transition_counts_.sum() == sum(len(s) - 1 for s in sequences)
    neutral = m.assign(np.zeros((1, 6)))[0]
    assert m.neutral_[neutral] and m.neutral_.sum() < 4
    np.testing.assert_allclose(m.expression_given_cluster_[neutral], 1 / 6)  # the prior
    for e in range(6):  # an apex cluster names its expression
        apex = np.zeros((1, 6))
        apex[0, e] = 3.0
        assert m.expression_given_cluster_[m.assign(apex)[0]].argmax() == e
    assert (np.diag(m.expression_transition_) > 0.3).all()  # expressions persist
    assert (m.sigma_ > 0).all()


def test_the_model_is_reproducible_and_checks_its_parameters():
    points, expression, intensity, sequences = toy()
    a = ExpressionModel(n_clusters=8, seed=3).fit(points, expression, intensity, sequences)
    b = ExpressionModel(n_clusters=8, seed=3).fit(points, expression, intensity, sequences)
    assert np.array_equal(a.centres_, b.centres_)
    with pytest.raises(ValueError, match="delta"):
        ExpressionModel(n_clusters=8, delta=0.5).fit(points, expression, intensity, sequences)
    with pytest.raises(ValueError, match="n_clusters"):
        ExpressionModel(n_clusters=1).fit(points, expression, intensity, sequences)
    with pytest.raises(ValueError, match="expression indices"):
        ExpressionModel(n_clusters=8).fit(points, expression + 6, intensity, sequences)
