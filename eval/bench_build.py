"""Benchmark of `gem3d build`: from raw fields to a database, one worker against two.

The baseline is the same build with one worker, in the same run; the ratio is the speed-up.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import replace
from pathlib import Path

from gem3d.dataset.reader import GemFile
from gem3d.tools import synth
from gem3d.tools.build import build
from gem3d.tools.capture_file import simulate_captures
from gem3d.tools.synth_file import write_subjects

TARGETS = {"speedup": 1.6, "paper_minutes": 15.0}


def run(repeat: int = 1, seed: int = 0, preset: str = "quick") -> dict:
    """Seconds to build the preset's captures with 1 and 2 workers."""
    chosen = replace(synth.PRESETS[preset], probes_per_subject=0)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        write_subjects(folder / "subjects.h5", synth.Plan(chosen, seed))
        simulate_captures(folder / "subjects.h5", folder / "captures.h5")
        with GemFile(folder / "captures.h5") as f:
            frames = sum(v.n_frames for v in f.videos.values())
        seconds = {}
        for workers in (1, 2):
            best = float("inf")
            for k in range(max(1, repeat)):
                out = folder / f"db-{workers}-{k}.h5"
                start = time.perf_counter()
                build(folder / "captures.h5", out, workers_count=workers)
                best = min(best, time.perf_counter() - start)
                out.unlink()
            seconds[workers] = best
    return {
        "preset": preset,
        "videos": chosen.n_subjects * 6,
        "frames": frames,
        "one_worker_s": seconds[1],
        "two_workers_s": seconds[2],
        "speedup": seconds[1] / seconds[2],
        "targets": TARGETS,
    }


def format_report(r: dict) -> str:
    ok = "met" if r["speedup"] >= r["targets"]["speedup"] else "MISSED"
    return "\n".join(
        [
            f"build benchmark: {r['preset']} preset, {r['videos']} videos, {r['frames']} frames"
            " from raw fields",
            f"  baseline: 1 worker   {r['one_worker_s']:8.1f} s",
            f"  2 workers            {r['two_workers_s']:8.1f} s   speed-up {r['speedup']:.2f}"
            f" (target >= {r['targets']['speedup']}: {ok})",
            f"  2 workers, per frame {1000 * r['two_workers_s'] / r['frames']:6.1f} ms",
        ]
    )
