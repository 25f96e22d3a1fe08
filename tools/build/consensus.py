"""A subject's neutral agreed by its videos, for a build to start each of them from.

Registration starts a video from its reference frame's fit (`register.fit_reference`), whose
errors (chiefly where the jaw sits along the skin) are that video's own and carry into
every frame of it. A subject filmed in several videos shows the same neutral face in each
first frame, so the build first fits every video's reference frame alone
(`register.register_reference`), aligns the fits of each subject rigidly and averages them;
every video of the subject then starts from that consensus as it would from a neutral
fitted by hand. A subject with a single video keeps its own first frame: refitting a video
from its own fit only repeats that fit's errors. A subject with a hand-fitted neutral keeps
that.

Written to the build's shards folder (`consensus.npz`, atomically) so a resumed build starts
its remaining videos from the same neutrals as the finished ones.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from gem3d.dataset.atomic import atomic_path
from gem3d.dataset.errors import GemFileError
from gem3d.tools.face.pose import rigid_align
from gem3d.tools.register.annotations import Annotations

from .sources import open_source

MIN_VIDEOS = 2  # reference fits a subject needs for a consensus
FILE = "consensus.npz"  # in the shards folder

#: ``reference(handle, video_id, params, annotations) -> (V, 3) | None``: a video's reference
#: frame fitted alone (camera frame), None when it has none (`register.register_reference`).
Reference = Callable[..., np.ndarray | None]


def reference_job(
    source_path: str,
    video_id: str,
    reference: Reference,
    params: object = None,
    annotations: str | None = None,
) -> tuple[str, np.ndarray | None]:
    """One video's reference fit (a worker's job: paths in, the small mesh out); a video
    that cannot be registered gives None here and is reported by its registration."""
    with open_source(source_path) as source:
        notes = Annotations.read(annotations) if annotations is not None else None
        try:
            mesh = reference(source.handle, video_id, params, notes)
        except (GemFileError, ValueError):
            mesh = None
    return video_id, mesh


def agreed_neutral(meshes: list[np.ndarray], iterations: int = 3) -> np.ndarray:
    """The mean shape (V, 3) of a subject's reference fits (each (V, 3), any rigid frame):
    generalised Procrustes, every fit aligned rigidly to the mean, in the first fit's frame."""
    mean = np.asarray(meshes[0], np.float64)
    for _ in range(iterations):
        mean = np.mean([rigid_align(np.asarray(m, np.float64), mean) for m in meshes], axis=0)
    return mean


def subject_consensus(
    fits: dict[str, np.ndarray | None],
    subject_of: Callable[[str], str],
    hand_fitted: Iterable[str] = (),
) -> dict[str, np.ndarray]:
    """The agreed neutral of every subject with `MIN_VIDEOS` or more reference fits (by
    video id, None where a video has none) and no neutral fitted by hand."""
    by_subject: dict[str, list[np.ndarray]] = {}
    for video_id in sorted(fits):
        if fits[video_id] is not None:
            by_subject.setdefault(subject_of(video_id), []).append(fits[video_id])
    skip = set(hand_fitted)
    return {
        s: agreed_neutral(meshes)
        for s, meshes in sorted(by_subject.items())
        if len(meshes) >= MIN_VIDEOS and s not in skip
    }


def write_consensus(path: str | os.PathLike, neutrals: dict[str, np.ndarray]) -> None:
    """Write the agreed neutrals by subject, atomically (none: an empty file of them)."""
    subjects = sorted(neutrals)
    meshes = np.stack([neutrals[s] for s in subjects]) if subjects else np.zeros((0, 0, 3))
    with atomic_path(path, overwrite=True) as tmp, open(tmp, "wb") as out:
        np.savez(out, subjects=np.array(subjects, dtype=str), meshes=meshes)


def read_consensus(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The agreed neutrals a build wrote (`write_consensus`)."""
    try:
        with np.load(Path(path)) as data:
            return dict(zip(data["subjects"].tolist(), data["meshes"], strict=True))
    except (OSError, ValueError, KeyError) as exc:
        raise GemFileError(path, f"unreadable consensus neutrals ({exc})") from None
