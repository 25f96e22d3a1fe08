"""A subject's Neutral scans folder, fitted into the neutral every video of the subject starts
from.

Beside its expression folders, a subject of a scans folder may have a ``Neutral`` folder: one
frame or more of its neutral face, in any of the layouts (`gem3d.tools.capture.scans`). It is
not a video of the database. Before any video, the build registers it twice as a video of
its layout is registered (`register_scan_video`), each time keeping the mean of its valid
frames' local shapes, coarse and dense, rigidly aligned (generalised Procrustes,
`consensus.agreed_neutral`: a frame's fit errors average out as the consensus's do) and placed
as its first valid frame:

- alone (from the neutral shape model): every video of the subject starts from this mean, as
  from a neutral fitted by hand, whatever its own first frame shows;
- again, from that mean, as one of the subject's videos: the neutral as the videos' fits see
  it. A fit started from a neutral does not give that neutral back (on the real test scan the
  brows, which the fit follows loosely, move up to 3.4 mm, its other feature points under
  0.5 mm); a video's neutral frame, fitted so, lies close to this one. Each video's derived
  intensity is measured against it (`register.intensity`), and it is the database's
  `/subjects/{s}/neutral`, with that first valid frame's head pose and, textured, its image
  (the editor maps it through each video's camera, so a textured Neutral folder wants the
  videos' camera); ``source: neutral_scan``, ``video`` the folder (``F001/Neutral``),
  ``frame`` that frame.

A subject with a hand-fitted neutral (``--annotations``) keeps that, and its Neutral folder is
not registered; one with a Neutral folder has no consensus. A Neutral folder without a usable
frame stops the build with one line naming it.

Written to the build's shards folder (`FILE`, atomically) so a resumed build starts its
remaining videos from the same neutrals as the finished ones.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gem3d.dataset.atomic import atomic_path
from gem3d.dataset.errors import GemFileError
from gem3d.tools.capture.scans import ScanVideo
from gem3d.tools.register.annotations import Annotations
from gem3d.tools.register.registered import RegisteredVideo

from .consensus import agreed_neutral
from .shards import SubjectNeutral, neutral_from_frame
from .sources import open_source

FILE = "neutral_scans.npz"  # in the shards folder
SOURCE = "neutral_scan"  # the schema's neutral_source of these neutrals


@dataclass(frozen=True)
class ScannedNeutral:
    """A subject's neutral from its Neutral folder: the coarse mesh (V, 3), head frame, its
    videos start from, and the neutral as their fits see it (see the module docstring)."""

    start: np.ndarray
    neutral: SubjectNeutral

    def meshes(self) -> tuple[np.ndarray, np.ndarray]:
        """What `Annotations.neutral_scans` holds of it: the start and the seen neutral."""
        return self.start.astype(np.float64), self.neutral.arrays["coarse"].astype(np.float64)


def neutral_job(
    source_path: str, subject: str, params: object = None, annotations: str | None = None
) -> tuple[str, ScannedNeutral]:
    """One subject's Neutral folder registered twice and averaged (a worker's job: paths in,
    the neutral out); GemFileError naming the folder when it has no usable frame."""
    from gem3d.tools.register.scanned_video import register_scan_video  # heavy: on first use

    with open_source(source_path) as source:
        folder = source.handle.neutral(subject)
        notes = Annotations() if annotations is None else Annotations.read(annotations)
        alone = register_scan_video(source.handle, folder, params, annotations=notes)
        start = aligned_mean(alone, folder).arrays["coarse"].astype(np.float64)
        notes.neutral_scans = {subject: (start, start)}
        again = register_scan_video(source.handle, folder, params, annotations=notes)
    return subject, ScannedNeutral(start.astype(np.float32), aligned_mean(again, folder))


def aligned_mean(reg: RegisteredVideo, folder: ScanVideo) -> SubjectNeutral:
    """A registered Neutral folder's valid frames, aligned and averaged, as its subject's
    neutral (in its first valid frame's place, with its pose and image)."""
    valid = np.flatnonzero(reg.valid)
    if not len(valid):
        raise GemFileError(folder.folder, f"gives {folder.subject} no neutral (no valid frame)")
    frames = [neutral_from_frame(reg, int(t)) for t in valid]
    n = len(frames[0]["coarse"])
    stacked = [np.concatenate([f["coarse"], f["dense"]]).astype(np.float64) for f in frames]
    mean = agreed_neutral(stacked).astype(np.float32)
    arrays = frames[0] | {"coarse": mean[:n], "dense": mean[n:]}
    return SubjectNeutral(arrays, SOURCE, folder.relative, int(valid[0]), scanned=True)


def write_neutral_scans(path: str | os.PathLike, neutrals: dict[str, ScannedNeutral]) -> None:
    """Write the fitted neutrals by subject, atomically (numpy arrays only, no pickles)."""
    subjects = sorted(neutrals)
    arrays: dict[str, np.ndarray] = {"subjects": np.array(subjects, dtype=str)}
    for i, subject in enumerate(subjects):
        neutral = neutrals[subject].neutral
        arrays[f"start_{i}"] = neutrals[subject].start
        arrays[f"folder_{i}"] = np.array(neutral.video, dtype=str)
        arrays[f"frame_{i}"] = np.array(neutral.frame)
        arrays |= {f"{name}_{i}": value for name, value in neutral.arrays.items()}
    with atomic_path(path, overwrite=True) as tmp, open(tmp, "wb") as out:
        np.savez(out, **arrays)


def read_neutral_scans(path: str | os.PathLike) -> dict[str, ScannedNeutral]:
    """The fitted neutrals a build wrote (`write_neutral_scans`)."""
    names = ("coarse", "dense", "texture", "rotation", "translation")
    try:
        with np.load(Path(path)) as data:
            out = {}
            for i, subject in enumerate(data["subjects"].tolist()):
                arrays = {k: data[f"{k}_{i}"] for k in names if f"{k}_{i}" in data.files}
                folder, frame = str(data[f"folder_{i}"]), int(data[f"frame_{i}"])
                neutral = SubjectNeutral(arrays, SOURCE, folder, frame, scanned=True)
                out[subject] = ScannedNeutral(data[f"start_{i}"], neutral)
            return out
    except (OSError, ValueError, KeyError) as exc:
        raise GemFileError(path, f"unreadable neutrals of Neutral folders ({exc})") from None
