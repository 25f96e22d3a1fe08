"""Score a built database that carries the generator's truth: every video, every frame.

The database is read one video at a time (its meshes, pose, flags and ground truth), scored
and dropped, so a database of any size is scored in the memory of its largest video. Videos
without a `ground_truth` group (a published hidden split, a lab's own scans) are listed as
skipped, not scored.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from gem3d.dataset.reader import GemFile

from .registration_score import RESOLUTIONS, Fit, Regions, ScoredVideo, score_videos

TRUTH = ("coarse", "dense", "rotation", "translation")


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


def score_database(path: str | Path) -> dict:
    """The database's registration scored against its truth (see `registration_score`)."""
    skipped: list[str] = []
    with GemFile(path, kinds=("database",)) as f:
        result = score_videos(_videos(f, skipped), regions_of(f))
    if not result["videos"]:
        raise ValueError(f"{path}: no video carries ground truth to score against")
    return {"database": str(path), **result, "skipped": skipped}
