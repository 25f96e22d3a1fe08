"""Fit quality of a database of scans without ground truth: the residuals each scanned frame
keeps against its own scan and landmarks (``/videos/{video}/residuals``, written by the build:
`gem3d.tools.register.scan_residuals`), per video and overall.

Per video, over its valid frames that have them: the mean of each frame's figure, and the
worst frame's dense p95 and landmark max. Overall: the same over every such frame of every
video (frame-weighted). Videos with no residuals (captured, or scans already in the model's
topology: the registered layout, whose scans are the fit) are listed as such.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gem3d.dataset.reader import GemFile, Video

#: The figures of a row: (key, residuals dataset, how frames combine), in report order.
FIGURES = (
    ("dense_median_mm", "dense_to_scan_median", "mean"),
    ("dense_p95_mm", "dense_to_scan_p95", "mean"),
    ("dense_p95_worst_mm", "dense_to_scan_p95", "max"),
    ("dense_on_scan", "dense_to_scan_on_scan", "mean"),
    ("coarse_median_mm", "coarse_to_scan_median", "mean"),
    ("coarse_p95_mm", "coarse_to_scan_p95", "mean"),
    ("coarse_on_scan", "coarse_to_scan_on_scan", "mean"),
    ("landmarks_median_mm", "landmarks_median", "mean"),
    ("landmarks_max_mm", "landmarks_max", "max"),
)


def _frames(video: Video) -> dict[str, np.ndarray] | None:
    """A video's residuals of its valid frames, by dataset name; None when it has none."""
    if "residuals" not in video:
        return None
    valid = video["flags/valid"].read().astype(bool)
    return {k: video[f"residuals/{k}"].read().astype(np.float64)[valid] for k in video["residuals"]}


def _row(frames: dict[str, np.ndarray]) -> dict:
    """The figures of some frames' residuals (NaN where no frame has the figure)."""
    row: dict = {"frames": int(np.isfinite(frames["dense_to_scan_median"]).sum())}
    for key, name, how in FIGURES:
        values = frames.get(name, np.zeros(0))
        values = values[np.isfinite(values)]
        row[key] = float(getattr(np, how)(values)) if len(values) else None
    return row


def score_residuals(path: Path) -> dict:
    """One database's residual figures: per video (``rows``), ``overall``, and the videos
    without residuals (``without``: video -> why); ValueError when no video has any."""
    rows, without, pooled = [], {}, []
    with GemFile(path, ("database",)) as db:
        for vid in sorted(db.videos):
            video = db.video(vid)
            frames = _frames(video)
            if frames is None:
                layout = video.attrs.get("scan_layout")
                without[vid] = (
                    f"{layout} scans: the scans are the fit"
                    if layout == ("registered")
                    else (f"{layout} scans" if layout else "not scanned")
                )
                continue
            n = len(video["flags/valid"].read())
            rows.append({"video": vid, "layout": video.attrs.get("scan_layout"),
                         "total_frames": n, **_row(frames)})  # fmt: skip
            pooled.append(frames)
    if not rows:
        raise ValueError(f"{path}: no video has fit residuals (a database of scans built with "
                         "the textured or landmarks layout has them)")  # fmt: skip
    keys = {k for f in pooled for k in f}
    merged = {k: np.concatenate([f.get(k, np.full(len(f["dense_to_scan_median"]), np.nan))
                                 for f in pooled]) for k in keys}  # fmt: skip
    overall = {"total_frames": int(sum(r["total_frames"] for r in rows)), **_row(merged)}
    return {"database": str(path), "rows": rows, "overall": overall, "without": without}


def _cell(value: float | None, spec: str) -> str:
    return format(value, spec) if value is not None else "-".rjust(int(spec.split(".")[0]))


def format_residuals(result: dict) -> str:
    """The text report of `score_residuals`."""
    columns = ("d med", "d p95", "d worst", "d on", "c med", "c p95", "c on", "lmk med", "lmk max")
    lines = [
        f"fit residuals of scanned videos (no ground truth needed): {result['database']}",
        "mm: each fitted vertex to its scan's surface (over a hole or past the scan's edge:"
        " not measured; 'on': share measured),",
        "each given landmark to its feature vertex; per video the mean of its valid frames'"
        " figures ('worst', 'lmk max': the worst frame's)",
        "",
        f"{'video':20s} {'layout':10s} {'frames/all':>10s}" + "".join(f" {c:>7s}" for c in columns),
    ]

    def line(name: str, layout: str, r: dict) -> str:
        cells = [_cell(r[k], "7.3f" if k.endswith("on_scan") else "7.2f") for k, *_ in FIGURES]
        frames = f"{r['frames']}/{r['total_frames']}"
        return f"{name:20s} {layout:10s} {frames:>10s} " + " ".join(cells)

    lines += [line(r["video"], r["layout"] or "", r) for r in result["rows"]]
    lines.append(line("all", "", result["overall"]))
    if result["without"]:
        lines += ["", "without residuals:"]
        lines += [f"  {vid}: {why}" for vid, why in result["without"].items()]
    return "\n".join(lines)
