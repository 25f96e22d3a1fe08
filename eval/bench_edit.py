"""Benchmark of expression editing (paper Sec. 5.3): search, transfer back, blend, and
rendering the edited faces, per frame.

A small `--direct` database (the quick preset's durations, 3 subjects) is written in the
run, a model trained with one subject held out, and that subject's sadness video edited with
the likelihoods of sadness and anger swapped wherever any expression's likelihood passes
0.1, so F fires on every frame (the largest of six likelihoods is at least 1/6): the worst
case, since Eq. 7 itself fires only where sadness is read. The editing and the rendering are
timed apart, against recognising the same video (the baseline, in the same run: editing
starts by recognising).

Usage::

    from gem3d.eval import bench_edit
    print(bench_edit.format_report(bench_edit.run()))
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import replace
from pathlib import Path

from gem3d.dataset.reader import GemFile
from gem3d.dataset.schema import EXPRESSIONS
from gem3d.tools.edit.editor import edit_video
from gem3d.tools.edit.mapping import ExpressionMap, swap_map
from gem3d.tools.edit.render import edited_images
from gem3d.tools.manifold.training import train
from gem3d.tools.recognize.recognizer import recognize_video
from gem3d.tools.synth import population
from gem3d.tools.synth.subjects_file import write_direct_database

TARGET_MS = 50.0
PRESET = replace(
    population.PRESETS["quick"], name="bench", n_subjects=3, texture_size=128, probes_per_subject=0
)


def _best(fn, repeat: int):
    best, out = float("inf"), None
    for _ in range(max(1, repeat)):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


def run(repeat: int = 3, seed: int = 0) -> dict:
    """Milliseconds per frame of editing and of rendering, against recognition alone."""
    with tempfile.TemporaryDirectory() as tmp:
        db = Path(tmp) / "direct.h5"
        write_direct_database(db, population.Plan(PRESET, seed))
        with GemFile(db) as f:
            model = train(f, ["S01", "S02"])
            video = "S03_sadness"
            swap = swap_map("sadness=anger", 0.5)
            mapping = ExpressionMap(swap.mix, EXPRESSIONS, 0.1)
            recognise_s, _ = _best(lambda: recognize_video(f, video, model), repeat)
            edit_s, edited = _best(lambda: edit_video(f, video, model, mapping), repeat)
            render_s, _ = _best(
                lambda: edited_images(f, video, edited.dense, edited.changed), repeat
            )
    n = len(edited.fired)
    return {
        "frames": n,
        "fired": int(edited.fired.sum()),
        "recognise_ms": 1000 * recognise_s / n,
        "edit_ms": 1000 * edit_s / n,
        "render_ms": 1000 * render_s / n,
        "total_ms": 1000 * (edit_s + render_s) / n,
        "ratio_to_recognition": edit_s / recognise_s,
        "target_ms": TARGET_MS,
    }


def target_met(r: dict) -> bool:
    """Whether editing and rendering a frame fit in the target time."""
    return r["total_ms"] <= r["target_ms"]


def headline(r: dict) -> list[dict]:
    """Editing a frame (against recognising it alone), and editing plus rendering it."""
    return [
        {
            "figure": "editing (recognition included)",
            "value": f"{r['edit_ms']:.2f} ms/frame",
            "target": "",
            "ratio": f"{r['ratio_to_recognition']:.1f}x vs recognition alone",
            "met": None,
        },
        {
            "figure": "editing + rendering",
            "value": f"{r['total_ms']:.2f} ms/frame",
            "target": f"<= {r['target_ms']:.0f} ms/frame",
            "ratio": "",
            "met": target_met(r),
        },
    ]


def format_report(r: dict) -> str:
    verdict = "met" if target_met(r) else "MISSED"
    return "\n".join(
        [
            f"editing benchmark: a {r['frames']}-frame sadness video, sadness and anger swapped"
            f" (F fired on {r['fired']} frames), model of two subjects",
            f"  baseline: recognition alone      {r['recognise_ms']:7.2f} ms/frame",
            f"  editing (recognition included)   {r['edit_ms']:7.2f} ms/frame (ratio"
            f" {r['ratio_to_recognition']:.1f} x recognition)",
            f"  rendering the edited images      {r['render_ms']:7.2f} ms/frame",
            f"  editing + rendering              {r['total_ms']:7.2f} ms/frame (target"
            f" {r['target_ms']:.0f}: {verdict})",
        ]
    )
