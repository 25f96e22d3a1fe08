"""A fitted mesh's shape error: head pose removed, then rigidly aligned to the truth.

What is left after the alignment is the shape's error, not the pose's; the accuracy report
and the error maps both measure it this way.
"""

from __future__ import annotations

import numpy as np

from gem3d.tools.face.pose import rigid_align
from gem3d.tools.register.registered import RegisteredVideo


def aligned_local(r: RegisteredVideo, resolution: str, frames: np.ndarray) -> np.ndarray:
    """The fitted local meshes (F, V, 3) of `frames`, head pose removed, each rigidly aligned
    to its frame's true mesh: what is left is shape error, not pose error."""
    local = np.einsum(
        "tji,tvj->tvi",
        r.rotation[frames],
        getattr(r, resolution)[frames] - r.translation[frames, None],
    )
    truth = r.ground_truth[resolution][frames]
    return np.stack(
        [
            rigid_align(x.astype(np.float64), y.astype(np.float64))
            for x, y in zip(local, truth, strict=True)
        ]
    )
