"""Benchmark of deformation transfer (paper Eqs. 1-4): one frame after the factorisation.

A synthetic subject's neutral is transferred onto the generic mean face (a stand-in for the
standard model) at both resolutions, frame by frame along a 40-frame noisy expression,
source transforms included, with every solver installed (CHOLMOD, scipy's sparse LU). The
baseline in the same run refactorises for every frame, as a transfer without Eq. 4's stored
factorisation would.

Usage::

    from gem3d.eval import bench_transfer
    print(bench_transfer.format_report(bench_transfer.run()))
"""

from __future__ import annotations

import time

import numpy as np

from gem3d.tools.face.topology import generic_model
from gem3d.tools.manifold.training import PINNED, pinned_vertices
from gem3d.tools.manifold.transfer import DeformationTransfer, cholmod_available
from gem3d.tools.synth.identity import neutral_face, sample_identity

TARGET_MS = {("dense", "cholmod"): 2.0, ("dense", "splu"): 5.0}
TARGET_SPEEDUP = 4.0
FRAMES = 40


def _meshes(resolution: str, seed: int):
    model = generic_model()
    dense = np.asarray(neutral_face(model, sample_identity(np.random.default_rng(seed), "male")))
    rng = np.random.default_rng(seed + 1)
    ramp = np.sin(np.linspace(0, np.pi, FRAMES))[:, None, None]
    if resolution == "coarse":
        source, target, faces = (
            dense[model.coarse_to_dense],
            model.coarse_vertices,
            model.coarse_faces,
        )
    else:
        source, target, faces = dense, model.dense_vertices, model.dense_faces
    source, target = np.asarray(source, float), np.asarray(target, float)
    smile = np.zeros_like(source)
    smile[:, 1] = 0.004 * source[:, 0] ** 2
    frames = source + ramp * smile + rng.normal(0, 0.2, (FRAMES, *source.shape))
    return source, target, faces, frames


def _best(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(max(1, repeat)):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def _row(resolution: str, solver: str, pin: int, mesh: tuple, repeat: int) -> dict:
    source, target, faces, frames = mesh
    transfer = DeformationTransfer(pinned=pin, solver=solver).fit(source, target, faces)
    transfer.transform(frames[:2])  # warm-up
    stored = _best(lambda: transfer.transform(frames), repeat) / FRAMES

    def refactorised() -> None:
        for frame in frames[:10]:
            fresh = DeformationTransfer(pinned=pin, solver=solver)
            fresh.fit(source, target, faces).transfer(frame)

    again = _best(refactorised, 1) / 10
    return {
        "resolution": resolution,
        "solver": transfer.solver_,
        "frame_ms": 1000 * stored,
        "refactorise_ms": 1000 * again,
        "speedup": again / stored,
        "target_ms": TARGET_MS.get((resolution, transfer.solver_)),
    }


def run(repeat: int = 3, seed: int = 0) -> dict:
    """Milliseconds per transferred frame, per resolution and solver, against refactorising."""
    solvers = ["cholmod", "splu"] if cholmod_available() else ["splu"]
    pins = dict(zip(("coarse", "dense"), pinned_vertices(PINNED), strict=True))
    rows = [
        _row(resolution, solver, pins[resolution], _meshes(resolution, seed), repeat)
        for resolution in ("coarse", "dense")
        for solver in solvers
    ]
    return {"frames": FRAMES, "rows": rows, "target_speedup": TARGET_SPEEDUP}


def row_met(row: dict, target_speedup: float) -> bool:
    """Whether a row beats refactorising by the target speed-up, and keeps within its time
    target where it has one."""
    checks = [row["speedup"] >= target_speedup]
    if row["target_ms"]:
        checks.append(row["frame_ms"] <= row["target_ms"])
    return all(checks)


def headline(r: dict) -> list[dict]:
    """One transferred frame per resolution and solver, against refactorising every frame."""
    return [
        {
            "figure": f"{row['resolution']} transfer, {row['solver']}",
            "value": f"{row['frame_ms']:.2f} ms/frame",
            "target": (f"<= {row['target_ms']:.0f} ms/frame, " if row["target_ms"] else "")
            + f"speed-up >= {r['target_speedup']:.0f}x",
            "ratio": f"speed-up {row['speedup']:.1f}x vs refactorising",
            "met": row_met(row, r["target_speedup"]),
        }
        for row in r["rows"]
    ]


def format_report(r: dict) -> str:
    lines = [
        f"deformation transfer benchmark: {r['frames']} frames of a noisy expression, source"
        " transforms included; baseline: refactorising every frame",
        f"  {'mesh':6s} {'solver':8s} {'ms/frame':>9s} {'refactorise':>12s} {'speed-up':>9s}"
        "  verdict",
    ]
    for row in r["rows"]:
        target = f"<= {row['target_ms']:.0f} ms, " if row["target_ms"] else ""
        verdict = "met" if row_met(row, r["target_speedup"]) else "MISSED"
        lines.append(
            f"  {row['resolution']:6s} {row['solver']:8s} {row['frame_ms']:9.2f} "
            f"{row['refactorise_ms']:12.2f} {row['speedup']:8.1f}x  ({target}>= "
            f"{r['target_speedup']:.0f}x: {verdict})"
        )
    return "\n".join(lines)
