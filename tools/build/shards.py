"""Shards: one registered video as a small, complete `database` file of its own.

A build writes each finished video to `<DB>.shards/<video>.h5` (atomically: a shard exists
only if complete) and assembles the database from the shards. A shard holds the generic model,
the video's session (none for scans), its subject with a neutral from this video's frame 0
(or the one fitted from the subject's Neutral scans folder, `neutral_scans`), an empty /splits
and the video itself, so it passes `gem3d.dataset.validate` on its own.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gem3d.dataset.writer import FileWriter, VideoWriter, create
from gem3d.tools.face.topology import generic_model
from gem3d.tools.register.registered import RegisteredVideo
from gem3d.tools.synth.subjects_file import MODEL_NAME, model_tree

from .sources import Source, as_source

SUFFIX = ".shards"
RESERVED = ("subject", "expression", "kind", "fps")


def shard_folder(database: str | os.PathLike) -> Path:
    """The shards folder of a database path: `<DB>.shards` beside it."""
    database = Path(database)
    return database.with_name(database.name + SUFFIX)


def shard_path(folder: str | os.PathLike, video_id: str) -> Path:
    """Where the shard of one video goes."""
    return Path(folder) / f"{video_id}.h5"


def neutral_from_frame(reg: RegisteredVideo, t: int = 0) -> dict[str, np.ndarray]:
    """Frame t of a registered video as a neutral: meshes in the head frame, texture, pose.

    Returns
    -------
    dict with 'coarse' (V, 3) and 'dense' (Vd, 3) float32 in the head frame
    (``R^T (X - t)``), 'texture' (Hf, Wf, 3) uint8 (when the video has images),
    'rotation' (3, 3), 'translation' (3,).
    """
    rotation = np.asarray(reg.rotation[t], np.float64)
    translation = np.asarray(reg.translation[t], np.float64)

    def local(x: np.ndarray) -> np.ndarray:
        return ((np.asarray(x, np.float64) - translation) @ rotation).astype(np.float32)

    out = {
        "coarse": local(reg.coarse[t]),
        "dense": local(reg.dense[t]),
        "texture": None if reg.texture is None else np.asarray(reg.texture[t]),
        "rotation": rotation.astype(np.float32),
        "translation": translation.astype(np.float32),
    }
    return {k: v for k, v in out.items() if v is not None}


@dataclass(frozen=True)
class SubjectNeutral:
    """What `/subjects/<subject>/neutral` holds: the arrays of `neutral_from_frame`, and the
    attributes saying where they come from (the schema's `neutral_source`, the video or
    folder and frame, whether it was scanned)."""

    arrays: dict[str, np.ndarray]
    source: str
    video: str
    frame: int
    scanned: bool


def frame_neutral(reg: RegisteredVideo) -> SubjectNeutral:
    """The video's registered first frame as its subject's neutral (annotated: its fit
    started from the subject's neutral mesh fitted by hand)."""
    scanned = bool(reg.attrs.get("scanned"))
    return SubjectNeutral(neutral_from_frame(reg, 0), reg.neutral_source, reg.video_id, 0, scanned)


def write_neutral(out: FileWriter, subject: str, neutral: SubjectNeutral) -> None:
    """`/subjects/<subject>/neutral` from `neutral`."""
    base = f"/subjects/{subject}/neutral"
    for name, value in neutral.arrays.items():
        out.write(f"{base}/{name}", value)
    out.set_attrs(
        base, source=neutral.source, video=neutral.video, frame=neutral.frame,
        scanned=True if neutral.scanned else None,
    )  # fmt: skip


def stream_video(
    video: VideoWriter, reg: RegisteredVideo, progress: Callable[[int], None] | None = None
) -> None:
    """Write a registered video's per-frame arrays frame by frame, then its labels (texture,
    range, tracked points and landmarks where the video has them; range points without
    pixels, a scanned video without a camera, mark the range group ``no_camera``)."""
    truth = reg.ground_truth or {}
    for t in range(reg.n_frames):
        frame: dict[str, Any] = {}
        if reg.texture is not None:
            frame["texture"] = reg.texture[t]
        if reg.range_points is not None:
            rows = {"points": np.asarray(reg.range_points[t], np.float32).reshape(-1, 3)}
            if reg.range_pixels is not None:
                rows["pixels"] = np.asarray(reg.range_pixels[t], np.float32).reshape(-1, 2)
            frame["range"] = rows
        if reg.feature_points is not None:
            frame["feature_points"] = reg.feature_points[t]
        if reg.landmarks is not None:
            frame["landmarks"] = reg.landmarks[t]
        frame |= {
            "coarse": reg.coarse[t],
            "dense": reg.dense[t],
            "pose/rotation": reg.rotation[t],
            "pose/translation": reg.translation[t],
            "flags/valid": bool(reg.valid[t]),
            "flags/reason": np.uint8(reg.reason[t]),
        }
        frame |= {f"ground_truth/{name}": value[t] for name, value in truth.items()}
        frame |= {f"residuals/{name}": value[t] for name, value in (reg.residuals or {}).items()}
        video.append(frame)
        if progress:
            progress(1)
    if reg.range_points is not None and reg.range_pixels is None:
        video.set_attrs("range", no_camera=True)  # a scanned video's scans, no camera
    for name, value in (reg.camera or {}).items():
        video.write(f"camera/{name}", value)
    video.write("labels/intensity", np.asarray(reg.intensity, np.float32))
    video.set_attrs("labels", source=reg.intensity_source, apex_frame=int(reg.apex_frame))


def write_shard(
    path: str | os.PathLike,
    source: Source | Any,
    reg: RegisteredVideo,
    *,
    progress: Callable[[int], None] | None = None,
    neutral: SubjectNeutral | None = None,
) -> str:
    """Write one registered video as a valid `database` file at `path`; returns its content id.

    Parameters
    ----------
    path : the shard file (written to a temporary file, renamed into place when complete)
    source : where the video comes from (for its session and subject): an open source
        (`gem3d.tools.build.sources`), captures `GemFile` or `ScanFolder`
    reg : the registered video
    progress : called with 1 after each frame written
    neutral : the subject's neutral, when not the video's frame 0 (`frame_neutral`)
    """
    source = as_source(source)
    attrs = dict(reg.attrs)
    subject, session = attrs["subject"], attrs.get("session")
    with create(path, "database", description=f"gem3d build shard of {reg.video_id}") as out:
        out.set_model(model_tree(generic_model()), name=MODEL_NAME)
        sessions = out.h5.require_group("sessions")
        if session is not None:
            source.copy_session(session, sessions)
        out.add_subject(subject, sex=source.sex(subject))
        write_neutral(out, subject, neutral or frame_neutral(reg))
        out.require_splits()
        video = out.add_video(
            reg.video_id,
            subject=subject,
            expression=attrs.get("expression"),
            kind=attrs.get("kind", "basic"),
            fps=float(attrs.get("fps", 30.0)),
            **{k: v for k, v in attrs.items() if k not in RESERVED},
        )
        stream_video(video, reg, progress)
    return out.content_id
