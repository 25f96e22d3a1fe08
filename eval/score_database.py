"""Score a built database that carries the generator's truth: every video, every frame.

The database is read one video at a time (its meshes, pose, flags and ground truth), scored
and dropped, so a database of any size is scored in the memory of its largest video. Videos
without a `ground_truth` group (a published hidden split, a lab's own scans) are listed as
skipped, not scored. With a figures folder, each expression's videos' error maps
(`error_maps`) are drawn as they are read, one sheet per expression.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from gem3d.dataset.export import write_png
from gem3d.dataset.reader import GemFile

from .error_maps import error_row, labelled_sheet
from .registration_score import RESOLUTIONS, Fit, Regions, ScoredVideo, group_of, score_videos

TRUTH = ("coarse", "dense", "rotation", "translation", "intensity")


def regions_of(f: GemFile) -> Regions:
    """The database's /model/regions: resolution -> region -> vertex indices (none: empty)."""
    found: dict[str, dict[str, np.ndarray]] = {res: {} for res in RESOLUTIONS}
    if "regions" not in f.h5["model"]:
        return found
    group = f.h5["model/regions"]
    for name in sorted(group):
        for res in RESOLUTIONS:
            found[res][name] = group[f"{name}/{res}_index"][()].astype(np.int64)
    return found


def _videos(f: GemFile, skipped: list[str]) -> Iterator[ScoredVideo]:
    for video_id in sorted(f.videos):
        video = f.video(video_id)
        if "ground_truth" not in video or any(f"ground_truth/{k}" not in video for k in TRUTH):
            skipped.append(video_id)
            continue
        fit = Fit(
            coarse=video["coarse"][()],
            dense=video["dense"][()],
            rotation=video["pose/rotation"][()],
            translation=video["pose/translation"][()],
            valid=video["flags/valid"][()].astype(bool),
            reason=video["flags/reason"][()],
        )
        truth = {k: video[f"ground_truth/{k}"][()] for k in TRUTH}
        yield ScoredVideo(video_id, video.attrs, fit, truth)


def _drawing(
    videos: Iterator[ScoredVideo], rows: dict[str, list[tuple[str, np.ndarray]]]
) -> Iterator[ScoredVideo]:
    """The videos passed on, each one's error-map row added to its group's first."""
    for v in videos:
        if v.fit.valid.any():
            row = error_row(v.fit.dense, v.fit.rotation, v.fit.translation, v.fit.valid, v.truth)
            rows.setdefault(group_of(v.attrs), []).append((v.video_id, row))
        yield v


def _write_maps(rows: dict[str, list[tuple[str, np.ndarray]]], folder: Path) -> list[str]:
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for group, named in sorted(rows.items()):
        path = folder / f"registration-errors-{group}.png"
        write_png(path, labelled_sheet([r for _, r in named], [n for n, _ in named]))
        written.append(str(path))
    return written


def score_database(path: str | Path, figures: Path | None = None) -> dict:
    """The database's registration scored against its truth (see `registration_score`); with
    `figures`, its error maps written there, a sheet per expression."""
    skipped: list[str] = []
    maps: dict[str, list[tuple[str, np.ndarray]]] = {}
    with GemFile(path, kinds=("database",)) as f:
        videos = _videos(f, skipped)
        result = score_videos(videos if figures is None else _drawing(videos, maps), regions_of(f))
    if not result["videos"]:
        raise ValueError(f"{path}: no video carries ground truth to score against")
    written = _write_maps(maps, Path(figures)) if figures is not None else []
    return {"database": str(path), **result, "skipped": skipped, "figures": written}
