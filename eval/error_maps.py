"""Where on the face a registration errs: per video, the fitted dense mesh at the apex, its
error there and its RMS error over the scored frames, coloured on the true face (a figure of
`gem3d eval accuracy registration --figures DIR`)."""

from __future__ import annotations

import numpy as np
from matplotlib import colormaps

from gem3d.tools.face.topology import generic_model
from gem3d.tools.register.registered import RegisteredVideo
from gem3d.tools.synth.preview import TILE, face_tile, label_sheet

from .aligned_error import aligned_local

ERROR_SCALE_MM = 8.0  # the colour scale's top: errors beyond it saturate
COLUMNS = (
    "fit at apex",
    "error at apex",
    "RMS error over frames",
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


def error_sheet(videos: list[RegisteredVideo]) -> np.ndarray:
    """The figure (H, W, 3) uint8: one row per video (with its truth copied along)."""
    faces = generic_model().dense_faces
    rows = []
    for r in videos:
        frames = np.flatnonzero(r.valid)
        fitted = aligned_local(r, "dense", frames)
        truth = r.ground_truth["dense"][frames].astype(np.float64)
        errors = np.linalg.norm(fitted - truth, axis=2)
        apex = int(np.argmax(r.ground_truth["intensity"][frames]))
        rms = np.sqrt((errors**2).mean(axis=0))
        rows.append(
            np.concatenate(
                [
                    face_tile(fitted[apex], faces),
                    face_tile(truth[apex], faces, colors=error_colours(errors[apex])),
                    face_tile(truth[apex], faces, colors=error_colours(rms)),
                    _legend(),
                ],
                axis=1,
            )
        )
    return label_sheet(np.concatenate(rows, axis=0), [r.video_id for r in videos], COLUMNS)
