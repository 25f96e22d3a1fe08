"""The build benchmark's memory report (gem3d.eval.bench_build): sizes, subsets, the table.

The builds themselves (real registration, minutes) run in `gem3d eval bench build`, not here.
"""

from __future__ import annotations

import h5py
import pytest

from gem3d.dataset import open_file, validate
from gem3d.eval import bench_build

MB = bench_build.MB


def test_database_sizes(example):
    path = example("database")
    sizes = bench_build.database_sizes(path)
    with h5py.File(path, "r") as f:
        videos = f["videos"]
        per_video = {v: bench_build._array_bytes(videos[v]) for v in videos}
        frames = sum(len(videos[v]["flags/valid"]) for v in videos)
    assert sizes["videos"] == len(per_video) and sizes["frames"] == frames
    assert sizes["largest_video_mb"] == pytest.approx(max(per_video.values()) / MB)
    assert sum(per_video.values()) / MB < sizes["database_mb"]  # plus the model, subjects
    assert sizes["file_mb"] == pytest.approx(path.stat().st_size / MB)


def test_keep_videos_is_a_valid_subset(example, tmp_path):
    src = example("captures")
    with open_file(src) as f:
        videos = list(f.videos)
    out = tmp_path / "subset.h5"
    bench_build.keep_videos(src, out, videos[:1])
    assert validate(out) == []
    with open_file(out) as f:
        assert list(f.videos) == videos[:1]


def test_report_shows_the_memory_growth():
    def measured(videos: int, worker_mb: float) -> dict:
        return {
            "videos": videos, "frames": 20 * videos, "database_mb": 10.0 * videos,
            "file_mb": 4.0 * videos, "largest_video_mb": 10.0, "build_process_mb": 190.0,
            "worker_mb": worker_mb, "seconds": 1.0,
        }  # fmt: skip

    r = {
        "preset": "quick", "videos": 24, "frames": 480, "one_worker_s": 200.0,
        "two_workers_s": 110.0, "speedup": 200 / 110, "targets": bench_build.TARGETS,
        "memory": [measured(6, 400.0), measured(24, 402.5)],
    }  # fmt: skip
    report = bench_build.format_report(r)
    assert "growth for a 4.0x larger database: build process +0.0 MB, worker +2.5 MB" in report
    assert "10.0 MB: met" in report
    r["memory"][1]["worker_mb"] = 420.0
    assert "MISSED" in bench_build.format_report(r)
