"""Captures files: simulating the scanner on synthetic subjects, and reading raw fields back.

`simulate_captures` films every video of a `subjects` file with the rig: the projector shows
pattern k mod 2 and its complement as the two fields of frame k, the face moves between the
fields (1/60 s apart, interpolated between the 30 fps frames of the ground truth); each frame's
copy of the truth is taken halfway between its fields, where the decoded geometry is. The first
frame's 22 feature points get realistic hand-annotation noise; a copy of the ground truth goes
along for evaluation only.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from gem3d.dataset.errors import GemFileError
from gem3d.dataset.reader import GemFile, Video
from gem3d.dataset.writer import FileWriter, create
from gem3d.tools.face import scene

from .decode import DecodedFrame, Decoder, DecoderParams
from .field_sim import CaptureParams, simulate_fields, srgb_to_linear
from .rig import Rig, default_rig
from .rig_file import add_simulated_session, rig_from_calibration

SESSION = "simulated"
ANNOTATION_SD_PX = 1.8  # per axis, frame pixels: about 2.5 px RMS, as careful hand annotation
# of a whole (interlaced) frame; a frame pixel is half a field row high
FRAME_ROWS_PER_FIELD_ROW = 2.0
BRIGHT_SKIN_SIGNAL = 0.42  # the operator opens the iris until bright skin gives this signal
EXPOSURE_RANGE = (0.3, 2.5)  # what the camera's iris and gain allow, relative to nominal


def operator_exposure(albedo: np.ndarray) -> float:
    """The exposure an operator sets for a subject: its bright skin (95th percentile of the
    albedo's brightest channel, linear) at BRIGHT_SKIN_SIGNAL, clear of saturation."""
    bright = float(np.percentile(srgb_to_linear(albedo).max(axis=2), 95))
    return float(np.clip(BRIGHT_SKIN_SIGNAL / max(bright, 1e-3), *EXPOSURE_RANGE))


@dataclass(frozen=True)
class SimulationOptions:
    """What the simulated scanner does besides the physics in CaptureParams."""

    params: CaptureParams = CaptureParams()
    annotation_sd_px: float = ANNOTATION_SD_PX
    ground_truth: bool = True
    seed: int = 0


def _field_meshes(
    dense: np.ndarray, rotation: np.ndarray, translation: np.ndarray, t: int, fps: float, dt: float
):
    """Camera-frame meshes at the exposures of frame t's two fields (30 fps truth interpolated)."""
    posed = scene.world_to_camera(
        scene.posed(dense[t : t + 2], rotation[t : t + 2], translation[t : t + 2])
    )
    if len(posed) == 1:  # last frame: hold
        return posed[0], posed[0]
    a = dt * fps  # fraction of a frame between the two fields
    return posed[0], (1 - a) * posed[0] + a * posed[1]


def _mid_exposure(
    dense: np.ndarray, rotation: np.ndarray, translation: np.ndarray, fps: float, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Head-frame mesh and pose halfway between frame t's two field exposures, when the
    geometry the decoder reconstructs (the mean of the two fields) was taken: the ground
    truth of frame t. Arrays hold frames t and t + 1 (or t alone, the last frame: held)."""
    if len(dense) == 1:
        return dense[0], rotation[0], translation[0]
    w = 0.5 * dt * fps
    spin = Rotation.from_matrix(rotation[1] @ rotation[0].T).as_rotvec()
    turned = Rotation.from_rotvec(w * spin).as_matrix() @ rotation[0]
    return (1 - w) * dense[0] + w * dense[1], turned, (1 - w) * translation[0] + w * translation[1]


@dataclass(frozen=True)
class _Film:
    """What filming every video needs: the rig, the options, the model's arrays."""

    rig: Rig
    options: SimulationOptions
    faces: np.ndarray  # (Fd, 4) dense quads
    uv: np.ndarray  # (Vd, 2) texture coordinates
    coarse_to_dense: np.ndarray  # (V,)
    features: np.ndarray  # (L,) dense feature-point vertices
    feature_names: list[str]

    def video(
        self, out: FileWriter, video: Video, albedo: np.ndarray, rng: np.random.Generator
    ) -> None:
        """Film one video into `out`, frame by frame."""
        a = video.attrs
        extra = {k: a[k] for k in ("style", "second_expression") if k in a}
        writer = out.add_video(
            video.id, subject=a["subject"], expression=a["expression"], kind=a["kind"],
            fps=a["fps"], session=SESSION, **extra,
        )  # fmt: skip
        params = replace(self.options.params, exposure=operator_exposure(albedo))
        field0 = self.rig.camera_field(0)
        dense, rotation, translation = (
            video["dense"],
            video["pose/rotation"],
            video["pose/translation"],
        )
        n = video.n_frames
        for t in range(n):
            window = slice(t, min(t + 2, n))
            d, R, tr = dense[window].astype(np.float64), rotation[window], translation[window]
            v0, v1 = _field_meshes(d, R, tr, 0, a["fps"], params.field_interval_s)
            reference = 0.5 * (v0 + v1)  # the geometry the decoder reconstructs
            fields = simulate_fields(
                self.rig, (v0, v1), self.faces, uv=self.uv, texture=albedo, frame_index=t,
                params=params, seed=rng,
            )  # fmt: skip
            frame = {"raw_fields": fields}
            if self.options.ground_truth:
                mesh, Rm, tm = _mid_exposure(d, R, tr, a["fps"], params.field_interval_s)
                Rc, tc = scene.pose_to_camera(Rm[None], tm[None])
                frame |= {
                    "ground_truth/coarse": mesh[self.coarse_to_dense],
                    "ground_truth/dense": mesh,
                    "ground_truth/rotation": Rc[0],
                    "ground_truth/translation": tc[0],
                    "ground_truth/intensity": video["labels/intensity"][t],
                    "ground_truth/feature_points": field0.project(reference[self.features]),
                }
            if t == 0:
                annotated = field0.project(reference[self.features])
                noise = rng.normal(0.0, self.options.annotation_sd_px, annotated.shape)
                annotated += noise / [1.0, FRAME_ROWS_PER_FIELD_ROW]  # frame px -> field px
            writer.append(frame)
        writer.write("annotation/names", self.feature_names)
        writer.write("annotation/feature_points", annotated)
        writer.set_attrs("annotation", frame=0, source="simulated hand annotation")


def simulate_captures(
    subjects_path: str | os.PathLike,
    out_path: str | os.PathLike,
    *,
    rig: Rig | None = None,
    options: SimulationOptions = SimulationOptions(),
    videos: list[str] | None = None,
    progress: Callable[[int], None] | None = None,
) -> str:
    """Write a `captures` file filming the subjects' videos; returns its content id."""
    rig = rig or default_rig()
    root = np.random.SeedSequence(options.seed)
    description = f"gem3d simulated captures of {Path(subjects_path).name}"
    with (
        GemFile(subjects_path, ("subjects",)) as src,
        create(out_path, "captures", description=description) as out,
    ):
        film = _Film(
            rig,
            options,
            faces=src["model/dense/faces"].read(),
            uv=src["model/dense/uv"].read(),
            coarse_to_dense=src["model/correspondence/coarse_to_dense"].read(),
            features=src["model/feature_points/dense_index"].read(),
            feature_names=list(src["model/feature_points/names"][()]),
        )
        if src.content_id:  # so a database built from it can name its subjects file
            out.set_attrs("/", source_ids=[src.content_id])
        add_simulated_session(out, SESSION, rig)
        for sid, node in src.subjects.items():
            out.add_subject(sid, sex=node.attrs.get("sex"))
        chosen = list(src.videos) if videos is None else videos
        for vid, seq in zip(chosen, root.spawn(len(chosen)), strict=True):
            if vid not in src.videos:
                raise GemFileError(subjects_path, f"no video {vid!r}", "/videos")
            video = src.video(vid)
            film.video(
                out,
                video,
                src[f"subjects/{video.subject}/texture/albedo"].read(),
                np.random.default_rng(seq),
            )
            if progress:
                progress(1)
    return out.content_id


def session_rig(f: GemFile, session: str) -> Rig:
    """The rig of a capture session, from its stored calibration."""
    if session not in f.sessions:
        raise GemFileError(
            f.path, f"no session {session!r} (the video's calibration is missing)", "/sessions"
        )
    try:
        return rig_from_calibration(f.h5[f"sessions/{session}/calibration"])
    except (KeyError, ValueError) as exc:
        raise GemFileError(
            f.path, f"calibration unusable: {exc}", f"/sessions/{session}/calibration"
        ) from exc


def decode_video(
    f: GemFile, video_id: str, params: DecoderParams | None = None
) -> Iterator[DecodedFrame]:
    """Decode one video of a captures file frame by frame (its raw fields read one at a time).

    Dropped frames (the file's `dropped` flags) reach the decoder as missing frames.
    """
    video = f.video(video_id)
    rig = session_rig(f, video.attrs.get("session", ""))
    if "raw_fields" not in video:
        raise GemFileError(f.path, "no raw fields", f"/videos/{video_id}")
    raw = video["raw_fields"]
    dropped = video["dropped"][()] if "dropped" in video else np.zeros(len(raw), bool)
    try:
        decoder = Decoder(rig, params)
    except ValueError as exc:  # a code this decoder cannot read
        raise GemFileError(f.path, str(exc), f"/sessions/{video.attrs.get('session')}") from exc
    for t in range(len(raw)):
        yield decoder.decode(None if dropped[t] else raw[t], frame_index=t)
