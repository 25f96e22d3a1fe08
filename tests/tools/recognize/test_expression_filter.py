"""The filter of Eqs. 5-6 against a brute-force sum over every path and an HMM forward pass."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from gem3d.tools.recognize.expression_filter import ExpressionFilter


def stochastic(rng, shape):
    m = rng.random(shape) + 0.05
    return m / m.sum(axis=-1, keepdims=True)


def tiny_filter(r: int = 2, dims: int = 6, seed: int = 0) -> ExpressionFilter:
    rng = np.random.default_rng(seed)
    return ExpressionFilter(
        centres=rng.normal(0, 1, (r, dims)),
        sigma=rng.uniform(0.8, 1.5, r),
        cluster_transition=stochastic(rng, (r, r)),
        cluster_given_expression=stochastic(rng, (6, r)),
        expression_transition=stochastic(rng, (6, 6)),
        expression_prior=stochastic(rng, 6),
    )


def likelihood(f: ExpressionFilter, point: np.ndarray) -> np.ndarray:
    """p(I | c, S) (6, r), written out as the paper's formula."""
    d2 = np.array([np.sum((point - u) ** 2) for u in f.centres])
    return np.exp(-d2 / (2 * f.sigma**2))[None, :] * f.cluster_given_expression


def brute_force(f: ExpressionFilter, points: np.ndarray) -> np.ndarray:
    """p(S_t | I_0:t) summed over every joint path (S_0, c_0) .. (S_t, c_t), for every t."""
    r = len(f.centres)
    states = [(s, c) for s in range(6) for c in range(r)]
    out = []
    for t in range(len(points)):
        post = np.zeros(6)
        like = [likelihood(f, p) for p in points[: t + 1]]
        for path in itertools.product(states, repeat=t + 1):
            (s0, c0) = path[0]
            w = f.expression_prior[s0] / r * like[0][s0, c0]
            for i in range(1, t + 1):
                (sp, cp), (s, c) = path[i - 1], path[i]
                w *= f.expression_transition[sp, s] * f.cluster_transition[cp, c] * like[i][s, c]
            post[path[-1][0]] += w
        out.append(post / post.sum())
    return np.array(out)


def forward(f: ExpressionFilter, points: np.ndarray) -> np.ndarray:
    """A hidden Markov model's forward recursion on the 6 r joint states."""
    r = len(f.centres)
    A = np.kron(f.expression_transition, f.cluster_transition)  # [(S', c'), (S, c)]
    alpha = np.kron(f.expression_prior, np.full(r, 1 / r)) * likelihood(f, points[0]).ravel()
    out = [alpha.reshape(6, r).sum(1) / alpha.sum()]
    alpha /= alpha.sum()
    for p in points[1:]:
        alpha = (alpha @ A) * likelihood(f, p).ravel()
        alpha /= alpha.sum()
        out.append(alpha.reshape(6, r).sum(1))
    return np.array(out)


def test_the_posterior_is_the_sum_over_every_joint_path():
    f = tiny_filter(r=2)
    points = np.random.default_rng(1).normal(0, 1, (5, 6))
    np.testing.assert_allclose(f.run(points), brute_force(f, points), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_posterior_is_an_hmm_forward_recursion(seed):
    f = tiny_filter(r=12, seed=seed)
    points = np.random.default_rng(seed + 10).normal(0, 1.5, (40, 6))
    np.testing.assert_allclose(f.run(points), forward(f, points), rtol=1e-8, atol=1e-12)


def test_streaming_equals_batch_and_survives_far_frames():
    f = tiny_filter(r=5)
    points = np.random.default_rng(3).normal(0, 1, (10, 6))
    points[4] += 1e4  # every likelihood underflows: the filter keeps a distribution
    batch = f.run(points)
    f.reset()
    stream = np.array([f.update(p) for p in points])
    np.testing.assert_allclose(stream, batch)
    assert np.isfinite(batch).all() and np.allclose(batch.sum(axis=1), 1)


def test_tables_of_the_wrong_shape_are_refused():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="cluster_transition"):
        ExpressionFilter(rng.random((3, 6)), np.ones(3), np.eye(2), stochastic(rng, (6, 3)),
                         np.eye(6), np.full(6, 1 / 6))  # fmt: skip
