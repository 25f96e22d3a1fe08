"""Registration scored against the generator's truth, the same way for a built database and for
videos registered in the eval: per video, then pooled by expression and over everything.

Three errors per vertex, each for the coarse and the dense mesh:

- ``camera``: the fitted (posed) mesh against the truth posed by the true head pose, no
  alignment: |X - (R* X*_local + t*)|. Pose errors count; this is what a user of the
  database gets.
- ``local``: each side's own head pose removed, local against local:
  |R^T (X - t) - X*_local|. A constant tilt of the database's head frame counts.
- ``procrustes``: the local mesh rigidly aligned to the truth's, frame by frame: shape error.

Only the frames the database flags valid are scored; flagged frames are counted by reason and
their camera-frame error reported apart. Head rotation error is given relative to the first
scored frame, angle(R_t R_0^T, R*_t R*_0^T), and absolute, angle(R_t, R*_t).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from gem3d.dataset.schema import current_schema

from .aligned_error import aligned_to, local_meshes
from .error_pool import ErrorPool

RESOLUTIONS = ("coarse", "dense")
FORMS = ("camera", "local", "procrustes")
ALL = "all"  # the pool of every vertex, beside the named regions
MOUTH = "mouth"
PERCENTILE = 95
#: region name -> vertex indices, per resolution
Regions = Mapping[str, Mapping[str, np.ndarray]]
#: issue 26's targets over every video and frame (camera frame, no alignment): figure -> max
TARGETS = {
    "coarse_rms_mm": 1.5,
    "coarse_mouth_p95_mm": 3.0,
    "dense_rms_mm": 1.6,
    "dense_mouth_p95_mm": 3.5,
    "worst_video_coarse_mouth_p95_mm": 5.0,
    "relative_rotation_deg": 1.0,
}


@dataclass
class Fit:
    """One video's registration in the database's conventions: posed meshes (T, V, 3) in the
    camera frame, head pose X = rotation @ X_head + translation, per-frame flags."""

    coarse: np.ndarray
    dense: np.ndarray
    rotation: np.ndarray  # (T, 3, 3)
    translation: np.ndarray  # (T, 3)
    valid: np.ndarray  # (T,) bool
    reason: np.ndarray  # (T,) the schema's frame_reason codes


def rotation_angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles (deg) of a_t b_t^T for rotations (T, 3, 3): atan2(|axis part|, trace - 1),
    exact for small angles where arccos of the trace is not."""
    m = np.einsum("tij,tkj->tik", a, b)
    skew = np.stack([m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]])
    trace = np.einsum("tii->t", m)
    return np.degrees(np.arctan2(np.linalg.norm(skew, axis=0), trace - 1))


def _reason_names(codes: np.ndarray) -> Counter:
    names = current_schema().enums["frame_reason"]
    return Counter(names[c] if c < len(names) else f"code {c}" for c in codes.tolist())


def _pools(regions: Regions) -> dict[tuple[str, str, str], ErrorPool]:
    return {
        (res, form, region): ErrorPool()
        for res in RESOLUTIONS
        for form in FORMS
        for region in (ALL, *regions[res])
    }


@dataclass
class Totals:
    """The errors of some videos' frames, pooled: per resolution, form and region; the
    flagged frames' camera-frame errors; head rotation errors; frame counts."""

    regions: Regions
    pools: dict[tuple[str, str, str], ErrorPool] = field(default_factory=dict)
    flagged_pools: dict[str, ErrorPool] = field(default_factory=dict)
    relative: ErrorPool = field(default_factory=ErrorPool)  # degrees
    absolute: ErrorPool = field(default_factory=ErrorPool)  # degrees
    videos: int = 0
    frames: int = 0
    scored_frames: int = 0
    flagged: Counter = field(default_factory=Counter)  # reason name -> frames

    def __post_init__(self) -> None:
        self.pools = self.pools or _pools(self.regions)
        self.flagged_pools = self.flagged_pools or {res: ErrorPool() for res in RESOLUTIONS}

    def merge(self, other: Totals) -> None:
        """Add another set of videos' errors."""
        for key, pool in other.pools.items():
            self.pools[key].merge(pool)
        for res, pool in other.flagged_pools.items():
            self.flagged_pools[res].merge(pool)
        self.relative.merge(other.relative)
        self.absolute.merge(other.absolute)
        self.videos += other.videos
        self.frames += other.frames
        self.scored_frames += other.scored_frames
        self.flagged.update(other.flagged)

    def summary(self) -> dict:
        """Everything as plain numbers (None where nothing was scored)."""
        out: dict = {
            "videos": self.videos,
            "frames": self.frames,
            "scored_frames": self.scored_frames,
            "flagged_frames": sum(self.flagged.values()),
            "flagged_reasons": dict(sorted(self.flagged.items())),
        }
        for res in RESOLUTIONS:
            out[res] = {form: self._form(res, form) for form in FORMS}
        out["flagged_camera_rms_mm"] = {
            res: _number(pool.rms) for res, pool in self.flagged_pools.items()
        }
        out["rotation"] = {}
        for name, pool in (("relative", self.relative), ("absolute", self.absolute)):
            for stat, value in (
                ("mean", pool.mean),
                ("p95", pool.percentile(95)),
                ("max", pool.max),
            ):
                out["rotation"][f"{name}_{stat}_deg"] = _number(value if pool.count else np.nan)
        return out

    def _form(self, res: str, form: str) -> dict:
        def figures(pool: ErrorPool) -> dict:
            return {"rms_mm": _number(pool.rms), "p95_mm": _number(pool.percentile(PERCENTILE))}

        whole, mouth = self.pools[res, form, ALL], self.pools.get((res, form, MOUTH))
        return {
            **figures(whole),
            "max_mm": _number(whole.max) if whole.count else None,
            "mouth_rms_mm": _number(mouth.rms) if mouth else None,
            "mouth_p95_mm": _number(mouth.percentile(PERCENTILE)) if mouth else None,
            "regions": {r: figures(self.pools[res, form, r]) for r in self.regions[res]},
        }


def _number(x: float) -> float | None:
    return None if not np.isfinite(x) else float(x)


def _vertex_errors(
    posed: np.ndarray, fit: Fit, truth: Mapping[str, np.ndarray], res: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-vertex errors (T, V) in the camera frame (every frame) and, over the valid frames,
    local and Procrustes-aligned."""
    true_local = np.asarray(truth[res], np.float64)
    true_r = np.asarray(truth["rotation"], np.float64)
    true_t = np.asarray(truth["translation"], np.float64)
    true_posed = true_local @ true_r.transpose(0, 2, 1) + true_t[:, None]  # R* x + t*, per row
    camera = np.linalg.norm(posed - true_posed, axis=2)
    valid = np.flatnonzero(fit.valid)
    local = local_meshes(posed[valid], fit.rotation[valid], fit.translation[valid])
    target = true_local[valid]
    aligned = aligned_to(local, target)
    return (
        camera,
        np.linalg.norm(local - target, axis=2),
        np.linalg.norm(aligned - target, axis=2),
    )


def score_fit(fit: Fit, truth: Mapping[str, np.ndarray], regions: Regions) -> Totals:
    """One video's errors against its truth (coarse, dense, rotation, translation: the truth's
    meshes local, in the head frame, and its head pose into the camera)."""
    valid = np.asarray(fit.valid, bool)
    totals = Totals(regions, videos=1, frames=len(valid), scored_frames=int(valid.sum()))
    totals.flagged = _reason_names(np.asarray(fit.reason)[~valid])
    if not valid.any():
        return totals
    for res in RESOLUTIONS:
        posed = np.asarray(getattr(fit, res), np.float64)
        camera, local, procrustes = _vertex_errors(posed, fit, truth, res)
        totals.flagged_pools[res].add(camera[~valid])
        for form, errors in zip(FORMS, (camera[valid], local, procrustes), strict=True):
            totals.pools[res, form, ALL].add(errors)
            for region, index in regions[res].items():
                totals.pools[res, form, region].add(errors[:, index])
    rotation = np.asarray(fit.rotation, np.float64)[valid]
    true_rotation = np.asarray(truth["rotation"], np.float64)[valid]
    since = np.einsum("tij,kj->tik", rotation, rotation[0])  # R_t R_0^T
    true_since = np.einsum("tij,kj->tik", true_rotation, true_rotation[0])
    totals.relative.add(rotation_angles(since, true_since))
    totals.absolute.add(rotation_angles(rotation, true_rotation))
    return totals


def group_of(attrs: Mapping) -> str:
    """The group a video is pooled in: its expression for a basic video, else its kind
    (a transition or blend has no single expression)."""
    kind = attrs.get("kind", "basic")
    return str(attrs.get("expression")) if kind == "basic" else str(kind)


@dataclass
class ScoredVideo:
    """What `score_videos` reads per video: its id and attributes, its fit and its truth."""

    video_id: str
    attrs: Mapping
    fit: Fit
    truth: Mapping[str, np.ndarray]


def score_videos(videos: Iterable[ScoredVideo], regions: Regions) -> dict:
    """Every video scored, then pooled per expression and over all: the report's figures.

    `videos` may be a generator: each is scored and dropped before the next is read."""
    pooled, by_group, rows = Totals(regions), {}, []
    for v in videos:
        totals = score_fit(v.fit, v.truth, regions)
        group = group_of(v.attrs)
        subject = v.attrs.get("subject")
        rows.append({"video": v.video_id, "subject": subject, "group": group, **totals.summary()})
        pooled.merge(totals)
        by_group.setdefault(group, Totals(regions)).merge(totals)
    summary = pooled.summary()
    headline = headline_figures(summary, rows)
    return {
        "videos": rows,
        "expressions": {g: t.summary() for g, t in sorted(by_group.items())},
        "subjects": subject_poses(rows),
        "pooled": summary,
        "headline": headline,
        "targets": TARGETS,
        "checks": {k: headline[k] is not None and headline[k] <= v for k, v in TARGETS.items()},
    }


def subject_poses(rows: list[dict]) -> dict[str, dict]:
    """Per subject, from its videos' rows: the head frame's turn against the truth's (absolute
    rotation; a constant per subject where the head frame is tilted, which the relative
    figure hides), the relative rotation and the coarse camera-frame RMS, over scored frames."""
    out: dict[str, dict] = {}
    for subject in sorted({str(r["subject"]) for r in rows}):
        mine = [r for r in rows if str(r["subject"]) == subject and r["scored_frames"]]
        if not mine:
            continue
        n = np.array([r["scored_frames"] for r in mine], np.float64)
        rot = [r["rotation"] for r in mine]
        rms = np.array([r["coarse"]["camera"]["rms_mm"] for r in mine])
        out[subject] = {
            "videos": len(mine),
            "scored_frames": int(n.sum()),
            "absolute_mean_deg": float(
                np.average([x["absolute_mean_deg"] for x in rot], weights=n)
            ),
            "absolute_max_deg": float(max(x["absolute_max_deg"] for x in rot)),
            "relative_mean_deg": float(
                np.average([x["relative_mean_deg"] for x in rot], weights=n)
            ),
            "coarse_camera_rms_mm": float(np.sqrt(np.average(rms**2, weights=n))),  # same V
        }
    return out


def _worst(rows: list[dict]) -> dict | None:
    scored = [r for r in rows if r["coarse"]["camera"]["mouth_p95_mm"] is not None]
    return max(scored, key=lambda r: r["coarse"]["camera"]["mouth_p95_mm"], default=None)


def headline_figures(pooled: dict, rows: list[dict]) -> dict:
    """The figures the targets and the spread over seeds are stated in (camera frame)."""
    worst = _worst(rows)
    return {
        "coarse_rms_mm": pooled["coarse"]["camera"]["rms_mm"],
        "coarse_mouth_p95_mm": pooled["coarse"]["camera"]["mouth_p95_mm"],
        "dense_rms_mm": pooled["dense"]["camera"]["rms_mm"],
        "dense_mouth_p95_mm": pooled["dense"]["camera"]["mouth_p95_mm"],
        "coarse_procrustes_rms_mm": pooled["coarse"]["procrustes"]["rms_mm"],
        "coarse_procrustes_mouth_p95_mm": pooled["coarse"]["procrustes"]["mouth_p95_mm"],
        "worst_video_coarse_mouth_p95_mm": worst["coarse"]["camera"]["mouth_p95_mm"]
        if worst
        else None,
        "worst_video": worst["video"] if worst else None,
        "relative_rotation_deg": pooled["rotation"]["relative_mean_deg"],
        "absolute_rotation_deg": pooled["rotation"]["absolute_mean_deg"],
        "flagged_frames": pooled["flagged_frames"],
    }
