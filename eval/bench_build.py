"""Benchmark of `gem3d build`: from raw fields to a database, one worker against two, and the
build's peak memory for two database sizes.

The baseline is the same build with one worker, in the same run; the ratio is the speed-up.
Both run in fresh processes alike (the same imports and JIT compilation to pay).

Memory: every two-worker build runs in a fresh Python process, so that its peak resident
memory is its own: `getrusage(RUSAGE_SELF)` of that process (planning and assembly) and
`getrusage(RUSAGE_CHILDREN)` (the largest of its spawned workers, which register the videos;
they are waited for when the build ends). Both are measured for a database of the first
subject's videos and of all the videos, next to the sizes of the largest video and of the
database: they should not grow with the database (a worker holds one registered video, the
assembly copies shard by shard).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import h5py

from gem3d.dataset.curate import copy_tree, rewrite
from gem3d.dataset.reader import GemFile
from gem3d.tools.build.database import build
from gem3d.tools.capture.captures_file import simulate_captures
from gem3d.tools.synth import population
from gem3d.tools.synth.subjects_file import write_subjects

# memory_growth: how much the peak may grow from the small to the large database, in largest
# videos (the arrays of one registered video)
TARGETS = {"speedup": 1.6, "paper_minutes": 15.0, "memory_growth": 1.0}
MB = 1 << 20
CHILD = (
    "import json, sys\n"
    "from gem3d.eval.bench_build import build_here\n"
    "print(json.dumps(build_here(sys.argv[1], sys.argv[2], int(sys.argv[3]))))\n"
)


def _peak_mb(who: int) -> float:
    import resource

    peak = resource.getrusage(who).ru_maxrss  # KiB on Linux, bytes on macOS
    return peak / (MB if sys.platform == "darwin" else 1024)


def build_here(source: str, output: str, workers: int) -> dict:
    """Build in this (fresh) process: seconds, and peak resident MB of it and of its workers."""
    import resource

    start = time.perf_counter()
    build(source, output, workers_count=workers)
    return {
        "seconds": time.perf_counter() - start,
        "build_process_mb": _peak_mb(resource.RUSAGE_SELF),
        "worker_mb": _peak_mb(resource.RUSAGE_CHILDREN),
    }


def build_in_fresh_process(source: Path, output: Path, workers: int) -> dict:
    """`build_here` in a new Python process (its peaks are the build's alone)."""
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, str(source), str(output), str(workers)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    if proc.returncode != 0:
        raise RuntimeError(f"the measured build failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _array_bytes(group: h5py.Group) -> int:
    """The bytes of the arrays in a group, uncompressed (as held in memory)."""
    sizes: list[int] = []
    group.visititems(
        lambda _, obj: sizes.append(obj.nbytes) if isinstance(obj, h5py.Dataset) else None
    )
    return sum(sizes)


def database_sizes(path: Path) -> dict:
    """Videos, frames, the arrays of the largest video and of the whole database (MB,
    uncompressed), and the file's size on disk (MB)."""
    with h5py.File(path, "r") as f:
        videos = f["videos"]
        return {
            "videos": len(videos),
            "frames": sum(len(v["flags/valid"]) for v in videos.values()),
            "largest_video_mb": max(_array_bytes(v) for v in videos.values()) / MB,
            "database_mb": _array_bytes(f) / MB,
            "file_mb": os.path.getsize(path) / MB,
        }


def keep_videos(captures: Path, out: Path, videos: list[str]) -> None:
    """A copy of a captures file with only `videos`."""

    def edit(f: h5py.File, writer) -> list[str]:
        copy_tree(f, writer.h5, {f"/videos/{v}" for v in f["videos"] if v not in videos})
        return []

    rewrite(captures, out, edit)


def measure_memory(source: Path, output: Path, workers: int = 2) -> dict:
    """A build in a fresh process: its seconds and peaks, and the database's sizes."""
    measured = build_in_fresh_process(source, output, workers) | database_sizes(output)
    output.unlink()
    return measured


def run(repeat: int = 1, seed: int = 0, preset: str = "quick") -> dict:
    """Seconds to build the preset's captures with 1 and 2 workers; peak memory of 2-worker
    builds of the first subject's videos and of all."""
    chosen = replace(population.PRESETS[preset], probes_per_subject=0)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        captures = folder / "captures.h5"
        write_subjects(folder / "subjects.h5", population.Plan(chosen, seed))
        simulate_captures(folder / "subjects.h5", captures)
        with GemFile(captures) as f:
            frames = sum(v.n_frames for v in f.videos.values())
            first = next(iter(f.subjects))
            one_subject = [vid for vid, v in f.videos.items() if v.subject == first]
        # one and two workers alike: each build in a fresh process, timed there; the peaks
        # are the largest of the repetitions
        best = float("inf")
        for k in range(max(1, repeat)):
            out = folder / f"db-1-{k}.h5"
            best = min(best, build_in_fresh_process(captures, out, 1)["seconds"])
            out.unlink()
        runs = [measure_memory(captures, folder / f"db-2-{k}.h5") for k in range(max(1, repeat))]
        peaks = {key: max(r[key] for r in runs) for key in ("build_process_mb", "worker_mb")}
        large = runs[0] | peaks
        small_source = folder / "captures-one-subject.h5"
        keep_videos(captures, small_source, one_subject)
        small = measure_memory(small_source, folder / "db-small.h5")
    two = min(r["seconds"] for r in runs)
    return {
        "preset": preset,
        "videos": chosen.n_subjects * 6,
        "frames": frames,
        "one_worker_s": best,
        "two_workers_s": two,
        "speedup": best / two,
        "memory": [small, large],
        "targets": TARGETS,
    }


def memory_growth(r: dict) -> dict:
    """How much the peaks grow from the small database to the large one, against the size of
    the large database's largest video."""
    small, large = r["memory"]
    return {
        "build_process_mb": large["build_process_mb"] - small["build_process_mb"],
        "worker_mb": large["worker_mb"] - small["worker_mb"],
        "allowed_mb": r["targets"]["memory_growth"] * large["largest_video_mb"],
        "database_ratio": large["database_mb"] / small["database_mb"],
    }


def speedup_met(r: dict) -> bool:
    """Whether two workers beat one by the target speed-up."""
    return r["speedup"] >= r["targets"]["speedup"]


def memory_bounded(g: dict) -> bool:
    """Whether neither peak (of :func:`memory_growth`) grew by more than allowed."""
    return max(g["build_process_mb"], g["worker_mb"]) <= g["allowed_mb"]


def headline(r: dict) -> list[dict]:
    """The 2-worker build time (its speed-up on 1 worker) and the peak memory's growth."""
    g = memory_growth(r)
    return [
        {
            "figure": "build, 2 workers",
            "value": f"{r['two_workers_s']:.1f} s",
            "target": f"speed-up >= {r['targets']['speedup']:g}x",
            "ratio": f"speed-up {r['speedup']:.2f}x vs 1 worker",
            "met": speedup_met(r),
        },
        {
            "figure": "peak memory growth, 2 workers",
            "value": f"{max(g['build_process_mb'], g['worker_mb']):+.1f} MB",
            "target": f"<= {g['allowed_mb']:.1f} MB ({r['targets']['memory_growth']:g} largest"
            " video)",
            "ratio": f"for a {g['database_ratio']:.1f}x larger database than 1 subject's",
            "met": memory_bounded(g),
        },
    ]


def format_report(r: dict) -> str:
    ok = "met" if speedup_met(r) else "MISSED"
    lines = [
        f"build benchmark: {r['preset']} preset, {r['videos']} videos, {r['frames']} frames"
        " from raw fields",
        f"  baseline: 1 worker   {r['one_worker_s']:8.1f} s",
        f"  2 workers            {r['two_workers_s']:8.1f} s   speed-up {r['speedup']:.2f}"
        f" (target >= {r['targets']['speedup']}: {ok})",
        f"  2 workers, per frame {1000 * r['two_workers_s'] / r['frames']:6.1f} ms",
        "  peak resident memory, 2 workers (each build in a fresh process):",
        "    videos  frames  database MB (arrays / file)  largest video MB"
        "  build process MB  largest worker MB",
    ]
    for m in r["memory"]:
        sizes = f"{m['database_mb']:.1f} / {m['file_mb']:.1f}"
        lines.append(
            f"    {m['videos']:6d}  {m['frames']:6d}  {sizes:>27}  {m['largest_video_mb']:16.1f}"
            f"  {m['build_process_mb']:16.1f}  {m['worker_mb']:17.1f}"
        )
    g = memory_growth(r)
    lines.append(
        f"  growth for a {g['database_ratio']:.1f}x larger database: build process "
        f"{g['build_process_mb']:+.1f} MB, worker {g['worker_mb']:+.1f} MB (target <= "
        f"{r['targets']['memory_growth']:g} largest video, {g['allowed_mb']:.1f} MB: "
        f"{'met' if memory_bounded(g) else 'MISSED'})"
    )
    return "\n".join(lines)
