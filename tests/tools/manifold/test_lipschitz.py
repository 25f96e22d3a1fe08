"""Lipschitz embedding with geodesic distance against scikit-learn's Isomap."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse.csgraph import shortest_path
from sklearn.manifold import Isomap

from gem3d.tools.manifold.lipschitz import LipschitzEmbedding


def swiss_roll(n: int = 300, seed: int = 0) -> np.ndarray:
    """Points on a rolled-up sheet in 8 dimensions: geodesic and Euclidean distance differ."""
    rng = np.random.default_rng(seed)
    t = 1.5 * np.pi * (1 + 2 * rng.random(n))
    h = 10 * rng.random(n)
    X = np.column_stack([t * np.cos(t), h, t * np.sin(t)])
    return np.hstack([X, 0.01 * rng.normal(size=(n, 5))])


def reference_sets(n: int, k: int = 3, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    ref = np.zeros((n, k), bool)
    for j in range(k):
        ref[rng.choice(n, 4 + j, replace=False), j] = True
    return ref


def test_the_embedding_is_the_minimum_of_isomaps_geodesic_distances():
    X, ref = swiss_roll(), reference_sets(300)
    emb = LipschitzEmbedding(n_neighbors=8, n_components=None).fit(X, ref)
    geodesic = Isomap(n_neighbors=8, n_components=2).fit(X).dist_matrix_
    expected = np.column_stack([geodesic[:, members].min(axis=1) for members in ref.T])
    np.testing.assert_allclose(emb.embedding_, expected, rtol=1e-10, atol=1e-10)
    assert (emb.embedding_[ref] == 0).all()


def test_geodesic_distance_is_not_euclidean_on_a_curved_manifold():
    X, ref = swiss_roll(), reference_sets(300)
    emb = LipschitzEmbedding(n_neighbors=8, n_components=None).fit(X, ref)
    euclid = np.column_stack(
        [np.linalg.norm(X[:, None] - X[members][None], axis=2).min(axis=1) for members in ref.T]
    )
    assert (emb.embedding_ >= euclid - 1e-9).all() and (emb.embedding_ > 1.5 * euclid).any()


def test_a_training_point_embedded_out_of_sample_is_where_it_was():
    X, ref = swiss_roll(), reference_sets(300)
    emb = LipschitzEmbedding(n_neighbors=8, n_components=5).fit(X, ref)
    np.testing.assert_allclose(emb.transform(X[:50]), emb.embedding_[:50], atol=1e-9)


def test_a_new_point_attaches_to_its_nearest_training_points():
    X, ref = swiss_roll(), reference_sets(300)
    emb = LipschitzEmbedding(n_neighbors=8, n_components=None).fit(X, ref)
    new = X[:20] + 0.05
    got = emb.transform(new)
    d = np.linalg.norm(new[:, None] - X[None], axis=2)
    near = np.argsort(d, axis=1)[:, :8]
    rows = np.arange(20)[:, None]
    expected = (d[rows, near][:, :, None] + emb.embedding_[near]).min(axis=1)
    np.testing.assert_allclose(got, expected, atol=1e-9)


@pytest.mark.filterwarnings("ignore::scipy.sparse.SparseEfficiencyWarning")  # inside Isomap
def test_a_disconnected_graph_is_joined_as_isomap_joins_it():
    """Oracle: scikit-learn's Isomap, which joins every two parts at their nearest points."""
    X = np.vstack([swiss_roll(100), swiss_roll(80, seed=2) + 1000, swiss_roll(60, seed=3) - 500])
    ref = np.zeros((240, 2), bool)
    ref[0, 0] = ref[150, 1] = ref[200, 1] = True
    emb = LipschitzEmbedding(n_neighbors=5, n_components=None).fit(X, ref)
    with pytest.warns(UserWarning, match="connected components"):
        geodesic = Isomap(n_neighbors=5, n_components=2).fit(X).dist_matrix_
    expected = np.column_stack([geodesic[:, members].min(axis=1) for members in ref.T])
    assert emb.n_parts_ == 3 and np.isfinite(emb.embedding_).all()
    np.testing.assert_allclose(emb.embedding_, expected, rtol=1e-10, atol=1e-10)


def test_one_multi_source_run_equals_the_all_pairs_minimum():
    X, ref = swiss_roll(200), reference_sets(200)
    emb = LipschitzEmbedding(n_neighbors=6, n_components=None).fit(X, ref)
    all_pairs = shortest_path(emb.graph_, directed=False)
    for j, members in enumerate(ref.T):
        np.testing.assert_allclose(emb.embedding_[:, j], all_pairs[:, members].min(axis=1))


def test_bad_parameters_are_refused():
    X, ref = swiss_roll(50), reference_sets(50)
    with pytest.raises(ValueError, match="n_neighbors"):
        LipschitzEmbedding(n_neighbors=50).fit(X, ref)
    with pytest.raises(ValueError, match="n_components"):
        LipschitzEmbedding(n_components=80).fit(X, ref)
    with pytest.raises(ValueError, match="no member"):
        LipschitzEmbedding().fit(X, np.zeros((50, 2), bool))
    with pytest.raises(ValueError, match="finite"):
        LipschitzEmbedding().fit(X * np.nan, ref)


def test_the_euclidean_ablation_is_the_straight_line_distance_to_each_set():
    X, ref = swiss_roll(), reference_sets(300)
    emb = LipschitzEmbedding(n_neighbors=8, n_components=None, metric="euclidean").fit(X, ref)
    euclid = np.column_stack(
        [np.linalg.norm(X[:, None] - X[members][None], axis=2).min(axis=1) for members in ref.T]
    )
    np.testing.assert_allclose(emb.embedding_, euclid, atol=1e-6)
    new = X[:7] + 0.3
    expected = np.column_stack(
        [np.linalg.norm(new[:, None] - X[members][None], axis=2).min(axis=1) for members in ref.T]
    )
    np.testing.assert_allclose(emb.transform(new), expected, atol=1e-6)
    with pytest.raises(ValueError, match="metric"):
        LipschitzEmbedding(metric="cosine")
