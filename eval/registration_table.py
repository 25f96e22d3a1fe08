"""The text form of a registration score (`registration_score.score_videos`): readable tables
per video, per expression and pooled, for each mesh, then head rotation and flagged frames,
regions, and the targets."""

from __future__ import annotations

from .registration_score import FORMS, TARGETS

#: (header, form, figure) of a mesh table's columns
MESH_COLUMNS = (
    ("cam", "camera", "rms_mm"),
    ("cam95", "camera", "p95_mm"),
    ("camM", "camera", "mouth_rms_mm"),
    ("camM95", "camera", "mouth_p95_mm"),
    ("local", "local", "rms_mm"),
    ("locM95", "local", "mouth_p95_mm"),
    ("proc", "procrustes", "rms_mm"),
    ("proc95", "procrustes", "p95_mm"),
    ("procM", "procrustes", "mouth_rms_mm"),
    ("procM95", "procrustes", "mouth_p95_mm"),
)
ROTATION_COLUMNS = (
    ("relative", "relative_mean_deg"),
    ("rel max", "relative_max_deg"),
    ("absolute", "absolute_mean_deg"),
    ("abs max", "absolute_max_deg"),
)
LEGEND = (
    "cam: camera frame, no alignment (pose errors count); local: each side's own head pose"
    " removed; proc: Procrustes-aligned per frame; M: mouth region; 95: 95th percentile"
)


def _cell(value: float | None, width: int = 8) -> str:
    return f"{'-':>{width}s}" if value is None else f"{value:{width}.2f}"


def _rows(score: dict) -> list[tuple[str, str, dict]]:
    """(label, group, figures) of every video, every expression, then all pooled."""
    rows = [(r["video"], r["group"], r) for r in score["videos"]]
    rows += [(f"[{g}]", g, s) for g, s in score["expressions"].items()]
    return [*rows, ("[all]", "", score["pooled"])]


def _width(score: dict) -> int:
    """The label column's width: the longest video id's."""
    return max([16, *(len(label) for label, _, _ in _rows(score))])


def mesh_table(score: dict, res: str) -> list[str]:
    """One mesh's errors (mm): a row per video, per expression and pooled."""
    w = _width(score)
    head = f"{'':{w}s} {'group':10s}" + "".join(f" {h:>8s}" for h, _, _ in MESH_COLUMNS)
    lines = [f"{res} mesh (mm)", head]
    for label, group, s in _rows(score):
        cells = "".join(_cell(s[res][form][key]).rjust(9) for _, form, key in MESH_COLUMNS)
        lines.append(f"{label:{w}s} {group:10s}{cells}")
    return lines


def pose_table(score: dict) -> list[str]:
    """Head rotation errors (deg), frames scored and flagged, flagged frames' camera error."""
    w = _width(score)
    head = f"{'':{w}s} {'scored/all':>10s} {'flagged':>7s}" + "".join(
        f" {h:>8s}" for h, _ in ROTATION_COLUMNS
    )
    lines = ["head rotation (deg) and flagged frames", head + "  flagged cam RMS c/d (mm), reasons"]
    for label, _, s in _rows(score):
        frames = f"{s['scored_frames']}/{s['frames']}"
        flagged = s["flagged_camera_rms_mm"]
        reasons = ", ".join(f"{k} {n}" for k, n in s["flagged_reasons"].items())
        lines.append(
            f"{label:{w}s} {frames:>10s} {s['flagged_frames']:7d}"
            + "".join(f" {_cell(s['rotation'][k])}" for _, k in ROTATION_COLUMNS)
            + (f"  {_cell(flagged['coarse'], 0)} / {_cell(flagged['dense'], 0)}, {reasons}"
               if s["flagged_frames"] else "")
        )  # fmt: skip
    return lines


def region_table(score: dict) -> list[str]:
    """Every region's pooled RMS (and camera-frame p95) per mesh and form (mm)."""
    pooled = score["pooled"]
    names = list(pooled["coarse"]["camera"]["regions"])
    columns = [(res, form) for res in ("coarse", "dense") for form in FORMS]
    short = {"camera": "cam", "local": "local", "procrustes": "proc"}
    head = f"{'region':10s}" + "".join(f" {res[0]} {short[form]:>5s}" for res, form in columns)
    head += f" {'c cam95':>8s} {'d cam95':>8s}"
    lines = ["regions, all frames pooled: RMS (mm) per mesh (c, d) and form", head]
    for name in names:
        cells = "".join(
            _cell(pooled[res][form]["regions"][name]["rms_mm"]) for res, form in columns
        )
        p95 = [pooled[res]["camera"]["regions"][name]["p95_mm"] for res in ("coarse", "dense")]
        lines.append(f"{name:10s}{cells} {_cell(p95[0])} {_cell(p95[1])}")
    return lines


def subject_table(score: dict) -> list[str]:
    """Per subject: its head frame's turn against the truth's, relative rotation, camera RMS."""
    lines = [
        "per subject: head rotation against the truth's (deg), coarse camera-frame RMS (mm)",
        f"{'subject':10s} {'videos':>6s} {'absolute':>8s} {'abs max':>8s} {'relative':>8s}"
        f" {'cam RMS':>8s}",
    ]
    for subject, s in score.get("subjects", {}).items():
        lines.append(
            f"{subject:10s} {s['videos']:6d} {_cell(s['absolute_mean_deg'])}"
            f" {_cell(s['absolute_max_deg'])} {_cell(s['relative_mean_deg'])}"
            f" {_cell(s['coarse_camera_rms_mm'])}"
        )
    return lines


def target_lines(score: dict) -> list[str]:
    """The headline figures against issue 26's targets."""
    h, checks = score["headline"], score["checks"]
    lines = [f"targets (camera frame, every video and frame; worst video {h['worst_video']}):"]
    for key, limit in TARGETS.items():
        verdict = "met" if checks[key] else "MISSED"
        lines.append(f"  {key:34s} {_cell(h[key])}  <= {limit:g}  {verdict}")
    return lines


def format_score(score: dict, title: str) -> str:
    """The whole score as text, under `title`."""
    skipped = score.get("skipped") or []
    lines = [title, LEGEND, ""]
    lines += [*mesh_table(score, "coarse"), "", *mesh_table(score, "dense"), ""]
    lines += [*pose_table(score), "", *subject_table(score), "", *region_table(score), ""]
    lines += target_lines(score)
    if skipped:
        lines.append(f"skipped (no ground truth): {', '.join(skipped)}")
    return "\n".join(lines)
