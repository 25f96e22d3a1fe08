"""Benchmark of the database layer: streaming a video through gem3d vs bare h5py.

The baseline writes and reads the same arrays with h5py directly (same chunking, filters
and frame-by-frame access), so the ratio is the cost of the schema-driven API.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from gem3d.dataset.example import example_model
from gem3d.dataset.reader import GemFile
from gem3d.dataset.writer import create


def _frames(n_frames: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    return [
        {
            "texture": rng.integers(0, 256, (240, 640, 3), dtype=np.uint8),
            "coarse": rng.normal(size=(268, 3)).astype(np.float32),
            "dense": rng.normal(size=(4856, 3)).astype(np.float32),
        }
        for _ in range(n_frames)
    ]


def _write_gem3d(path: Path, frames: list[dict]) -> None:
    with create(path, "database") as out:
        out.set_model(example_model(), name="bench")
        out.add_subject("S01")
        video = out.add_video("V", subject="S01", expression="anger")
        for frame in frames:
            video.append(frame)


def _write_h5py(path: Path, frames: list[dict]) -> None:
    with h5py.File(path, "w", libver=("earliest", "v110")) as f:
        g = f.create_group("videos/V")
        for key, value in frames[0].items():
            gz = (
                {}
                if key == "texture"
                else {"compression": "gzip", "compression_opts": 4, "shuffle": True}
            )
            g.create_dataset(
                key,
                shape=(0, *value.shape),
                maxshape=(None, *value.shape),
                dtype=value.dtype,
                chunks=(1, *value.shape),
                fletcher32=True,
                **gz,
            )
        for t, frame in enumerate(frames):
            for key, value in frame.items():
                g[key].resize(t + 1, axis=0)
                g[key][t] = value


def _read_gem3d(path: Path) -> None:
    with GemFile(path) as f:
        video = f.video("V")
        for t in range(video.n_frames):
            video.frame(t)


def _read_h5py(path: Path) -> None:
    with h5py.File(path, "r") as f:
        g = f["videos/V"]
        for t in range(g["coarse"].shape[0]):
            for key in g:
                g[key][t]


def _best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def run(repeat: int = 5, n_frames: int = 72, seed: int = 0) -> dict:
    """Median seconds to write and read one video of n_frames, gem3d vs h5py."""
    frames = _frames(n_frames, seed)
    with tempfile.TemporaryDirectory() as tmp:
        a, b = Path(tmp) / "gem3d.h5", Path(tmp) / "h5py.h5"

        def write_a() -> None:
            a.unlink(missing_ok=True)
            _write_gem3d(a, frames)

        def write_b() -> None:
            b.unlink(missing_ok=True)
            _write_h5py(b, frames)

        result = {
            "frames": n_frames,
            "write_gem3d_s": _best(write_a, repeat),
            "write_h5py_s": _best(write_b, repeat),
            "read_gem3d_s": _best(lambda: _read_gem3d(a), repeat),
            "read_h5py_s": _best(lambda: _read_h5py(b), repeat),
        }
    result["write_ratio"] = result["write_gem3d_s"] / result["write_h5py_s"]
    result["read_ratio"] = result["read_gem3d_s"] / result["read_h5py_s"]
    return result


def headline(r: dict) -> list[dict]:
    """Writing and reading a frame through gem3d, against bare h5py (no targets)."""
    ms = 1000 / r["frames"]
    return [
        {
            "figure": f"{step} a frame, gem3d",
            "value": f"{r[f'{step}_gem3d_s'] * ms:.2f} ms/frame",
            "target": "",
            "ratio": f"{r[f'{step}_ratio']:.2f}x vs bare h5py",
            "met": None,
        }
        for step in ("write", "read")
    ]


def format_report(r: dict) -> str:
    ms = 1000 / r["frames"]
    return "\n".join(
        [
            f"dataset benchmark: one video of {r['frames']} frames (texture, coarse, dense)",
            f"write  gem3d {r['write_gem3d_s'] * ms:7.2f} ms/frame"
            f"   h5py {r['write_h5py_s'] * ms:7.2f} ms/frame   ratio {r['write_ratio']:.2f}"
            " (gem3d includes the content id and cached schema)",
            f"read   gem3d {r['read_gem3d_s'] * ms:7.2f} ms/frame"
            f"   h5py {r['read_h5py_s'] * ms:7.2f} ms/frame   ratio {r['read_ratio']:.2f}",
        ]
    )
