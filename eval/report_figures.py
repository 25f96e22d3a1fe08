"""The report's pictures (matplotlib, RGB arrays): confusion matrices, accuracy per subject,
a video's posterior against its truth."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gem3d.dataset.schema import EXPRESSIONS
from gem3d.tools.manifold.figure import COLOURS


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _image(fig) -> np.ndarray:
    plt = _pyplot()
    fig.tight_layout()
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return image


def confusion_image(matrices: dict[str, np.ndarray], dpi: int = 100) -> np.ndarray:
    """Row-normalised frame confusion matrices (truth rows, prediction columns), one panel
    per method."""
    plt = _pyplot()
    n = len(matrices)
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 4.0 * rows), dpi=dpi, squeeze=False)
    short = [e[:4] for e in EXPRESSIONS]
    for ax, (name, m) in zip(axes.flat, matrices.items(), strict=False):
        share = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
        ax.imshow(share, vmin=0, vmax=1, cmap="Blues")
        for i in range(6):
            for j in range(6):
                ax.text(j, i, f"{share[i, j]:.2f}", ha="center", va="center", fontsize=7,
                        color="white" if share[i, j] > 0.5 else "black")  # fmt: skip
        ax.set_xticks(range(6), short, fontsize=8)
        ax.set_yticks(range(6), short, fontsize=8)
        ax.set_xlabel("recognised")
        ax.set_ylabel("truth")
        ax.set_title(name, fontsize=10)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    return _image(fig)


def per_subject_image(
    accuracy: dict[str, dict[str, float]], metric: str = "frame accuracy", dpi: int = 100
) -> np.ndarray:
    """Grouped bars: each method's accuracy (method -> subject -> value) per subject."""
    plt = _pyplot()
    methods = list(accuracy)
    subjects = sorted({s for v in accuracy.values() for s in v})
    width = 0.8 / max(len(methods), 1)
    fig, ax = plt.subplots(figsize=(max(7, 0.5 * len(subjects) * len(methods) ** 0.5), 3.4),
                           dpi=dpi)  # fmt: skip
    x = np.arange(len(subjects))
    for k, name in enumerate(methods):
        values = [accuracy[name].get(s, np.nan) for s in subjects]
        ax.bar(x + (k - (len(methods) - 1) / 2) * width, values, width, label=name)
    ax.set_xticks(x, subjects, fontsize=7, rotation=90 if len(subjects) > 20 else 0)
    ax.set_ylim(0, 1)
    ax.set_ylabel(metric)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    return _image(fig)


def posterior_truth_image(
    posterior: np.ndarray, weights: np.ndarray, title: str, dpi: int = 100
) -> np.ndarray:
    """A video's posterior (T, 6) as lines over its ground-truth expression weights (T, 6),
    shaded."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.0), dpi=dpi)
    t = np.arange(len(posterior))
    for k, name in enumerate(EXPRESSIONS):
        if weights[:, k].max() > 0:
            ax.fill_between(t, 0, weights[:, k], color=COLOURS[name], alpha=0.2, lw=0)
        ax.plot(t, posterior[:, k], color=COLOURS[name], label=name, lw=2)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("frame")
    ax.set_ylabel("posterior (lines), truth (shaded)")
    ax.set_title(title, fontsize=10)
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
    return _image(fig)


def chosen_examples(video_ids: Sequence[str], expression_of: dict[str, str], n: int) -> list[str]:
    """Up to `n` videos, as many expressions as possible among them (sorted, deterministic)."""
    chosen, seen = [], set()
    for vid in sorted(video_ids):
        if expression_of.get(vid) not in seen:
            chosen.append(vid)
            seen.add(expression_of.get(vid))
        if len(chosen) == n:
            break
    return chosen
