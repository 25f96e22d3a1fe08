"""Lipschitz embedding with geodesic distance (paper Sec. 4.2).

A point ``o`` is embedded as ``F(o) = (d(o; A_1), ..., d(o; A_k))``, its distances to the
nearest member of each reference set (the apex frames of one expression each), where ``d``
is the geodesic distance on the manifold: the shortest path on a graph joining each training
point to its k nearest neighbours (edge weights Euclidean, as in Isomap; where the graph falls
apart, every two parts are joined at their nearest points, as Isomap joins them). Each reference
set's distances come from one multi-source shortest-path run, never an all-pairs matrix. A
new point is attached to its k nearest training points: ``d(o; A) = min_i |o - p_i| +
d(p_i; A)``. The neighbour search may work in a PCA space (at most 50 dimensions here); the
out-of-sample search is brute force in numpy (one matrix product per chunk of frames, with
none of a search library's per-call overhead for a single streamed frame): candidates in
float32, ranked again in float64, so it finds what an exact search finds unless float32
rounding pushes a true neighbour below 8 others (`gem3d eval bench recognize` measures the
recall).

``metric="euclidean"`` is the ablation that shows what the geodesic distance is worth: the
distance to a reference set is then the straight-line distance to its nearest member, for
training and new points alike.
"""

from __future__ import annotations

import time

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree
from sklearn.decomposition import PCA
from sklearn.neighbors import kneighbors_graph

MAX_COMPONENTS = 50
METRICS = ("geodesic", "euclidean")
CANDIDATES = 8  # extra float32 candidates ranked again in float64


class LipschitzEmbedding:
    """Embed points by their geodesic distances to reference sets.

    Parameters
    ----------
    n_neighbors : int, default 10
        k of the neighbour graph and of the out-of-sample attachment.
    n_components : int or None, default 50
        Dimensions of the PCA space the distances are taken in (None: the input space).
    seed : int, default 0
        Seed of the randomised PCA solver.
    metric : {"geodesic", "euclidean"}, default "geodesic"
        The distance to the reference sets (euclidean: the ablation without the graph).

    Attributes
    ----------
    mean_, components_ : ndarray of shape (n_features,), (n_components, n_features)
        The PCA projection (absent with ``n_components=None``).
    points_ : ndarray of shape (n_points, n_dims)
        The training points in the space the distances are taken in.
    n_parts_ : int
        Separate parts of the k-nearest-neighbour graph (geodesic only); where there are
        more than one, each two are joined by an edge between their nearest points, as
        scikit-learn's Isomap joins them (a geodesic distance is then partly a jump).
    embedding_ : ndarray of shape (n_points, n_reference_sets)
        ``F`` of every training point.
    reference_ : ndarray of shape (n_points, n_reference_sets), bool
        The reference sets.
    points32_, squared_norms32_ : ndarray of shape (n_points, n_dims), (n_points,)
        The training points and their squared norms in float32, for the out-of-sample
        search.
    timings_ : dict
        Seconds of the projection and neighbour graph (``graph_s``) and of the shortest paths
        (``paths_s``).
    """

    def __init__(
        self,
        *,
        n_neighbors: int = 10,
        n_components: int | None = 50,
        seed: int = 0,
        metric: str = "geodesic",
    ) -> None:
        if metric not in METRICS:
            raise ValueError(f"metric must be one of {', '.join(METRICS)}, not {metric!r}")
        self.n_neighbors = n_neighbors
        self.n_components = n_components
        self.seed = seed
        self.metric = metric

    def fit(self, X: np.ndarray, reference: np.ndarray) -> LipschitzEmbedding:
        """Learn the embedding of the training points.

        Parameters
        ----------
        X : ndarray of shape (n_points, n_features)
        reference : ndarray of shape (n_points, n_reference_sets), bool
            Membership of each point in each reference set.
        """
        X = np.asarray(X, np.float64)
        reference = np.asarray(reference, bool)
        if X.ndim != 2 or reference.ndim != 2 or len(reference) != len(X):
            raise ValueError(
                f"expected points (N, D) and reference sets (N, k), got {X.shape}, "
                f"{reference.shape}"
            )
        if not np.isfinite(X).all():
            raise ValueError("the points must be finite")
        empty = np.flatnonzero(~reference.any(axis=0))
        if len(empty):
            raise ValueError(f"reference set {int(empty[0])} has no member")
        if not 1 <= self.n_neighbors < len(X):
            raise ValueError(
                f"n_neighbors must be between 1 and the number of points - 1 ({len(X) - 1}),"
                f" not {self.n_neighbors}"
            )
        if self.n_components is not None and not 1 <= self.n_components <= MAX_COMPONENTS:
            raise ValueError(f"n_components must be 1..{MAX_COMPONENTS} or None")
        start = time.perf_counter()
        self.points_ = self._fit_projection(X)
        self.reference_ = reference
        if self.metric == "geodesic":
            self._fit_graph()
        graph_s = time.perf_counter() - start
        start = time.perf_counter()
        self.embedding_ = np.column_stack(
            [self.distances_to(np.flatnonzero(members)) for members in reference.T]
        )
        self.timings_ = {"graph_s": graph_s, "paths_s": time.perf_counter() - start}
        self.index_for_search()
        return self

    def _fit_graph(self) -> None:
        """The k-nearest-neighbour graph; separate parts joined as Isomap joins them."""
        graph = kneighbors_graph(self.points_, self.n_neighbors, mode="distance")
        self.n_parts_, part = connected_components(graph, directed=False)
        self.graph_ = join_parts(graph, self.points_, part) if self.n_parts_ > 1 else graph

    def index_for_search(self) -> None:
        """The training points in float32 and their squared norms, for `nearest`."""
        self.points32_ = self.points_.astype(np.float32)
        self.squared_norms32_ = (self.points_**2).sum(axis=1).astype(np.float32)

    def _fit_projection(self, X: np.ndarray) -> np.ndarray:
        if self.n_components is None or self.n_components >= min(X.shape):
            self.mean_ = np.zeros(X.shape[1])
            self.components_ = np.eye(X.shape[1])
            return X
        pca = PCA(self.n_components, svd_solver="randomized", random_state=self.seed).fit(X)
        self.mean_, self.components_ = pca.mean_, pca.components_
        return self.project(X)

    def project(self, X: np.ndarray) -> np.ndarray:
        """Points (M, n_features) in the space the distances are taken in."""
        return (np.asarray(X, np.float64) - self.mean_) @ self.components_.T

    def distances_to(self, sources: np.ndarray) -> np.ndarray:
        """Geodesic distance (n_points,) of every training point to the nearest of `sources`:
        one multi-source shortest-path run (euclidean: the straight-line distance)."""
        if self.metric == "euclidean":
            return nearest_distance(self.points_, self.points_[sources])
        return dijkstra(self.graph_, directed=False, indices=sources, min_only=True)

    def nearest(self, points: np.ndarray, chunk: int = 512) -> tuple[np.ndarray, np.ndarray]:
        """The k nearest training points of `points` (M, n_dims) in the projected space:
        distances and indices (M, k). Candidates are picked in float32 (k + 8 of them, a
        third of the float64 time) and ranked again by their float64 distance."""
        k = self.n_neighbors
        pool = min(len(self.points_), k + CANDIDATES)
        distance, index = np.empty((len(points), k)), np.empty((len(points), k), np.int64)
        for lo in range(0, len(points), chunk):
            q = np.asarray(points[lo : lo + chunk], np.float64)
            d2 = self.squared_norms32_[None] - 2 * (q.astype(np.float32) @ self.points32_.T)
            if pool >= d2.shape[1]:
                cand = np.broadcast_to(np.arange(d2.shape[1]), d2.shape)
            elif len(q) == 1:  # a streamed frame: partitioning values is faster than indices
                cand = np.flatnonzero(d2[0] <= np.partition(d2[0], pool - 1)[pool - 1])[None]
            else:
                cand = np.argpartition(d2, pool - 1, axis=1)[:, :pool]
            exact = ((self.points_[cand] - q[:, None]) ** 2).sum(axis=2)
            order = np.argsort(exact, axis=1)[:, :k]
            rows = np.arange(len(q))[:, None]
            distance[lo : lo + len(q)] = np.sqrt(exact[rows, order])
            index[lo : lo + len(q)] = cand[rows, order]
        return distance, index

    def transform(self, X: np.ndarray) -> np.ndarray:
        """Embed new points out of sample, (M, n_features) -> (M, n_reference_sets)."""
        if self.metric == "euclidean":
            P = self.project(X)
            return np.column_stack(
                [nearest_distance(P, self.points_[m]) for m in self.reference_.T]
            )
        distance, index = self.nearest(self.project(X))
        return (distance[:, :, None] + self.embedding_[index]).min(axis=1)


def join_parts(graph: sparse.spmatrix, points: np.ndarray, part: np.ndarray) -> sparse.csr_matrix:
    """The graph with every two of its separate parts joined by an edge between their nearest
    points (Euclidean), as scikit-learn's Isomap does, so every geodesic distance is finite."""
    rows, cols, weights = [], [], []
    members = [np.flatnonzero(part == i) for i in range(part.max() + 1)]
    for i, a in enumerate(members):
        for b in members[:i]:
            d, j = cKDTree(points[b]).query(points[a])
            k = int(np.argmin(d))
            rows += [a[k], b[j[k]]]
            cols += [b[j[k]], a[k]]
            weights += [d[k], d[k]]
    extra = sparse.csr_matrix((weights, (rows, cols)), shape=graph.shape)
    return (sparse.csr_matrix(graph) + extra).tocsr()


def nearest_distance(points: np.ndarray, members: np.ndarray, chunk: int = 2048) -> np.ndarray:
    """Euclidean distance (n,) of each point (n, d) to its nearest member (m, d)."""
    out = np.empty(len(points))
    squared = (members**2).sum(axis=1)
    for lo in range(0, len(points), chunk):
        p = points[lo : lo + chunk]
        d2 = (p**2).sum(axis=1)[:, None] - 2 * p @ members.T + squared
        out[lo : lo + chunk] = np.sqrt(np.maximum(d2.min(axis=1), 0.0))
    return out
