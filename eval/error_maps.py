"""Where on the face a registration errs: per video, the fitted dense mesh at the apex, its
shape error there (Procrustes-aligned), its shape error's RMS over the scored frames, and its
RMS error in the camera frame without alignment (pose errors count), coloured on the true face
(the figures of `gem3d eval accuracy registration --figures DIR`)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib import colormaps

from gem3d.tools.face.topology import generic_model
from gem3d.tools.register.registered import RegisteredVideo
from gem3d.tools.synth.preview import TILE, face_tile, label_sheet

from .aligned_error import aligned_to, local_meshes

ERROR_SCALE_MM = 8.0  # the colour scale's top: errors beyond it saturate
COLUMNS = (
    "fit at apex",
    "error at apex",
    "RMS error over frames",
    "RMS, camera frame",
    f"error 0-{ERROR_SCALE_MM:g} mm",
)


def error_colours(errors: np.ndarray) -> np.ndarray:
    """Colours (V, 3) in 0..1 of per-vertex errors (V,) mm, on the turbo scale."""
    return colormaps["turbo"](np.clip(errors / ERROR_SCALE_MM, 0, 1))[:, :3]


def _legend() -> np.ndarray:
    """One tile: the colour scale, 0 mm at the bottom to ERROR_SCALE_MM at the top."""
    ramp = error_colours(np.linspace(ERROR_SCALE_MM, 0, TILE[0]))
    tile = np.full((*TILE, 3), 255, np.uint8)
    tile[:, TILE[1] // 2 - 15 : TILE[1] // 2 + 15] = np.round(ramp * 255)[:, None]
    return tile


def error_row(
    dense: np.ndarray,
    rotation: np.ndarray,
    translation: np.ndarray,
    valid: np.ndarray,
    truth: Mapping[str, np.ndarray],
) -> np.ndarray:
    """One video's row of tiles (TILE[0], 5 TILE[1], 3) uint8 from its posed dense meshes
    (T, Vd, 3), head pose and flags, and its truth (dense local, rotation, translation,
    intensity): the apex is the scored frame of highest true intensity."""
    faces = generic_model().dense_faces
    frames = np.flatnonzero(valid)
    true_local = np.asarray(truth["dense"], np.float64)[frames]
    fitted = aligned_to(
        local_meshes(dense[frames], rotation[frames], translation[frames]), true_local
    )
    errors = np.linalg.norm(fitted - true_local, axis=2)
    true_r = np.asarray(truth["rotation"], np.float64)[frames]
    true_posed = (
        true_local @ true_r.transpose(0, 2, 1) + np.asarray(truth["translation"])[frames, None]
    )
    camera = np.linalg.norm(np.asarray(dense, np.float64)[frames] - true_posed, axis=2)
    apex = int(np.argmax(np.asarray(truth["intensity"])[frames]))
    rms = np.sqrt((errors**2).mean(axis=0))
    camera_rms = np.sqrt((camera**2).mean(axis=0))
    return np.concatenate(
        [
            face_tile(fitted[apex], faces),
            face_tile(true_local[apex], faces, colors=error_colours(errors[apex])),
            face_tile(true_local[apex], faces, colors=error_colours(rms)),
            face_tile(true_local[apex], faces, colors=error_colours(camera_rms)),
            _legend(),
        ],
        axis=1,
    )


def labelled_sheet(rows: list[np.ndarray], names: list[str]) -> np.ndarray:
    """Rows of `error_row` stacked into one figure (H, W, 3) uint8, with the videos' names."""
    return label_sheet(np.concatenate(rows, axis=0), names, COLUMNS)


def error_sheet(videos: list[RegisteredVideo]) -> np.ndarray:
    """The figure (H, W, 3) uint8: one row per video (with its truth copied along)."""
    rows = [error_row(r.dense, r.rotation, r.translation, r.valid, r.ground_truth) for r in videos]
    return labelled_sheet(rows, [r.video_id for r in videos])
