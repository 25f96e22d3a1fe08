"""Benchmark of streaming recognition (paper Sec. 5.2): coarse transfer, out-of-sample
embedding and the filter, one frame at a time.

A model the size of one fold of the large protocol (90 subjects, about 50,000 training
frames: 540 videos of 90 frames on six noisy, curved paths in the deformation space of the
coarse standard model, 50 principal components, 36 clusters) is built in the run, and a
90-frame probe expression of a synthetic subject is recognised frame by frame, against the
batch recognition of the same video (the baseline, in the same run). The neighbour search is
brute force (float32 candidates ranked again in float64); its recall against an exact
float64 search of the same frames is reported. Run on one core with ``taskset -c 0`` for the
one-core figure.

Usage::

    from gem3d.eval import bench_recognize
    print(bench_recognize.format_report(bench_recognize.run()))
"""

from __future__ import annotations

import time

import numpy as np

from gem3d.dataset.schema import EXPRESSIONS
from gem3d.tools.face.topology import generic_model
from gem3d.tools.manifold.expression_model import ExpressionModel
from gem3d.tools.manifold.lipschitz import LipschitzEmbedding
from gem3d.tools.manifold.training import TrainedManifold, TrainingParams
from gem3d.tools.recognize.recognizer import ExpressionRecognizer
from gem3d.tools.synth.identity import neutral_face, sample_identity

TARGET_MS = 2.0
VIDEOS, FRAMES = 540, 90


def synthetic_model(seed: int = 0, videos: int = VIDEOS, frames: int = FRAMES):
    """A trained manifold of `videos` synthetic videos on six paths, and each path's
    direction in the coarse deformation space (6, 3V)."""
    model = generic_model()
    standard = np.asarray(model.coarse_vertices, np.float64)
    rng = np.random.default_rng(seed)
    dims = standard.size
    paths = np.linalg.qr(rng.normal(size=(dims, 12)))[0].T * 40  # (12, 3V)
    expression = np.repeat(np.arange(videos) % 6, frames)
    t = np.tile(np.sin(np.linspace(0, np.pi, frames)), videos)
    X = t[:, None] * paths[expression] + (t**2)[:, None] * 0.3 * paths[expression + 6]
    X += rng.normal(0, 0.5, X.shape)
    reference = np.zeros((len(X), 6), bool)
    reference[np.arange(len(X)), expression] = t > 0.97
    params = TrainingParams()
    emb = LipschitzEmbedding(n_components=params.n_components, seed=seed).fit(X, reference)
    sequences = list(emb.embedding_.reshape(videos, frames, 6))
    em = ExpressionModel(n_clusters=params.n_clusters, seed=seed).fit(
        emb.embedding_, expression, t, sequences
    )
    trained = TrainedManifold(
        params=params, subjects=[], held_out=[], videos=[f"v{i}" for i in range(videos)],
        video_expression=np.arange(videos) % 6, video_frames=np.full(videos, frames),
        standard_coarse=standard, standard_dense=np.asarray(model.dense_vertices, np.float64),
        embedding=emb, expression_model=em, point_video=np.repeat(np.arange(videos), frames),
        point_frame=np.tile(np.arange(frames, dtype=float), videos), point_expression=expression,
        point_intensity=t, reference=reference, solver="splu",
    )  # fmt: skip
    return trained, paths[:6]


def probe(paths: np.ndarray, seed: int = 1, frames: int = FRAMES):
    """A synthetic subject's neutral coarse mesh and a local expression video (T, V, 3)."""
    model = generic_model()
    rng = np.random.default_rng(seed)
    dense = neutral_face(model, sample_identity(rng, "female"))
    neutral = np.asarray(dense[model.coarse_to_dense], np.float64)
    t = np.sin(np.linspace(0, np.pi, frames))[:, None, None]
    video = neutral + t * paths[EXPRESSIONS.index("surprise")].reshape(-1, 3)
    return neutral, video + rng.normal(0, 0.2, video.shape)


def run(repeat: int = 3, seed: int = 0, videos: int = VIDEOS) -> dict:
    """Milliseconds per frame of streaming recognition, against batch recognition."""
    start = time.perf_counter()
    model, paths = synthetic_model(seed, videos)
    build_s = time.perf_counter() - start
    neutral, video = probe(paths, seed + 1)
    recognizer = ExpressionRecognizer(model)
    best_stream = best_batch = float("inf")
    for _ in range(max(1, repeat)):
        start = time.perf_counter()
        recognizer.start(neutral)
        stream = [recognizer.update(frame) for frame in video]
        best_stream = min(best_stream, time.perf_counter() - start)
        start = time.perf_counter()
        batch = ExpressionRecognizer(model).predict_proba(video, neutral)
        best_batch = min(best_batch, time.perf_counter() - start)
    emb = model.embedding
    probe_points = emb.project(model.deformation_vectors(recognizer.transfer_.transform(video)))
    found = emb.nearest(probe_points)[1]
    d2 = ((probe_points[:, None] - emb.points_[None]) ** 2).sum(axis=2)  # exact, float64
    truth = np.argsort(d2, axis=1)[:, : emb.n_neighbors]
    recall = np.mean([len(set(a) & set(b)) / len(b) for a, b in zip(found, truth, strict=True)])
    return {
        "recall": float(recall),
        "training_points": len(model.embedding.embedding_),
        "frames": len(video),
        "stream_ms": 1000 * best_stream / len(video),
        "batch_ms": 1000 * best_batch / len(video),
        "ratio_to_batch": best_stream / best_batch,
        "same_posterior": bool(np.allclose(np.array(stream), batch, atol=1e-9)),
        "decision": EXPRESSIONS[int(np.argmax(np.array(stream).sum(axis=0)))],
        "model_build_s": build_s,
        "target_ms": TARGET_MS,
    }


def target_met(r: dict) -> bool:
    """Whether streaming recognition keeps within the target time per frame."""
    return r["stream_ms"] <= r["target_ms"]


def headline(r: dict) -> list[dict]:
    """Streaming recognition per frame, against batch recognition of the same video."""
    return [
        {
            "figure": "streaming recognition",
            "value": f"{r['stream_ms']:.2f} ms/frame",
            "target": f"<= {r['target_ms']:.0f} ms/frame",
            "ratio": f"{r['ratio_to_batch']:.1f}x vs batch recognition",
            "met": target_met(r),
        }
    ]


def format_report(r: dict) -> str:
    verdict = "met" if target_met(r) else "MISSED"
    return "\n".join(
        [
            f"recognition benchmark: a model of {r['training_points']} training frames (built in"
            f" {r['model_build_s']:.1f} s), a {r['frames']}-frame probe; neighbour search:"
            f" float32 candidates ranked in float64, recall {r['recall']:.3f} against exact",
            f"  baseline: batch recognition      {r['batch_ms']:7.2f} ms/frame",
            f"  streaming, frame by frame        {r['stream_ms']:7.2f} ms/frame (ratio"
            f" {r['ratio_to_batch']:.1f} x batch; target {r['target_ms']:.0f} ms: {verdict})",
            f"  streaming and batch posteriors equal: {r['same_posterior']};"
            f" decision {r['decision']} (the probe is a surprise)",
        ]
    )
