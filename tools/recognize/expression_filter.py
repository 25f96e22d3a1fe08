"""The filter of Eqs. 5-6 over the joint state ``x_t = (S_t, c_t)``.

Predict with ``p(x_t | x_t-1) = p(S_t | S_t-1) p(c_t | c_t-1)`` (Eq. 5), weight by the
likelihood ``p(I | c, S) = exp(-d(I, u_c)^2 / (2 sigma_c^2)) p(c | S)``, normalise, and
marginalise over the clusters: ``p(S_t | I_0:t)`` (Eq. 6). The paper writes ``d`` without the
square; with the square the kernel is a Gaussian whose spread is the cluster's ``sigma_c``
(the RMS distance of its members), which is what ``sigma_c`` measures, so the square is used.
The first frame starts from ``p(S_0) p(c_0)``, independent (the paper's assumption), ``p(S_0)``
the model's prior and ``p(c_0)`` uniform. It is a hidden Markov model's forward recursion on
the 6 r joint states, with the transition matrix the Kronecker product of the two.
"""

from __future__ import annotations

import numpy as np


class ExpressionFilter:
    """Streaming posterior over expressions from embedded frames.

    Parameters
    ----------
    centres : ndarray of shape (r, n_dims)
    sigma : ndarray of shape (r,)
    cluster_transition : ndarray of shape (r, r), ``[c', c] = p(c | c')``
    cluster_given_expression : ndarray of shape (6, r), ``[S, c] = p(c | S)``
    expression_transition : ndarray of shape (6, 6), ``[S', S] = p(S | S')``
    expression_prior : ndarray of shape (6,)
    """

    def __init__(
        self,
        centres: np.ndarray,
        sigma: np.ndarray,
        cluster_transition: np.ndarray,
        cluster_given_expression: np.ndarray,
        expression_transition: np.ndarray,
        expression_prior: np.ndarray,
    ) -> None:
        self.centres = np.asarray(centres, np.float64)
        self.sigma = np.asarray(sigma, np.float64)
        self.cluster_transition = np.asarray(cluster_transition, np.float64)
        self.cluster_given_expression = np.asarray(cluster_given_expression, np.float64)
        self.expression_transition = np.asarray(expression_transition, np.float64)
        self.expression_prior = np.asarray(expression_prior, np.float64)
        r = len(self.centres)
        n_expr = len(self.expression_prior)
        shapes = {
            "sigma": (self.sigma.shape, (r,)),
            "cluster_transition": (self.cluster_transition.shape, (r, r)),
            "cluster_given_expression": (self.cluster_given_expression.shape, (n_expr, r)),
            "expression_transition": (self.expression_transition.shape, (n_expr, n_expr)),
        }
        for name, (got, want) in shapes.items():
            if got != want:
                raise ValueError(f"{name}: expected shape {want}, got {got}")
        self.log_prior_c = np.log(np.maximum(self.cluster_given_expression, 1e-300))
        self.reset()

    @classmethod
    def of_model(cls, model) -> ExpressionFilter:
        """The filter of a trained `ExpressionModel`."""
        return cls(
            model.centres_,
            model.sigma_,
            model.cluster_transition_,
            model.cluster_given_expression_,
            model.expression_transition_,
            model.expression_prior_,
        )

    def reset(self) -> None:
        """Start a new video."""
        self.joint_: np.ndarray | None = None  # (6, r): p(S_t, c_t | I_0:t)

    def log_likelihood(self, point: np.ndarray) -> np.ndarray:
        """``log p(I | c, S)`` (6, r) of one embedded frame, up to a constant."""
        d2 = ((self.centres - np.asarray(point, np.float64)) ** 2).sum(axis=1)
        return -d2 / (2 * self.sigma**2) + self.log_prior_c

    def update(self, point: np.ndarray) -> np.ndarray:
        """Take one embedded frame (n_dims,); return ``p(S_t | I_0:t)`` (6,)."""
        log_like = self.log_likelihood(point)
        like = np.exp(log_like - log_like.max())
        if self.joint_ is None:
            r = len(self.centres)
            predicted = self.expression_prior[:, None] * np.full(r, 1.0 / r)
        else:
            predicted = self.expression_transition.T @ self.joint_ @ self.cluster_transition
        joint = predicted * like
        total = joint.sum()
        if not total > 0 or not np.isfinite(total):  # the evidence left no state possible
            joint = like / like.sum()
        else:
            joint /= total
        self.joint_ = joint
        return joint.sum(axis=1)

    def run(self, points: np.ndarray) -> np.ndarray:
        """The posterior (T, 6) of a whole video's embedded frames (T, n_dims)."""
        self.reset()
        return np.array([self.update(p) for p in np.asarray(points, np.float64)])
