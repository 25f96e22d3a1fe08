"""The posterior of the six expressions over a video's frames, as a picture."""

from __future__ import annotations

import numpy as np

from gem3d.dataset.schema import EXPRESSIONS
from gem3d.tools.manifold.figure import COLOURS


def posterior_image(posterior: np.ndarray, title: str, dpi: int = 110) -> np.ndarray:
    """An RGB image (H, W, 3) uint8 of ``p(S_t | I_0:t)`` (T, 6) against the frame."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.2), dpi=dpi)
    for k, name in enumerate(EXPRESSIONS):
        ax.plot(posterior[:, k], color=COLOURS[name], label=name, lw=2)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("frame")
    ax.set_ylabel("p(S_t | I_0:t)")
    ax.set_title(title)
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
    fig.tight_layout()
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return image
