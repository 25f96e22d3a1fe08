"""The spread of registration scores over several draws (seeds, or databases): per headline
figure its min, max and mean over the draws, and the worst video of them all.

Between two draws of subjects the figures move by more than a tuning step gains, so a figure
means little without its spread.
"""

from __future__ import annotations

import numpy as np

from .registration_score import TARGETS

#: the headline figures spread over draws (the rest of a headline names, or counts), with
#: their column headers
HEADERS = {
    "coarse_rms_mm": "coarse", "coarse_mouth_p95_mm": "c mouth95", "dense_rms_mm": "dense",
    "dense_mouth_p95_mm": "d mouth95", "coarse_procrustes_rms_mm": "c proc",
    "coarse_procrustes_mouth_p95_mm": "c procM95",
    "worst_video_coarse_mouth_p95_mm": "worst cM95", "relative_rotation_deg": "rot rel",
    "absolute_rotation_deg": "rot abs",
}  # fmt: skip
SPREAD_KEYS = tuple(HEADERS)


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
    w = max([8, *(len(label) for label in result["headlines"])])
    lines = [
        "spread over draws (mm, rotation deg): camera frame without alignment unless proc"
        " (Procrustes); c/d coarse/dense, mouth95 the mouth's 95th percentile, worst cM95 the"
        " worst video's coarse mouth95",
        f"{'draw':{w}s}" + "".join(f" {HEADERS[k]:>10s}" for k in keys),
    ]
    for label, headline in result["headlines"].items():
        lines.append(f"{label:{w}s}" + "".join(f" {headline[k]:10.3f}" for k in keys))
    for stat in ("min", "max", "mean"):
        lines.append(f"{stat:{w}s}" + "".join(f" {result['figures'][k][stat]:10.3f}" for k in keys))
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
