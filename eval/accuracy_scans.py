"""Accuracy of building a database from scans of other scanners, against the simulator's truth.

Quick-preset subjects (no probe videos) give one basic video per expression in turn
(`one_per_expression`); each layout's scans of those videos are simulated (`gem3d synth
scans`: textured, landmarks, registered), built (`gem3d build`) and scored against the truth
the build copied along (each video's ``ground_truth`` group; nothing before the scoring reads
it). Per video: the coarse and dense vertex error of the local deformation after rigid
alignment to the truth (RMS and 95th percentile, mm; `gem3d.tools.face.pose.rigid_align`), the
head rotation error relative to the first valid frame (degrees), and the correlation of the
derived intensity labels with the true intensity (all frames). Only valid frames are scored
for the meshes and the pose (flagged frames are bridged). Per layout: the mean over its
videos; then the mean over the layouts.

Given built databases (`run_databases`: ``gem3d eval accuracy scans DB``), any database of
scans is scored as it is, ground truth or not: the residuals its scanned frames keep against
their own scans and landmarks (`gem3d.eval.scan_fit_quality`), and, for the videos that carry
the simulator's truth, the errors above.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from gem3d.dataset.reader import GemFile, Video
from gem3d.eval.accuracy_registration import correlation, one_per_expression
from gem3d.eval.aligned_error import local_meshes
from gem3d.eval.registration_score import rotation_angles
from gem3d.eval.scan_fit_quality import format_residuals, score_residuals
from gem3d.tools.build.database import build
from gem3d.tools.capture.scans import LAYOUTS
from gem3d.tools.face.pose import rigid_align
from gem3d.tools.synth import population
from gem3d.tools.synth.scan_sim import ScanParams, simulate_scans
from gem3d.tools.synth.subjects_file import write_subjects

#: The metrics of a row that are averaged (per layout, then over the layouts).
METRICS = (
    "coarse_rms_mm",
    "coarse_p95_mm",
    "dense_rms_mm",
    "rotation_deg",
    "rotation_max_deg",
    "intensity_corr",
)


def score_scanned(video: Video) -> dict:
    """Errors of one built video of a database against the ground truth copied along with it.

    Parameters
    ----------
    video : a database video with a ``ground_truth`` group (coarse, dense, rotation,
        intensity)

    Returns
    -------
    dict : video, layout, frames (scored: valid), total_frames, and the `METRICS`
    """
    valid = video["flags/valid"].read().astype(bool)
    frames = np.flatnonzero(valid)
    if not len(frames):
        raise ValueError(f"{video.id}: no valid frame to score")
    gt = {k: video[f"ground_truth/{k}"].read().astype(np.float64) for k in video["ground_truth"]}
    errors = {}
    for name in ("coarse", "dense"):
        local = local_meshes(video[name].read(), video["pose/rotation"].read(),
                             video["pose/translation"].read())  # fmt: skip
        truth = gt[name]
        errors[name] = np.stack(
            [np.linalg.norm(rigid_align(local[t], truth[t]) - truth[t], axis=1) for t in frames]
        )
    R, ref = video["pose/rotation"].read().astype(np.float64), frames[0]
    true_R = gt["rotation"]
    rotation = rotation_angles(R[frames] @ R[ref].T, true_R[frames] @ true_R[ref].T).tolist()
    corr = correlation(video["labels/intensity"].read(), gt["intensity"])
    c, d = errors["coarse"], errors["dense"]
    return {
        "video": video.id,
        "layout": video.attrs.get("scan_layout"),
        "frames": int(len(frames)),
        "total_frames": int(len(valid)),
        "coarse_rms_mm": float(np.sqrt((c**2).mean())),
        "coarse_p95_mm": float(np.percentile(c, 95)),
        "dense_rms_mm": float(np.sqrt((d**2).mean())),
        "rotation_deg": float(np.mean(rotation)),
        "rotation_max_deg": float(np.max(rotation)),
        "intensity_corr": corr,
    }


def _mean(rows: list[dict]) -> dict:
    out: dict = {k: float(np.mean([r[k] for r in rows])) for k in METRICS}
    out["frames"] = int(sum(r["frames"] for r in rows))
    out["total_frames"] = int(sum(r["total_frames"] for r in rows))
    return out


def score_layout(
    subjects: Path, folder: Path, layout: str, chosen: list[str], scanner: ScanParams, seed: int
) -> dict:
    """Simulate one layout's scans of `chosen` into `folder`, build them and score the build."""
    start = time.perf_counter()
    simulate_scans(subjects, folder, layout=layout, videos=chosen, params=scanner, seed=seed)
    report = build(folder, folder.with_suffix(".h5"))
    with GemFile(report.output, ("database",)) as db:
        rows = [score_scanned(db.video(vid)) for vid in db.videos]
    return {
        "rows": rows,
        "mean": _mean(rows),
        "skipped": dict(report.skipped),
        "flagged": dict(report.flagged),
        "seconds": time.perf_counter() - start,
    }


def run(
    seed: int = 0,
    videos: int = 6,
    subjects: int | None = None,
    scanner: ScanParams | None = None,
    layouts: tuple[str, ...] = LAYOUTS,
) -> dict:
    """Simulate, build and score scans of `videos` quick-preset basic videos (every expression
    in turn) in each layout.

    Parameters
    ----------
    seed : seed of the subjects and of the scans
    videos : videos per layout (the same videos in every layout)
    subjects : number of quick-preset subjects (default: the preset's 4)
    scanner : the simulated scanner (default: `ScanParams()`, 640 x 480)
    layouts : which layouts to score
    """
    scanner = scanner or ScanParams()
    for layout in layouts:
        if layout not in LAYOUTS:
            raise ValueError(f"layout must be one of {', '.join(LAYOUTS)}, not {layout!r}")
    preset = replace(population.PRESETS["quick"], probes_per_subject=0)
    if subjects is not None:
        preset = replace(preset, n_subjects=subjects)
    with tempfile.TemporaryDirectory() as tmp:
        subjects_path = Path(tmp) / "subjects.h5"
        write_subjects(subjects_path, population.Plan(preset, seed))
        with GemFile(subjects_path) as f:
            ids = sorted(f.videos)
            expressions = {v: f.video(v).attrs["expression"] for v in ids}
        chosen = one_per_expression(ids, expressions, videos)
        results = {
            layout: score_layout(subjects_path, Path(tmp) / layout, layout, chosen, scanner, seed)
            for layout in layouts
        }
    means = [r["mean"] for r in results.values()]
    return {
        "seed": seed,
        "subjects": preset.n_subjects,
        "videos": chosen,
        "scanner": asdict(scanner),
        "layouts": results,
        "mean": {k: float(np.mean([m[k] for m in means])) for k in METRICS},
    }


def score_database(path: Path) -> dict:
    """One built database of scans: its fit residuals (`score_residuals`) and, for each
    scanned video with the simulator's truth, `score_scanned` (``truth``; empty without)."""
    result = score_residuals(path)
    with GemFile(path, ("database",)) as db:
        videos = [db.video(vid) for vid in sorted(db.videos)]
        result["truth"] = [
            score_scanned(v) for v in videos if "ground_truth" in v and v.attrs.get("scanned")
        ]
    return result


def run_databases(databases: list[Path]) -> dict:
    """Built databases of scans scored as they are (`score_database`): one database's result,
    or ``{"databases": {path: result}}`` for several."""
    scores = {str(p): score_database(Path(p)) for p in databases}
    return next(iter(scores.values())) if len(scores) == 1 else {"databases": scores}


def _format_database(result: dict) -> str:
    lines = [format_residuals(result)]
    if result["truth"]:
        lines += ["", "against the ground truth the build copied along (mm after rigid alignment):"]
        lines.append(f"{'video':20s} {'frames/all':>10s} {'coarse':>7s} {'c p95':>7s} "
                     f"{'dense':>7s} {'rot deg':>7s} {'int corr':>8s}")  # fmt: skip
        lines += [
            f"{r['video']:20s} {r['frames']:>4d}/{r['total_frames']:<5d} {r['coarse_rms_mm']:7.2f}"
            f" {r['coarse_p95_mm']:7.2f} {r['dense_rms_mm']:7.2f} {r['rotation_deg']:7.2f}"
            f" {r['intensity_corr']:8.3f}"
            for r in result["truth"]
        ]
    return "\n".join(lines)


def format_report(result: dict) -> str:
    """The text report of `run` (simulated scans) or of `run_databases`."""
    if "databases" in result:
        return "\n\n".join(_format_database(r) for r in result["databases"].values())
    if "database" in result:
        return _format_database(result)
    s = result["scanner"]
    lines = [
        f"scan build accuracy on quick-preset subjects, seed {result['seed']}:"
        f" {len(result['videos'])} videos per layout, scanner {s['width']}x{s['height']} px"
        f" (focal {s['focal_px']:g} px), errors in mm after rigid alignment",
        "",
        "{:11s} {:16s} {:>10s} {:>7s} {:>7s} {:>7s} {:>7s} {:>7s} {:>8s}".format(
            "layout",
            "video",
            "frames/all",
            "coarse",
            "c p95",
            "dense",
            "rot deg",
            "rot max",
            "int corr",
        ),  # fmt: skip
    ]

    def line(layout: str, name: str, r: dict) -> str:
        frames = f"{r['frames']}/{r['total_frames']}" if "frames" in r else ""
        return (
            f"{layout:11s} {name:16s} {frames:>10s} {r['coarse_rms_mm']:7.2f}"
            f" {r['coarse_p95_mm']:7.2f} {r['dense_rms_mm']:7.2f} {r['rotation_deg']:7.2f}"
            f" {r['rotation_max_deg']:7.2f} {r['intensity_corr']:8.3f}"
        )

    notes = []
    for layout, res in result["layouts"].items():
        lines += [line(layout, r["video"], r) for r in res["rows"]]
        lines.append(line(layout, "mean", res["mean"]))
        lines.append("")
        flagged = ", ".join(f"{k} {n}" for k, n in res["flagged"].items()) or "none"
        skipped = f", skipped {', '.join(res['skipped'])}" if res["skipped"] else ""
        notes.append(f"  {layout}: flagged frames {flagged}{skipped}; {res['seconds']:.0f} s")
    lines.append(line("all", "mean of layouts", result["mean"]))
    lines += ["", "simulate + build per layout:", *notes]
    return "\n".join(lines)
