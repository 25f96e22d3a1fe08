"""Benchmark of registration (smoothing, tracking, coarse and dense fit) per frame.

The baseline, measured in the same run on the same videos, is decoding alone (the first
stage every frame goes through): the ratio says what registration adds to it.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import replace
from pathlib import Path

from gem3d.dataset.reader import GemFile
from gem3d.tools.capture.captures_file import decode_video, simulate_captures
from gem3d.tools.register.captured_video import register_video
from gem3d.tools.synth import population
from gem3d.tools.synth.subjects_file import write_subjects

TARGET_MS = 300.0  # registration per frame, one core


def _captures(folder: Path, seed: int, videos: int) -> tuple[Path, list[str]]:
    preset = replace(population.PRESETS["quick"], probes_per_subject=0)
    subjects, captures = folder / "subjects.h5", folder / "captures.h5"
    write_subjects(subjects, population.Plan(preset, seed))
    with GemFile(subjects) as f:
        chosen = sorted(f.videos)[:: max(1, len(f.videos) // videos)][:videos]
    simulate_captures(subjects, captures, videos=chosen)
    return captures, chosen


@contextmanager
def _one_core() -> Iterator[None]:
    """Pin this process to one CPU and its BLAS/OpenMP pools to one thread for the block, then
    restore both (so that benchmarks run after this one in the same process are not confined)."""
    pinned = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    if pinned is not None:
        os.sched_setaffinity(0, {min(pinned)})
    try:
        from threadpoolctl import threadpool_limits

        limits = threadpool_limits(1)
    except ImportError:
        limits = nullcontext()
    try:
        with limits:
            yield
    finally:
        if pinned is not None:
            os.sched_setaffinity(0, pinned)


def run(repeat: int = 1, seed: int = 0, videos: int = 4) -> dict:
    """Milliseconds per frame on one core: decoding alone, and the whole registration."""
    with _one_core(), tempfile.TemporaryDirectory() as tmp:
        captures, chosen = _captures(Path(tmp), seed, videos)
        with GemFile(captures) as f:
            frames = sum(f.video(v).n_frames for v in chosen)
            register_video(f, chosen[0])  # warm-up: JIT caches, imports
            best_decode, best_register = float("inf"), float("inf")
            for _ in range(max(1, repeat)):
                start = time.perf_counter()
                for v in chosen:
                    list(decode_video(f, v))
                best_decode = min(best_decode, time.perf_counter() - start)
                start = time.perf_counter()
                for v in chosen:
                    register_video(f, v)
                best_register = min(best_register, time.perf_counter() - start)
    decode_ms, register_ms = 1e3 * best_decode / frames, 1e3 * best_register / frames
    return {
        "videos": len(chosen),
        "frames": frames,
        "decode_ms": decode_ms,
        "registration_ms": register_ms,
        "registration_only_ms": register_ms - decode_ms,
        "ratio_to_decoding": register_ms / decode_ms,
        "target_ms": TARGET_MS,
    }


def target_met(r: dict) -> bool:
    """Whether registration alone (decoding taken off) keeps within the target per frame."""
    return r["registration_only_ms"] <= r["target_ms"]


def headline(r: dict) -> list[dict]:
    """Decoding plus registration (against decoding alone), and registration alone, per frame."""
    return [
        {
            "figure": "decoding + registration",
            "value": f"{r['registration_ms']:.1f} ms/frame",
            "target": "",
            "ratio": f"{r['ratio_to_decoding']:.1f}x vs decoding alone",
            "met": None,
        },
        {
            "figure": "registration (smoothing, tracking, fits)",
            "value": f"{r['registration_only_ms']:.1f} ms/frame",
            "target": f"<= {r['target_ms']:.0f} ms/frame",
            "ratio": "",
            "met": target_met(r),
        },
    ]


def format_report(r: dict) -> str:
    verdict = "met" if target_met(r) else "MISSED"
    return "\n".join(
        [
            f"registration benchmark: {r['videos']} quick-preset videos, {r['frames']} frames,"
            " one core",
            f"  baseline: decoding alone            {r['decode_ms']:7.1f} ms/frame",
            f"  decoding + registration             {r['registration_ms']:7.1f} ms/frame"
            f"  (ratio {r['ratio_to_decoding']:.1f} x decoding)",
            f"  registration (smoothing, tracking, fits) {r['registration_only_ms']:7.1f} ms/frame"
            f"  (target {r['target_ms']:.0f}: {verdict})",
        ]
    )
