"""Accuracy of registration against the simulator's ground truth (quick-preset captures).

Per video: tracking drift (error growth over the first frame's annotation error, px), coarse
and dense vertex error after rigid alignment of the local deformation to the truth (RMS and
95th percentile, overall and for the mouth region, mm), head-pose error relative to the first
fitted frame (degrees, mm). The captures' ground truth is only read here, after registering.

The coarse error is also split by what the scanner saw: a vertex is *seen* in a frame when a
decoded range point lies within `SEEN_MM` of its true position. Unseen vertices (under the
chin, the jaw's sides, beyond the outer stripes) have no data: their error is the generic
model's extrapolation, not the fit's. And it is split by direction: along the true surface's
normal (how well the mesh lies on the face) and along the skin (where on the face each vertex
sits: correspondence, which range data cannot show); and the reference frame's error alone
(the neutral fit every later frame inherits). As in a build, each video starts from the
neutral its subject's videos agree on (`gem3d.tools.build.consensus`: every video of the
chosen videos' subjects is filmed, and their first frames fitted, for it). The videos are
registered once more each from its own first frame alone (no consensus), once with each
subject's true neutral mesh given as a hand-fitted annotation
(`gem3d.tools.register.annotations`), to show what the paper's manual first-frame fit would
give, once with the feature points tracked perfectly (`perfect_tracker`), to show the
tracker's share of the error, once with the skin tracked by Lucas-Kanade alone
(`RegistrationParams(flow=None)`), to show what the optical flow
(`gem3d.tools.register.skin_flow`) adds, and once without the lips' edges and the mouth's
corners seen in the texture (`RegistrationParams(opening_weight=0)`), to show what
`gem3d.tools.register.mouth_opening` adds.

The registered videos are also scored as a built database is (`registration_score`: camera
frame, pose removed, Procrustes; per video, expression and region), and `run_seeds` repeats
the whole for several seeds and gives the spread; `run_databases` scores built databases
(every video and frame) instead of registering here.
"""

from __future__ import annotations

import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from gem3d.dataset.export import write_png
from gem3d.dataset.reader import GemFile
from gem3d.tools.build.consensus import subject_consensus
from gem3d.tools.capture.captures_file import SimulationOptions, simulate_captures
from gem3d.tools.capture.field_sim import CaptureParams
from gem3d.tools.face.topology import generic_model
from gem3d.tools.register.annotations import Annotations, annotations_in
from gem3d.tools.register.captured_video import register_reference, register_video
from gem3d.tools.register.frame_fit import vertex_normals
from gem3d.tools.register.params import RegistrationParams
from gem3d.tools.register.registered import RegisteredVideo
from gem3d.tools.register.sequence_fit import FeatureTracker
from gem3d.tools.register.tracking import tracking_drift
from gem3d.tools.synth import population
from gem3d.tools.synth.subjects_file import write_subjects

from .aligned_error import aligned_local
from .error_maps import error_sheet
from .registration_score import Fit, ScoredVideo, rotation_angles, score_videos
from .registration_table import format_score
from .score_database import score_database
from .seed_spread import format_spread, spread

SEEN_MM = 4.0  # within half a stripe spacing (about 5 mm) and a bit of a decoded point
TARGETS = {"coarse_rms_mm": 1.5, "mouth_p95_mm": 3.0, "drift_px": 1.0, "rotation_deg": 1.0}


def correlation(labels: np.ndarray, truth: np.ndarray) -> float:
    """Pearson correlation of derived labels with the true ones (NaN if either is constant)."""
    labels, truth = np.asarray(labels, np.float64), np.asarray(truth, np.float64)
    if labels.std() == 0 or truth.std() == 0:
        return float("nan")
    return float(np.corrcoef(labels, truth)[0, 1])


def score_video(r: RegisteredVideo) -> dict:
    """Errors of one registered video against the truth copied along with it."""
    model, gt = generic_model(), r.ground_truth
    mouth = np.asarray(model.coarse_regions["mouth"])
    dense_mouth = np.asarray(model.dense_regions["mouth"])
    frames = np.flatnonzero(r.valid)
    ref = frames[0]
    rot, trans, seen = [], [], []
    for t in frames:
        truth = gt["coarse"][t].astype(np.float64) @ gt["rotation"][t].T + gt["translation"][t]
        points = np.asarray(r.range_points[t], np.float64).reshape(-1, 3)
        near = cKDTree(points).query(truth)[0] if len(points) else np.full(len(truth), np.inf)
        seen.append(near <= SEEN_MM)
        since, true_since = (
            r.rotation[t] @ r.rotation[ref].T,
            gt["rotation"][t] @ gt["rotation"][ref].T,
        )
        rot.append(float(rotation_angles(since[None], true_since[None])[0]))
        # where the fitted head motion since the reference takes the true head origin: at
        # the head, not at the camera's origin 750 mm away (where a rotation error of 0.5
        # deg alone would be a translation error of 6.5 mm)
        head = gt["translation"][ref]
        moved = r.rotation[t] @ r.rotation[ref].T @ (head - r.translation[ref]) + r.translation[t]
        trans.append(float(np.linalg.norm(moved - gt["translation"][t])))
    seen = np.stack(seen)
    truth = gt["coarse"].astype(np.float64)
    every = aligned_local(r, "coarse", np.arange(r.n_frames))  # bridged frames too
    every_err = np.linalg.norm(every - truth, axis=2)
    aligned, c = every[frames], every_err[frames]
    d = np.linalg.norm(aligned_local(r, "dense", frames) - gt["dense"][frames], axis=2)
    normals = np.stack([vertex_normals(x, model.coarse_faces) for x in truth[frames]])
    normal = np.abs(((aligned - truth[frames]) * normals).sum(axis=2))
    change = truth[frames] - truth[ref]
    deformation = np.linalg.norm(aligned - every[ref] - change, axis=2)
    mouth_seen = seen[:, mouth]
    drift = tracking_drift(r.feature_points, gt["feature_points"])
    return {
        "video": r.video_id,
        "expression": r.attrs.get("expression"),
        "neutral_source": r.neutral_source,
        "frames": int(len(frames)),  # scored: flagged (bridged) frames are not
        "total_frames": int(r.n_frames),
        "coarse_rms_mm": float(np.sqrt((c**2).mean())),
        "coarse_all_frames_rms_mm": float(np.sqrt((every_err**2).mean())),
        "coarse_p95_mm": float(np.percentile(c, 95)),
        "normal_rms_mm": float(np.sqrt((normal**2).mean())),
        "tangential_rms_mm": float(np.sqrt(np.clip(c**2 - normal**2, 0, None).mean())),
        "reference_rms_mm": float(np.sqrt((c[0] ** 2).mean())),
        "seen_rms_mm": float(np.sqrt((c[seen] ** 2).mean())),
        "unseen_rms_mm": float(np.sqrt((c[~seen] ** 2).mean())) if (~seen).any() else 0.0,
        "seen_fraction": float(seen.mean()),
        "deformation_rms_mm": float(np.sqrt((deformation**2).mean())),
        "true_deformation_rms_mm": float(np.sqrt((change**2).sum(axis=2).mean())),
        "mouth_rms_mm": float(np.sqrt((c[:, mouth] ** 2).mean())),
        "mouth_seen_p95_mm": float(np.percentile(c[:, mouth][mouth_seen], 95)),
        "mouth_p95_mm": float(np.percentile(c[:, mouth], 95)),
        "dense_rms_mm": float(np.sqrt((d**2).mean())),
        "dense_p95_mm": float(np.percentile(d, 95)),
        "dense_mouth_rms_mm": float(np.sqrt((d[:, dense_mouth] ** 2).mean())),
        "dense_mouth_p95_mm": float(np.percentile(d[:, dense_mouth], 95)),
        "rotation_deg": float(np.mean(rot)),
        "rotation_max_deg": float(np.max(rot)),
        "translation_mm": float(np.mean(trans)),
        "drift_px": float(drift["drift"]),
        "lost": float(drift["lost"]),
        "intensity_corr": correlation(r.intensity, gt["intensity"]),
    }


def score_registered(registered: list[RegisteredVideo]) -> dict:
    """The registered videos scored as a built database is (`registration_score`), against
    the truth copied along with each, in the generic model's regions."""
    model = generic_model()
    regions = {"coarse": model.coarse_regions, "dense": model.dense_regions}
    return score_videos(
        (
            ScoredVideo(
                r.video_id,
                r.attrs,
                Fit(r.coarse, r.dense, r.rotation, r.translation, r.valid, r.reason),
                r.ground_truth,
            )
            for r in registered
        ),
        regions,
    )


def one_per_expression(ids: list[str], expressions: dict[str, str], n: int) -> list[str]:
    """`n` videos covering the expressions in turn, each from the next subject."""
    by_expression: dict[str, list[str]] = {}
    for vid in ids:
        by_expression.setdefault(expressions[vid], []).append(vid)
    names = sorted(by_expression)
    chosen = []
    for k in range(min(n, len(ids))):
        group = by_expression[names[k % len(names)]]
        chosen.append(group[k % len(group)])
    return chosen


def simulate_with_subjects(
    subjects: Path, captures: Path, chosen: list[str], noise: float, seed: int
) -> None:
    """Captures of the chosen videos and of every other video of their subjects (their first
    frames agree on each subject's neutral, as in a build of the whole database). The chosen
    come first, so their camera noise is the same whatever else is filmed."""
    with GemFile(subjects) as f:
        wanted = {f.video(v).attrs["subject"] for v in chosen}
        others = [v for v in sorted(f.videos) if v not in chosen and f.video(v).subject in wanted]
    options = SimulationOptions(params=CaptureParams().with_noise_scale(noise), seed=seed)
    simulate_captures(subjects, captures, videos=[*chosen, *others], options=options)


def consensus_of(f: GemFile, chosen: list[str]) -> dict[str, np.ndarray]:
    """The chosen videos' subjects' consensus neutrals, as `gem3d build` agrees on them."""
    subject_of = {v: str(f.video(v).attrs["subject"]) for v in f.videos}
    wanted = {subject_of[v] for v in chosen}
    fits = {v: register_reference(f, v) for v in f.videos if subject_of[v] in wanted}
    return subject_consensus(fits, subject_of.__getitem__)


def _register(
    f: GemFile,
    chosen: list[str],
    annotations: Annotations,
    perfect_tracking: bool = False,
    params: RegistrationParams | None = None,
) -> list[RegisteredVideo]:
    return [
        register_video(
            f,
            vid,
            params,
            annotations=annotations,
            track_features=perfect_tracker(f, vid) if perfect_tracking else None,
        )
        for vid in chosen
    ]


def perfect_tracker(f: GemFile, video_id: str) -> FeatureTracker:
    """A feature tracker that follows the annotated points with the true image motion of the
    feature points (the simulator's): no drift, nothing lost while the frame has an image.
    The annotation's own error stays, so the fit's error splits into the tracker's share and
    the rest."""
    truth = f.video(video_id)["ground_truth/feature_points"][()].astype(np.float64)

    def track(textures: list[np.ndarray | None], first: np.ndarray) -> np.ndarray:
        points = first + (truth - truth[0])
        points[[t is None for t in textures]] = np.nan
        return points

    return track


def hand_fitted_neutrals(subjects: Path) -> Annotations:
    """The subjects' true neutral meshes as hand-fitted annotations: what a perfect manual
    fit of the first frame (the paper's practice) would give registration."""
    with GemFile(subjects) as f:
        return Annotations(neutrals=annotations_in(f)[1])


def _mean(rows: list[dict]) -> dict:
    keys = [
        k
        for k in rows[0]
        if k.endswith(("_mm", "_deg", "_px", "_fraction", "_corr")) or k == "lost"
    ]
    return {k: float(np.mean([r[k] for r in rows])) for k in keys}


def run(
    seed: int = 0,
    videos: int = 6,
    noise_levels: tuple[float, ...] = (0.5, 2.0),
    figures: Path | None = None,
) -> dict:
    """Simulate quick-preset captures of `videos` basic videos (every expression in turn) and
    score their registration at default camera noise, then at the other noise scales; with
    `figures`, write there the error maps at default noise (`registration-errors.png`)."""
    preset = replace(population.PRESETS["quick"], probes_per_subject=0)
    with tempfile.TemporaryDirectory() as tmp:
        subjects, captures = Path(tmp) / "subjects.h5", Path(tmp) / "captures.h5"
        write_subjects(subjects, population.Plan(preset, seed))
        with GemFile(subjects) as f:
            ids = sorted(f.videos)
            expressions = {v: f.video(v).attrs["expression"] for v in ids}
        chosen = one_per_expression(ids, expressions, videos)
        simulate_with_subjects(subjects, captures, chosen, 1.0, seed)
        with GemFile(captures) as f:
            agreed = Annotations(consensus=consensus_of(f, chosen))
            registered = _register(f, chosen, agreed)
            rows = [score_video(r) for r in registered]
            score = score_registered(registered)
            written = _write_figures(registered, Path(figures)) if figures is not None else []
            del registered
            variants = {
                "own_first_frame": (Annotations(), False, None),
                "hand_fitted_neutrals": (hand_fitted_neutrals(subjects), False, None),
                "perfect_tracking": (agreed, True, None),
                "no_flow": (agreed, False, RegistrationParams(flow=None)),
                "no_opening": (agreed, False, RegistrationParams(opening_weight=0.0)),
            }
            variant_rows = {
                k: [score_video(r) for r in _register(f, chosen, *how)]
                for k, how in variants.items()
            }
        captures.unlink()
        sweep = {}
        for noise in noise_levels:
            simulate_with_subjects(subjects, captures, chosen, noise, seed)
            with GemFile(captures) as f:
                notes = Annotations(consensus=consensus_of(f, chosen))
                sweep[noise] = _mean([score_video(r) for r in _register(f, chosen, notes)])
            captures.unlink()
    mean = _mean(rows)
    checks = {k: mean[k] <= v for k, v in TARGETS.items()}
    return {
        "seed": seed,
        "rows": rows,
        "mean": mean,
        "score": score,
        "noise_sweep": {str(k): v for k, v in sweep.items()},
        **{k: _mean(v) for k, v in variant_rows.items()},
        **{f"{k}_rows": v for k, v in variant_rows.items()},
        "targets": TARGETS,
        "checks": checks,
        "figures": written,
    }


def run_seeds(seeds: list[int], figures: Path | None = None) -> dict:
    """`run` for each seed (figures into `figures`/seed-N), and the spread of their scores."""
    results = {}
    for seed in seeds:
        folder = {} if figures is None else {"figures": figures / f"seed-{seed}"}
        results[str(seed)] = run(seed=seed, **folder)
    return {
        "seeds": results,
        "spread": spread({f"seed {k}": r["score"] for k, r in results.items()}),
    }


def run_databases(databases: list[Path], figures: Path | None = None) -> dict:
    """Built databases scored against their truth, every video and frame (with `figures`,
    their error maps, in a folder per database when there are several); with two or more,
    the spread of their scores too."""
    scores = {}
    for k, path in enumerate(databases, 1):
        folder = figures if figures is None or len(databases) == 1 else figures / f"{k}-{path.stem}"
        scores[str(path)] = score_database(path, folder)
    if len(scores) == 1:
        return next(iter(scores.values()))
    return {"databases": scores, "spread": spread(scores)}


def _write_figures(registered: list[RegisteredVideo], folder: Path) -> list[str]:

    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "registration-errors.png"
    write_png(path, error_sheet(registered))
    return [str(path)]


def _variant_line(what: str, mean: dict, rows: list[dict]) -> str:
    """One report line: the figures of a registration variant, then per video."""
    scored = sum(r["frames"] for r in rows), sum(r["total_frames"] for r in rows)
    return (
        f"{what}, {scored[0]}/{scored[1]} frames scored:"
        f" coarse {mean['coarse_rms_mm']:.2f} mm, mouth p95 {mean['mouth_p95_mm']:.2f} mm,"
        f" deformation {mean['deformation_rms_mm']:.2f} mm, reference frame"
        f" {mean['reference_rms_mm']:.2f} mm, rotation {mean['rotation_deg']:.2f} deg; per video"
        " coarse / mouth p95: "
        + ", ".join(
            f"{r['video']} {r['coarse_rms_mm']:.2f} / {r['mouth_p95_mm']:.2f}" for r in rows
        )
    )


#: The report table's error columns (mm), in order.
TABLE_KEYS = (
    "coarse_rms_mm", "coarse_p95_mm", "seen_rms_mm", "unseen_rms_mm", "mouth_p95_mm",
    "dense_rms_mm", "dense_p95_mm", "dense_mouth_p95_mm",
)  # fmt: skip


def format_report(result: dict) -> str:
    """The text report of any of `run`, `run_seeds` and `run_databases`."""
    if "database" in result:
        title = f"registration scored against the truth: {result['database']}"
        return "\n".join(
            [format_score(result, title), *(f"figure: {p}" for p in result["figures"])]
        )
    if "databases" in result:
        parts = [format_report(score) for score in result["databases"].values()]
        return "\n\n".join([*parts, format_spread(result["spread"])])
    if "seeds" in result:
        parts = [format_report(one) for one in result["seeds"].values()]
        return "\n\n".join([*parts, format_spread(result["spread"])])
    return _format_preset(result)


def _format_preset(result: dict) -> str:
    columns = ("coarse", "c p95", "seen", "unseen", "mouth95", "dense", "d p95", "dmouth95")
    head = f"{'video':16s} {'frames/all':10s}" + "".join(f" {c:>8s}" for c in columns)
    head += f" {'rot deg':>7s} {'drift':>7s} {'lost':>6s}"
    lines = [
        f"registration accuracy on quick-preset captures, seed {result['seed']} (mm)",
        "",
        head,
    ]
    rows = result["rows"]
    scored = sum(r["frames"] for r in rows), sum(r["total_frames"] for r in rows)
    for r in [
        *rows,
        {"video": "mean", "frames": scored[0], "total_frames": scored[1], **result["mean"]},
    ]:
        lines.append(
            f"{r['video']:16s} {r['frames']:5d}/{r['total_frames']:<4d}"
            + "".join(f" {r[key]:8.2f}" for key in TABLE_KEYS)
            + f" {r['rotation_deg']:7.2f} {r['drift_px']:7.2f} {r['lost']:6.1%}"
        )
    t = result["targets"]
    verdict = ", ".join(f"{k} {'met' if ok else 'MISSED'}" for k, ok in result["checks"].items())
    m = result["mean"]
    lines += [
        "",
        "camera noise scale: coarse, seen, mouth p95, dense, dense mouth p95, deformation,"
        " rotation, drift",
    ]
    for noise, n in [("1.0", m), *result["noise_sweep"].items()]:
        lines.append(
            f"  {float(noise):4.1f}: {n['coarse_rms_mm']:.2f} mm, {n['seen_rms_mm']:.2f} mm,"
            f" {n['mouth_p95_mm']:.2f} mm, {n['dense_rms_mm']:.2f} mm,"
            f" {n['dense_mouth_p95_mm']:.2f} mm, {n['deformation_rms_mm']:.2f} mm,"
            f" {n['rotation_deg']:.2f} deg, {n['drift_px']:.2f} px"
        )
    lines += [
        "",
        f"deformation (each frame's change since the first fitted frame, what later stages"
        f" use): error {m['deformation_rms_mm']:.2f} mm RMS against a true change of"
        f" {m['true_deformation_rms_mm']:.2f} mm RMS",
        f"coarse RMS over all frames, the flagged (bridged) ones too:"
        f" {m['coarse_all_frames_rms_mm']:.2f} mm",
        f"coarse error along the surface normal {m['normal_rms_mm']:.2f} mm, along the skin"
        f" {m['tangential_rms_mm']:.2f} mm; at the reference (neutral) frame alone"
        f" {m['reference_rms_mm']:.2f} mm",
        f"seen vertices: {m['seen_fraction']:.0%} of vertex-frames; mouth p95 over seen mouth"
        f" vertices {m['mouth_seen_p95_mm']:.2f} mm",
        f"head pose since the reference frame: rotation {m['rotation_deg']:.2f} deg (max"
        f" {m['rotation_max_deg']:.2f}), translation at the head {m['translation_mm']:.2f} mm",
        f"derived intensity labels: correlation with the true intensity {m['intensity_corr']:.2f}"
        " (mean over the videos)",
        "neutrals the videos started from: "
        + ", ".join(f"{r['video']} {r['neutral_source']}" for r in rows),
        _variant_line(
            "with each video started from its own first frame (no consensus of the subject's"
            " videos: gem3d build --no-consensus)",
            result["own_first_frame"],
            result["own_first_frame_rows"],
        ),
        _variant_line(
            "with each subject's neutral mesh fitted by hand (annotated; here the true one)",
            result["hand_fitted_neutrals"],
            result["hand_fitted_neutrals_rows"],
        ),
        _variant_line(
            "with the feature points tracked perfectly (the annotated points moved as the true"
            " ones; the tracker's share of the error)",
            result["perfect_tracking"],
            result["perfect_tracking_rows"],
        ),
        _variant_line(
            "with the skin and feature points tracked by Lucas-Kanade alone (no optical flow"
            " where it lost them)",
            result["no_flow"],
            result["no_flow_rows"],
        ),
        _variant_line(
            "with the lips pulled to the range data's hole alone (not to their edges and the"
            " mouth's corners in the texture)",
            result["no_opening"],
            result["no_opening_rows"],
        ),
        *(f"figure: {path}" for path in result.get("figures", [])),
        f"targets: coarse RMS <= {t['coarse_rms_mm']} mm, mouth p95 <= {t['mouth_p95_mm']} mm,"
        f" drift <= {t['drift_px']} px, rotation <= {t['rotation_deg']} deg: {verdict}",
        "",
        format_score(
            result["score"],
            f"the same videos scored as a built database is (seed {result['seed']}, every"
            " scored frame)",
        ),
    ]
    return "\n".join(lines)
