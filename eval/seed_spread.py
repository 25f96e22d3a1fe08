"""The spread of registration scores over several draws (seeds, or databases): per headline
figure its min, max and mean over the draws, and the worst video of them all.

Between two draws of subjects the figures move by more than a tuning step gains, so a figure
means little without its spread.
"""

from __future__ import annotations

import numpy as np

from .registration_score import TARGETS

#: the headline figures spread over draws (the rest of a headline names, or counts)
SPREAD_KEYS = (
    "coarse_rms_mm", "coarse_mouth_p95_mm", "dense_rms_mm", "dense_mouth_p95_mm",
    "coarse_procrustes_rms_mm", "coarse_procrustes_mouth_p95_mm",
    "worst_video_coarse_mouth_p95_mm", "relative_rotation_deg", "absolute_rotation_deg",
)  # fmt: skip


def spread(scores: dict[str, dict]) -> dict:
    """Scores by draw label -> each draw's headline, per figure {min, max, mean}, the worst
    video (coarse mouth p95 in the camera frame) with its draw, and whether every draw met
    each target."""
    figures = {}
    for key in SPREAD_KEYS:
        values = [s["headline"][key] for s in scores.values() if s["headline"][key] is not None]
        figures[key] = (
            {"min": min(values), "max": max(values), "mean": float(np.mean(values))}
            if values
            else None
        )
    worst = max(
        (
            (s["headline"]["worst_video_coarse_mouth_p95_mm"], label, s["headline"]["worst_video"])
            for label, s in scores.items()
            if s["headline"]["worst_video"] is not None
        ),
        default=None,
    )
    return {
        "draws": list(scores),
        "headlines": {label: s["headline"] for label, s in scores.items()},
        "figures": figures,
        "worst_video": None
        if worst is None
        else {"draw": worst[1], "video": worst[2], "coarse_mouth_p95_mm": worst[0]},
        "every_draw_met": {k: all(s["checks"][k] for s in scores.values()) for k in TARGETS},
    }


def format_spread(result: dict) -> str:
    """Each draw's headline figures on a line, then min, max and mean, and the worst video."""
    keys = [k for k in SPREAD_KEYS if result["figures"][k] is not None]
    short = {k: k.removesuffix("_mm").removesuffix("_deg") for k in keys}
    lines = [
        "spread over draws (camera frame unless procrustes; mm, rotation deg)",
        f"{'draw':12s}" + "".join(f" {short[k][:12]:>12s}" for k in keys),
    ]
    for label, headline in result["headlines"].items():
        lines.append(f"{label:12s}" + "".join(f" {headline[k]:12.3f}" for k in keys))
    for stat in ("min", "max", "mean"):
        lines.append(f"{stat:12s}" + "".join(f" {result['figures'][k][stat]:12.3f}" for k in keys))
    worst = result["worst_video"]
    if worst:
        lines.append(
            f"worst video: {worst['video']} of {worst['draw']}, coarse mouth p95"
            f" {worst['coarse_mouth_p95_mm']:.2f} mm"
        )
    missed = [k for k, ok in result["every_draw_met"].items() if not ok]
    lines.append(
        "every draw met every target"
        if not missed
        else f"targets missed on some draw: {', '.join(missed)}"
    )
    return "\n".join(lines)
