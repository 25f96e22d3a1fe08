"""A fitted mesh's shape error: head pose removed, then rigidly aligned to the truth.

What is left after the alignment is the shape's error, not the pose's; the accuracy report
and the error maps both measure it this way.
"""

from __future__ import annotations

import numpy as np

from gem3d.tools.face.pose import rigid_align
from gem3d.tools.register.registered import RegisteredVideo


def local_meshes(posed: np.ndarray, rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """Posed meshes (F, V, 3) with their head pose removed: R^T (x - t) for every row x."""
    posed = np.asarray(posed, np.float64)
    rotation, translation = np.asarray(rotation, np.float64), np.asarray(translation, np.float64)
    return (posed - translation[:, None]) @ rotation


def aligned_to(local: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Each frame's mesh (F, V, 3) moved by the rigid motion that best fits it to the truth's."""
    truth = np.asarray(truth, np.float64)
    return np.stack([rigid_align(x, y) for x, y in zip(local, truth, strict=True)])


def aligned_local(r: RegisteredVideo, resolution: str, frames: np.ndarray) -> np.ndarray:
    """The fitted local meshes (F, V, 3) of `frames`, head pose removed, each rigidly aligned
    to its frame's true mesh: what is left is shape error, not pose error."""
    local = local_meshes(getattr(r, resolution)[frames], r.rotation[frames], r.translation[frames])
    return aligned_to(local, r.ground_truth[resolution][frames])
