"""Benchmark of the Lipschitz embedding with geodesic distance (paper Sec. 4.2).

Points on six noisy, curved paths out of a common centre in 50 dimensions (the principal
space the manifold's distances are taken in) stand for resampled training frames. At 5,000
points, the six multi-source shortest-path runs are timed against all-pairs shortest paths
on the same graph (the baseline, in the same run); at 100,000 points, the neighbour graph's
build and the six runs are timed apart.

Usage::

    from gem3d.eval import bench_embed
    print(bench_embed.format_report(bench_embed.run()))
"""

from __future__ import annotations

import time

import numpy as np
from scipy.sparse.csgraph import dijkstra

from gem3d.tools.manifold.lipschitz import LipschitzEmbedding

DIMS = 50
TARGET_SPEEDUP = 100.0
TARGET_LARGE_S = 120.0


def paths(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """n points on six curved paths from the origin, and each path's apex points (n, 6)."""
    rng = np.random.default_rng(seed)
    directions = np.linalg.qr(rng.normal(size=(DIMS, 12)))[0].T  # orthonormal rows
    path = rng.integers(0, 6, n)
    t = rng.random(n)
    X = 60 * t[:, None] * directions[path] + 25 * (t**2)[:, None] * directions[path + 6]
    X += rng.normal(0, 0.8, X.shape)
    reference = np.zeros((n, 6), bool)
    reference[np.arange(n), path] = t > 0.95
    for k in range(6):  # each path's farthest point, so no set is empty
        members = np.flatnonzero(path == k)
        reference[members[np.argmax(t[members])], k] = True
    return X, reference


def _timed(fn):
    start = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - start


def run(repeat: int = 1, seed: int = 0, small: int = 5_000, large: int = 100_000) -> dict:
    """Seconds of the multi-source runs against all-pairs, and of a large embedding."""
    X, ref = paths(small, seed)
    emb = LipschitzEmbedding(n_neighbors=10, n_components=None).fit(X, ref)
    six = min(_timed(lambda: [emb.distances_to(np.flatnonzero(r)) for r in ref.T])[1]
              for _ in range(max(1, repeat)))  # fmt: skip
    _, all_pairs = _timed(lambda: dijkstra(emb.graph_, directed=False))
    X, ref = paths(large, seed)
    big = LipschitzEmbedding(n_neighbors=10, n_components=None).fit(X, ref)
    return {
        "small": small,
        "six_runs_s": six,
        "all_pairs_s": all_pairs,
        "speedup": all_pairs / six,
        "large": large,
        "graph_s": big.timings_["graph_s"],
        "paths_s": big.timings_["paths_s"],
        "target_speedup": TARGET_SPEEDUP,
        "target_large_s": TARGET_LARGE_S,
    }


def large_total_s(r: dict) -> float:
    """Seconds of the large embedding: the neighbour graph and the six runs."""
    return r["graph_s"] + r["paths_s"]


def verdicts(r: dict) -> dict[str, bool]:
    """Whether the six runs beat all-pairs by the target ("speedup"), and whether the large
    embedding fits in its time ("large")."""
    return {
        "speedup": r["speedup"] >= r["target_speedup"],
        "large": large_total_s(r) <= r["target_large_s"],
    }


def headline(r: dict) -> list[dict]:
    """The six multi-source runs against all-pairs, and the large embedding's seconds."""
    ok = verdicts(r)
    return [
        {
            "figure": f"six multi-source runs, {r['small']} points",
            "value": f"{r['six_runs_s'] * 1000:.1f} ms",
            "target": f"speed-up >= {r['target_speedup']:.0f}x",
            "ratio": f"speed-up {r['speedup']:.0f}x vs all-pairs",
            "met": ok["speedup"],
        },
        {
            "figure": f"embedding, {r['large']} points",
            "value": f"{large_total_s(r):.1f} s",
            "target": f"<= {r['target_large_s']:.0f} s",
            "ratio": "",
            "met": ok["large"],
        },
    ]


def format_report(r: dict) -> str:
    ok = verdicts(r)
    fast = "met" if ok["speedup"] else "MISSED"
    total = large_total_s(r)
    big = "met" if ok["large"] else "MISSED"
    return "\n".join(
        [
            f"embedding benchmark: points on six paths in {DIMS} dimensions, k = 10",
            f"  {r['small']} points: six multi-source runs {r['six_runs_s'] * 1000:8.1f} ms,"
            f" all-pairs (baseline) {r['all_pairs_s']:.2f} s: {r['speedup']:.0f}x"
            f" (target >= {r['target_speedup']:.0f}x: {fast})",
            f"  {r['large']} points: neighbour graph {r['graph_s']:.1f} s, six runs"
            f" {r['paths_s']:.1f} s, total {total:.1f} s (target <= {r['target_large_s']:.0f} s:"
            f" {big})",
        ]
    )
