"""The generalized manifold drawn as in the paper's Fig. 1: embedded training frames on three
of the six axes, one colour per expression."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gem3d.dataset.schema import EXPRESSIONS

from .training import TrainedManifold

# the paper's colours: anger red, disgust green, fear blue, sad cyan, smile pink, surprise yellow
COLOURS = {
    "anger": "#e41a1c",
    "disgust": "#2ca02c",
    "fear": "#1f4fd8",
    "sadness": "#17becf",
    "happiness": "#f781bf",
    "surprise": "#e6c700",
}


def manifold_image(
    model: TrainedManifold, axes: Sequence[str] = ("anger", "happiness", "surprise"), dpi: int = 110
) -> np.ndarray:
    """An RGB image (H, W, 3) uint8 of the embedded training points on three axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    unknown = [a for a in axes if a not in EXPRESSIONS]
    if len(axes) != 3 or unknown:
        raise ValueError(f"give three axes among {', '.join(EXPRESSIONS)}, not {list(axes)}")
    columns = [EXPRESSIONS.index(a) for a in axes]
    points = model.embedding.embedding_[:, columns]
    fig = plt.figure(figsize=(7, 6), dpi=dpi)
    ax = fig.add_subplot(projection="3d")
    for k, name in enumerate(EXPRESSIONS):
        sel = model.point_expression == k
        ax.scatter(*points[sel].T, s=6, c=COLOURS[name], label=name, depthshade=False)
    ax.set_xlabel(f"d(o; {axes[0]} apex)")
    ax.set_ylabel(f"d(o; {axes[1]} apex)")
    ax.set_zlabel(f"d(o; {axes[2]} apex)")
    ax.set_title(f"generalized expression manifold, {len(points)} training points")
    ax.legend(loc="upper left", fontsize=8, markerscale=2)
    fig.tight_layout()
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return image
