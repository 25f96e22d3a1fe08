"""Speed and accuracy of the structured-light capture: simulation and decoding.

Speed, on one core (the process is pinned to one CPU for the run): simulating one
frame (two 640 x 240 fields, projector shadow maps, noise) of a ~5000-vertex mesh,
with and without the ground truth, and decoding one frame (texture, boundaries,
tracking, triangulation).  Targets: 150 ms and 10 ms per frame.

Accuracy, against the simulator's truth over every interior visible boundary (see
:mod:`gem3d.eval.capture_scores`), on simple surfaces at 700 mm, about 150 mm
across: a plane, a sphere, a bumpy dome and the dome behind two balls (occlusions,
cast shadows, a blotchy texture), static and moving (translating 100 mm/s, turning
30 deg/s about a vertical axis through a "neck" behind and below the surface), then a
sweep over noise levels and over speeds on the bumpy dome.  Targets: wrong <= 0.5 %,
correct >= 90 %, depth RMS <= 0.5 mm (along the camera ray; the distance to the true
surface is reported too).

Usage::

    from gem3d.eval import bench_capture
    print(bench_capture.format_report(bench_capture.run()))
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable

import numpy as np

from gem3d.tools.capture.decode import Decoder
from gem3d.tools.capture.field_sim import CaptureParams, simulate_fields, simulate_video
from gem3d.tools.capture.rig import default_rig, field_camera
from gem3d.tools.face.render import render
from gem3d.tools.synth import surfaces

from .capture_scores import evaluate_video

TARGETS = {"wrong_share": 0.005, "correct_share": 0.90, "depth_rms_mm": 0.5}
SPEED_TARGETS_MS = {"simulate": 150.0, "decode": 10.0}
NOISE_SCALES = (0.0, 0.5, 1.0, 2.0, 4.0)
SPEEDS = ((0.0, 0.0), (50.0, 15.0), (100.0, 30.0), (200.0, 60.0), (300.0, 90.0))
_DIRECTION = np.array([0.48, 0.36, 0.8])  # unit: sideways, down and away at once
_PIVOT = (0.0, 60.0, 790.0)  # a neck: 90 mm behind and 60 mm below the surface's centre


def _shapes() -> dict[str, surfaces.Surface]:
    return {
        "plane": surfaces.plane(160.0, 200.0),
        "sphere": surfaces.sphere(75.0),
        "bumpy": surfaces.bumpy_sheet(),
    }


def motion(speed_mm_s: float, turn_deg_s: float) -> surfaces.RigidMotion:
    """The benchmark's head-like motion at a given speed and rate of turn."""
    return surfaces.RigidMotion(tuple(speed_mm_s * _DIRECTION), (0.0, turn_deg_s, 0.0), _PIVOT)


def _case(shape: surfaces.Surface, move: surfaces.RigidMotion, params: CaptureParams,
          frames: int, seed: int, texture: np.ndarray | None = None) -> dict:  # fmt: skip
    rig = default_rig()
    look = {"uv": shape.uv, "texture": texture} if texture is not None else {}
    albedo = surfaces.checker_albedo(shape.uv) if texture is None else None
    video = simulate_video(rig, lambda t: move.at(shape.vertices, t), shape.faces, frames,
                           albedo, params=params, seed=seed, return_truth=True, **look)  # fmt: skip
    return evaluate_video(rig, video)


def _median_ms(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def run(repeat: int = 5, frames: int = 8, seed: int = 0) -> dict:
    """Time and score the capture simulation and decoding.

    Parameters
    ----------
    repeat : int
        Timed runs per speed measurement (after a warm-up); medians are reported.
    frames : int
        Frames per accuracy video (the first is not scored: it has no geometry).
    seed : int
        Noise seed.

    Returns
    -------
    dict
        ``speed`` (``vertices``, ``simulate_ms``, ``simulate_truth_ms``, ``decode_ms``,
        ``decode_points``), ``cases`` (name -> :func:`evaluate_video` summary: every
        shape static and moving at default noise, plus ``bumpy_moving_strict``: all
        visible boundaries, no interior margin, and ``cluttered_*``: the dome behind two
        balls, occluding and shadowing it, with a blotchy texture), ``noise_sweep`` (noise scale ->
        summary, bumpy dome moving), ``speed_sweep`` ("v mm/s, w deg/s" -> summary,
        bumpy dome), ``targets``, ``speed_targets_ms``, ``threads``.
    """
    pinned = None
    if hasattr(os, "sched_getaffinity"):
        pinned = os.sched_getaffinity(0)
        os.sched_setaffinity(0, {min(pinned)})
    try:
        return _run(repeat, frames, seed, pinned)
    finally:
        if pinned is not None:
            os.sched_setaffinity(0, pinned)


def _run(repeat: int, frames: int, seed: int, pinned: set[int] | None) -> dict:
    rig = default_rig()
    shapes = _shapes()
    params = CaptureParams()
    result: dict = {
        "repeat": repeat,
        "frames": frames,
        "threads": "process pinned to 1 CPU" if pinned is not None else "not pinned",
        "python": platform.python_version(),
        "targets": TARGETS,
        "speed_targets_ms": SPEED_TARGETS_MS,
    }
    result["speed"] = _speed(rig, shapes["bumpy"], repeat, seed)
    move = motion(100.0, 30.0)
    still = motion(0.0, 0.0)
    cases = {}
    for name, shape in shapes.items():
        cases[f"{name}_static"] = _case(shape, still, params, frames, seed)
        cases[f"{name}_moving"] = _case(shape, move, params, frames, seed)
    rig_video = simulate_video(
        rig, lambda t: move.at(shapes["bumpy"].vertices, t), shapes["bumpy"].faces, frames,
        surfaces.checker_albedo(shapes["bumpy"].uv), params=params, seed=seed,
        return_truth=True,
    )  # fmt: skip
    cases["bumpy_moving_strict"] = evaluate_video(rig, rig_video, margin_px=0)
    clutter, blotches = surfaces.cluttered_scene(), surfaces.blotchy_texture(seed=1)
    cases["cluttered_static"] = _case(clutter, still, params, frames, seed, blotches)
    cases["cluttered_moving"] = _case(clutter, move, params, frames, seed, blotches)
    result["cases"] = cases
    result["noise_sweep"] = {
        f"{s:g}": _case(shapes["bumpy"], move, params.with_noise_scale(s), frames, seed)
        for s in NOISE_SCALES
    }
    result["speed_sweep"] = {
        f"{v:g} mm/s, {w:g} deg/s": _case(shapes["bumpy"], motion(v, w), params, frames, seed)
        for v, w in SPEEDS
    }
    return result


def _speed(rig, shape: surfaces.Surface, repeat: int, seed: int) -> dict:
    move = motion(100.0, 30.0)
    albedo = surfaces.checker_albedo(shape.uv)
    rng = np.random.default_rng(seed)
    counter = iter(range(10**9))

    def simulate(truth: bool = False) -> object:
        k = next(counter)
        t0, t1 = k / 30.0, k / 30.0 + 1.0 / 60.0
        pair = (move.at(shape.vertices, t0), move.at(shape.vertices, t1))
        return simulate_fields(rig, pair, shape.faces, albedo, frame_index=k, seed=rng,
                               return_truth=truth)  # fmt: skip

    simulate()  # warm-up (JIT compile or cache load)
    simulate(True)
    sim_ms = _median_ms(simulate, repeat)
    sim_truth_ms = _median_ms(lambda: simulate(True), repeat)
    video = list(simulate_video(rig, lambda t: move.at(shape.vertices, t), shape.faces,
                                repeat + 2, albedo, seed=seed))  # fmt: skip
    decoder = Decoder(rig)
    decoder.decode(video[0])  # warm-up, first frame
    decoder.decode(video[1])
    times, points = [], []
    for fields in video[2:]:
        t0 = time.perf_counter()
        out = decoder.decode(fields)
        times.append(time.perf_counter() - t0)
        points.append(len(out.points))
    camera = field_camera(rig)
    still = move.at(shape.vertices, 0.0)
    render_ms = _median_ms(lambda: render(still, shape.faces, camera, vertex_colors=albedo), repeat)
    graycode_ms = _graycode_decode_ms(rig, shape, albedo, seed)
    decode_ms = 1e3 * float(np.median(times))
    return {
        "vertices": len(shape.vertices),
        "quads": len(shape.faces),
        "render_ms": render_ms,
        "simulate_over_render": sim_ms / render_ms,
        "graycode_decode_ms": graycode_ms,
        "graycode_over_bcsl_decode": graycode_ms / decode_ms,
        "simulate_ms": sim_ms,
        "simulate_truth_ms": sim_truth_ms,
        "decode_ms": decode_ms,
        "decode_points": float(np.mean(points)),
    }


def _graycode_decode_ms(rig, shape: surfaces.Surface, albedo: np.ndarray, seed: int) -> float:
    """The peer: OpenCV decoding one Gray-code reconstruction of the same static shape."""
    from gem3d.eval.graycode_baseline import Scene, capture_graycode, decode_graycode

    scene = Scene("bumpy", shape.vertices, shape.faces, albedo)
    frames, _ = capture_graycode(rig, scene, CaptureParams(), np.random.default_rng(seed))
    start = time.perf_counter()
    decode_graycode(rig, frames)
    return 1e3 * (time.perf_counter() - start)


def _passes(summary: dict) -> bool:
    return bool(
        summary["wrong_share"] <= TARGETS["wrong_share"]
        and summary["correct_share"] >= TARGETS["correct_share"]
        and summary["depth_rms_mm"] <= TARGETS["depth_rms_mm"]
    )


def speed_met(result: dict, step: str) -> bool:
    """Whether one frame's `step` ("simulate" or "decode") is within its time target."""
    return bool(result["speed"][f"{step}_ms"] <= result["speed_targets_ms"][step])


def _verdict(met: bool) -> str:
    return "met" if met else "MISSED"


def _accuracy_targets() -> str:
    return (
        f"wrong <= {100 * TARGETS['wrong_share']:.1f}%, correct >= "
        f"{100 * TARGETS['correct_share']:.0f}%, depth RMS <= {TARGETS['depth_rms_mm']} mm"
    )


def _scores(s: dict) -> str:
    return (
        f"correct {100 * s['correct_share']:.2f}%, wrong {100 * s['wrong_share']:.2f}%, "
        f"depth RMS {s['depth_rms_mm']:.3f} mm"
    )


def headline(result: dict) -> list[dict]:
    """Simulating and decoding one frame (against rendering once and the Gray-code peer), the
    moving bumpy dome's accuracy, and how many of the default cases meet the accuracy targets."""
    sp, tgt = result["speed"], result["speed_targets_ms"]
    cases = result["cases"]
    passed = sum(_passes(c) for c in cases.values())
    return [
        {
            "figure": "simulate one frame",
            "value": f"{sp['simulate_ms']:.1f} ms/frame",
            "target": f"<= {tgt['simulate']:.0f} ms/frame",
            "ratio": f"{sp['simulate_over_render']:.1f}x vs rendering once",
            "met": speed_met(result, "simulate"),
        },
        {
            "figure": "decode one frame",
            "value": f"{sp['decode_ms']:.2f} ms/frame",
            "target": f"<= {tgt['decode']:.0f} ms/frame",
            "ratio": f"peer/ours {sp['graycode_over_bcsl_decode']:.0f}x (OpenCV Gray code)",
            "met": speed_met(result, "decode"),
        },
        {
            "figure": "accuracy, bumpy dome moving",
            "value": _scores(cases["bumpy_moving"]),
            "target": _accuracy_targets(),
            "ratio": "",
            "met": _passes(cases["bumpy_moving"]),
        },
        {
            "figure": "accuracy, cases within targets",
            "value": f"{passed}/{len(cases)} cases",
            "target": f"{len(cases)}/{len(cases)}",
            "ratio": "",
            "met": passed == len(cases),
        },
    ]


def _line(label: str, s: dict) -> str:
    return (
        f"  {label:<20} correct {100 * s['correct_share']:6.2f}%  wrong "
        f"{100 * s['wrong_share']:5.2f}%  rejected {100 * s['rejected_share']:6.2f}%  depth "
        f"RMS {s['depth_rms_mm']:.3f} p95 {s['depth_p95_mm']:.3f}  to-surface RMS "
        f"{s['surface_rms_mm']:.3f} mm  >2mm {100 * s['outlier_share']:.2f}%  "
        f"{s['points_per_frame']:5.0f} pts  {'ok' if _passes(s) else 'MISS'}"
    )


def format_report(result: dict) -> str:
    """A short human-readable report of :func:`run`'s result.

    Parameters
    ----------
    result : dict
        As returned by :func:`run`.

    Returns
    -------
    str
    """
    sp = result["speed"]
    tgt = result["speed_targets_ms"]
    lines = [
        f"capture benchmark: median of {result['repeat']}, {result['threads']}",
        f"  simulate one frame ({sp['vertices']} vertices)        {sp['simulate_ms']:7.1f} ms"
        f"  (target {tgt['simulate']:.0f}: {_verdict(speed_met(result, 'simulate'))})",
        f"  simulate one frame with ground truth         {sp['simulate_truth_ms']:7.1f} ms",
        f"  baseline: render the same mesh once           {sp['render_ms']:7.1f} ms"
        f"  (simulate/render ratio {sp['simulate_over_render']:.1f})",
        f"  decode one frame ({sp['decode_points']:.0f} points)            "
        f"{sp['decode_ms']:7.2f} ms  (target {tgt['decode']:.0f}: "
        f"{_verdict(speed_met(result, 'decode'))})",
        f"  peer: OpenCV Gray-code decode of one reconstruction {sp['graycode_decode_ms']:7.0f} ms"
        f"  (peer/ours ratio {sp['graycode_over_bcsl_decode']:.0f})",
        f"accuracy over interior visible boundaries, {result['frames'] - 1} scored frames "
        f"per video (targets: {_accuracy_targets()})",
    ]
    lines += [_line(name, s) for name, s in result["cases"].items()]
    lines.append("noise sweep (bumpy dome, 100 mm/s + 30 deg/s; noise sd x scale)")
    lines += [_line(f"noise x{k}", s) for k, s in result["noise_sweep"].items()]
    lines.append("speed sweep (bumpy dome, default noise)")
    lines += [_line(k, s) for k, s in result["speed_sweep"].items()]
    return "\n".join(lines)


if __name__ == "__main__":
    print(format_report(run()))
