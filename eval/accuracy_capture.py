"""Accuracy of structured-light capture against the simulator's ground truth, on faces.

Quick-preset subjects are filmed with the default rig; over every boundary visible in the
truth: share decoded to the right stripe, rejected, wrong; depth error of decoded points (RMS
and 95th percentile, mm). Static faces and moving ones, over a sweep of camera noise and of
speed (the video played k times faster: head and expression speeds x k).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from gem3d.eval import graycode_baseline
from gem3d.tools.capture.captures_file import operator_exposure
from gem3d.tools.capture.field_sim import CaptureParams, simulate_fields
from gem3d.tools.capture.rig import default_rig
from gem3d.tools.face import scene
from gem3d.tools.face.topology import generic_model
from gem3d.tools.synth import population

from .capture_scores import evaluate_video

TARGETS = {
    "wrong_share": 0.005,
    "correct_share": 0.90,
    "depth_rms_mm": 0.5,
}  # moving, default noise
NOISE_SCALES = (0.5, 1.0, 2.0)
SPEED_SCALES = (0.0, 0.5, 1.0, 2.0)


@dataclass(frozen=True)
class Clip:
    """One video's camera-frame meshes over time, for filming at any speed."""

    vertices: np.ndarray  # (T, Vd, 3) camera frame
    texture: np.ndarray
    fps: float

    def at(self, seconds: float) -> np.ndarray:
        f = np.clip(seconds * self.fps, 0, len(self.vertices) - 1)
        i = min(int(f), len(self.vertices) - 2)
        a = f - i
        return (1 - a) * self.vertices[i] + a * self.vertices[i + 1]


def clips(seed: int, n_subjects: int) -> list[Clip]:
    """One basic video per subject (different expressions), posed in front of the camera."""
    plan = population.Plan(population.PRESETS["quick"], seed)
    out = []
    for i, (subject, seq) in enumerate(population.subjects(plan)):
        if i >= n_subjects:
            break
        videos = [v for v in population.videos(subject, seq, plan.preset) if v.kind == "basic"]
        v = videos[i % len(videos)]
        posed = scene.world_to_camera(
            scene.posed(v.dense.astype(np.float64), v.rotation, v.translation)
        )
        out.append(Clip(posed, subject.texture, population.FPS))
    return out


def film_and_score(
    clip: Clip, params: CaptureParams, speed: float, n_frames: int, seed: int
) -> dict:
    """Decode a simulated video of the clip and score it against the truth."""
    model = generic_model()
    rig = default_rig()
    rng = np.random.default_rng(seed)
    params = replace(params, exposure=operator_exposure(clip.texture))

    def frames():
        for k in range(n_frames):
            t0 = speed * k / clip.fps
            t1 = t0 + speed * params.field_interval_s
            yield simulate_fields(
                rig, (clip.at(t0), clip.at(t1)), model.dense_faces, uv=model.dense_texcoords,
                texture=clip.texture, frame_index=k, params=params, seed=rng, return_truth=True,
            )  # fmt: skip

    return evaluate_video(rig, frames())


def _pool(results: list[dict]) -> dict:
    weights = np.array([r["visible"] for r in results], float)
    keys = ("correct_share", "rejected_share", "wrong_share", "depth_rms_mm", "depth_p95_mm")
    out = {}
    for k in keys:
        values = np.array([r[k] for r in results], float)
        if k == "depth_rms_mm":
            out[k] = float(np.sqrt(np.nansum(weights * values**2) / weights.sum()))
        else:
            out[k] = float(np.nansum(weights * values) / weights.sum())
    out["visible"] = int(weights.sum())
    return out


def run(seed: int = 0, n_subjects: int = 4, n_frames: int = 12) -> dict:
    """The sweep: noise scales on moving faces, speeds at default noise."""
    cs = clips(seed, n_subjects)
    rows = []
    cases = [(n, 1.0) for n in NOISE_SCALES] + [(1.0, s) for s in SPEED_SCALES if s != 1.0]
    for noise, speed in cases:
        params = CaptureParams().with_noise_scale(noise)
        pooled = _pool(
            [film_and_score(c, params, speed, n_frames, seed + i) for i, c in enumerate(cs)]
        )
        rows.append({"noise_scale": noise, "speed_scale": speed, **pooled})
    default = next(r for r in rows if r["noise_scale"] == 1.0 and r["speed_scale"] == 1.0)
    checks = {
        "wrong_share": default["wrong_share"] <= TARGETS["wrong_share"],
        "correct_share": default["correct_share"] >= TARGETS["correct_share"],
        "depth_rms_mm": default["depth_rms_mm"] <= TARGETS["depth_rms_mm"],
    }
    return {
        "graycode": graycode_baseline.run(seed=seed),
        "seed": seed,
        "subjects": n_subjects,
        "frames_per_video": n_frames,
        "rows": rows,
        "targets": TARGETS,
        "checks": checks,
    }


def format_report(result: dict) -> str:
    head = (
        f"{result['subjects']} videos x {result['frames_per_video']} frames, seed {result['seed']}"
    )
    lines = [
        f"capture accuracy on quick-preset faces ({head}), over all truly visible boundaries",
        "",
        "{:>6s} {:>6s} {:>8s} {:>9s} {:>7s} {:>10s} {:>6s}".format(
            "noise", "speed", "correct", "rejected", "wrong", "depth RMS", "p95"
        ),
    ]
    for r in result["rows"]:
        lines.append(
            f"{r['noise_scale']:6.1f} {r['speed_scale']:6.1f} {r['correct_share']:8.1%}"
            f" {r['rejected_share']:9.1%} {r['wrong_share']:7.2%}"
            f" {r['depth_rms_mm']:8.3f}mm {r['depth_p95_mm']:6.3f}"
        )
    t = result["targets"]
    verdict = ", ".join(f"{k} {'met' if ok else 'MISSED'}" for k, ok in result["checks"].items())
    lines += [
        "",
        f"targets at noise 1, speed 1: wrong <= {t['wrong_share']:.1%},"
        f" correct >= {t['correct_share']:.0%}, depth RMS <= {t['depth_rms_mm']} mm: {verdict}",
    ]
    lines += ["", graycode_baseline.format_report(result["graycode"])]
    return "\n".join(lines)
