"""The input of training: each frame's local deformation, read from a database by video.

A registered frame's meshes are in the camera frame; with its head pose removed they are in
the subject's head frame, where they deform the subject's neutral meshes
(`/subjects/{s}/neutral`, the same neutral for every stage).
"""

from __future__ import annotations

import numpy as np

from gem3d.dataset.errors import GemFileError
from gem3d.dataset.reader import GemFile, Video

RESOLUTIONS = ("coarse", "dense")


def _finite(array: np.ndarray, where: str, path: str, source: object) -> np.ndarray:
    if not np.isfinite(array).all():
        raise GemFileError(source, f"non-finite values in the {where}", path)
    return array


def local_meshes(
    video: Video, resolution: str = "coarse", frames: slice | np.ndarray | None = None
) -> np.ndarray:
    """The video's meshes (T, V, 3) with the head pose removed: ``R' (X - t)``, head frame."""
    if resolution not in RESOLUTIONS:
        raise ValueError(f"resolution must be one of {RESOLUTIONS}, not {resolution!r}")
    pick = slice(None) if frames is None else frames
    X = np.asarray(video[resolution][pick], np.float64)
    R = np.asarray(video["pose/rotation"][pick], np.float64)
    t = np.asarray(video["pose/translation"][pick], np.float64)
    local = np.einsum("tvj,tji->tvi", X - t[:, None], R)
    return _finite(local, f"{resolution} meshes or head pose", video.path, video._g.file.filename)


def neutral_meshes(f: GemFile, subject: str) -> tuple[np.ndarray, np.ndarray]:
    """A subject's neutral coarse (V, 3) and dense (Vd, 3) meshes, head frame."""
    path = f"subjects/{subject}/neutral"
    if path not in f.h5:
        raise GemFileError(f.path, f"subject {subject!r} has no neutral meshes", f"/{path}")
    node = f[path]
    coarse, dense = (np.asarray(node.array(r), np.float64) for r in RESOLUTIONS)
    return (
        _finite(coarse, "neutral coarse mesh", f"/{path}/coarse", f.path),
        _finite(dense, "neutral dense mesh", f"/{path}/dense", f.path),
    )
