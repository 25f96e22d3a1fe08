"""The probabilistic model on the generalized manifold (paper Sec. 5.1).

The embedded training frames are grouped by K-means into clusters ``c_1 .. c_r``. Between
consecutive frames of every training video (at the scanner's own frame rate, as a probe is
filtered) the cluster transitions are counted, ``T[n1, n2]``, and
``p(c_n2 | c_n1) = delta`` where ``T = 0``, ``T * scale`` otherwise, ``scale`` making each
row sum to one (a row never left: uniform). ``p(c | S)`` follows the expression intensity of
the cluster: its members' mean intensity of expression ``S`` (members of other expressions
count 0), normalised over the clusters, so that ``p(S_t | S_t-1)`` sums to one. The rule for
clusters near neutral, where the intensity is about zero for every ``S``: a cluster whose
every intensity is below `neutral_floor` is neutral, and its ``p(c | S)`` is its share of the
training points for every ``S``, so its ``p(S | c)`` is the prior (a neutral face says nothing
of the expression); the other clusters share the rest by intensity, floored at
`neutral_floor` so that no expression is ruled out. ``p(S | c)`` is Bayes' rule with
``p(S)`` uniform, and ``p(S_t | S_t-1) = sum p(S_t | c_n2) p(c_n2 | c_n1) p(c_n1 | S_t-1)``.
Each cluster's spread ``sigma_c`` is the RMS distance of its members to its centre.
"""

from __future__ import annotations

import numpy as np
from sklearn.cluster import KMeans

from gem3d.dataset.schema import EXPRESSIONS


def row_normalised_transitions(counts: np.ndarray, delta: float) -> np.ndarray:
    """``p(c_n2 | c_n1)`` from transition counts (r, r): delta where unseen, rows sum to 1."""
    counts = np.asarray(counts, np.float64)
    r = len(counts)
    unseen = counts == 0
    total = counts.sum(axis=1, keepdims=True)
    scale = (1.0 - delta * unseen.sum(axis=1, keepdims=True)) / np.where(total > 0, total, 1)
    p = np.where(unseen, delta, counts * scale)
    return np.where(total > 0, p, 1.0 / r)


class ExpressionModel:
    """Clusters on the embedded manifold and the probability tables of Sec. 5.1.

    Parameters
    ----------
    n_clusters : int, default 36
        r, the number of K-means clusters.
    delta : float, default 1e-4
        ``p(c_n2 | c_n1)`` of a transition never seen in training.
    neutral_floor : float, default 0.05
        Clusters with every intensity below it are neutral; the others have at least it for
        every expression.
    min_sigma : float, default 1e-3
        The least spread of a cluster (a cluster of identical points).
    seed : int, default 0
        Seed of K-means.

    Attributes
    ----------
    centres_ : ndarray of shape (n_clusters, n_dims)
    sigma_ : ndarray of shape (n_clusters,)
    labels_ : ndarray of shape (n_points,)
        Cluster of every training point.
    transition_counts_ : ndarray of shape (n_clusters, n_clusters), int
    cluster_transition_ : ndarray of shape (n_clusters, n_clusters)
        ``[n1, n2] = p(c_n2 | c_n1)``.
    intensity_ : ndarray of shape (n_clusters, 6)
        Each cluster's intensity of each expression.
    neutral_ : ndarray of shape (n_clusters,), bool
        The clusters near neutral.
    cluster_given_expression_ : ndarray of shape (6, n_clusters)
        ``[S, c] = p(c | S)``.
    expression_given_cluster_ : ndarray of shape (n_clusters, 6)
        ``[c, S] = p(S | c)``.
    expression_prior_ : ndarray of shape (6,)
    expression_transition_ : ndarray of shape (6, 6)
        ``[S_prev, S] = p(S_t = S | S_t-1 = S_prev)``.
    """

    def __init__(
        self,
        *,
        n_clusters: int = 36,
        delta: float = 1e-4,
        neutral_floor: float = 0.05,
        min_sigma: float = 1e-3,
        seed: int = 0,
    ) -> None:
        self.n_clusters = n_clusters
        self.delta = delta
        self.neutral_floor = neutral_floor
        self.min_sigma = min_sigma
        self.seed = seed

    def fit(
        self,
        points: np.ndarray,
        expression: np.ndarray,
        intensity: np.ndarray,
        sequences: list[np.ndarray],
    ) -> ExpressionModel:
        """Learn the clusters and the tables.

        Parameters
        ----------
        points : ndarray of shape (n_points, n_dims)
            The embedded (resampled) training frames.
        expression : ndarray of shape (n_points,), int
            Index into `EXPRESSIONS` of each point's video.
        intensity : ndarray of shape (n_points,)
            Each point's expression intensity, 0 (neutral) to 1 (apex).
        sequences : list of ndarray of shape (n_frames_i, n_dims)
            Every training video's embedded native frames, for the transition counts.
        """
        points = np.asarray(points, np.float64)
        expression, intensity = np.asarray(expression), np.asarray(intensity, np.float64)
        n_expr = len(EXPRESSIONS)
        if not 2 <= self.n_clusters <= len(points):
            raise ValueError(
                f"n_clusters must be between 2 and the number of points ({len(points)}),"
                f" not {self.n_clusters}"
            )
        if not 0 <= self.delta * self.n_clusters < 1:
            raise ValueError(f"delta must be in [0, 1/n_clusters), not {self.delta}")
        if not 0 < self.neutral_floor <= 1:
            raise ValueError(f"neutral_floor must be in (0, 1], not {self.neutral_floor}")
        if len(expression) != len(points) or len(intensity) != len(points):
            raise ValueError("points, expression and intensity must have one row per point")
        if expression.min(initial=0) < 0 or expression.max(initial=0) >= n_expr:
            raise ValueError(f"expression indices must be in 0..{n_expr - 1}")
        kmeans = KMeans(self.n_clusters, n_init=4, random_state=self.seed).fit(points)
        self.centres_, self.labels_ = kmeans.cluster_centers_, kmeans.labels_
        r = self.n_clusters
        sq = ((points - self.centres_[self.labels_]) ** 2).sum(axis=1)
        members = np.bincount(self.labels_, minlength=r)
        rms = np.sqrt(np.bincount(self.labels_, sq, minlength=r) / np.maximum(members, 1))
        self.sigma_ = np.maximum(rms, self.min_sigma)
        counts = np.zeros((r, r), np.int64)
        for seq in sequences:
            c = self.assign(seq)
            np.add.at(counts, (c[:-1], c[1:]), 1)
        self.transition_counts_ = counts
        self.cluster_transition_ = row_normalised_transitions(counts, self.delta)
        self.intensity_ = np.zeros((r, n_expr))
        np.add.at(self.intensity_, (self.labels_, expression), intensity)
        self.intensity_ /= np.maximum(members, 1)[:, None]
        self.neutral_ = self.intensity_.max(axis=1) < self.neutral_floor
        self.cluster_given_expression_ = self._cluster_given_expression(members / len(points))
        self.expression_prior_ = np.full(n_expr, 1.0 / n_expr)
        joint = self.cluster_given_expression_.T * self.expression_prior_  # (r, 6)
        self.expression_given_cluster_ = joint / joint.sum(axis=1, keepdims=True)
        self.expression_transition_ = (
            self.cluster_given_expression_
            @ self.cluster_transition_
            @ self.expression_given_cluster_
        )
        return self

    def _cluster_given_expression(self, share: np.ndarray) -> np.ndarray:
        """``p(c | S)`` (6, r): a neutral cluster's is its share of the training points for
        every S; the other clusters share the rest by intensity, floored."""
        weight = np.maximum(self.intensity_, self.neutral_floor).T  # (6, r)
        weight[:, self.neutral_] = 0.0
        rest = 1.0 - share[self.neutral_].sum()
        p = rest * weight / weight.sum(axis=1, keepdims=True)
        p[:, self.neutral_] = share[self.neutral_]
        return p

    def assign(self, points: np.ndarray) -> np.ndarray:
        """The nearest cluster centre of each point, (M, n_dims) -> (M,)."""
        points = np.asarray(points, np.float64)
        d = ((points[:, None, :] - self.centres_[None]) ** 2).sum(axis=2)
        return np.argmin(d, axis=1)
