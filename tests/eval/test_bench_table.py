"""The benchmarks' headline figures (`headline` of each gem3d.eval.bench_* module) agree with
their reports' verdicts, and `gem3d eval bench` with no stage prints them all in one table.

Results are built with the exact keys each `run` returns (the dataset and render benchmarks
also run for real, at their smallest); the command runs with every `run` replaced by one
returning those results.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from click.testing import CliRunner

from gem3d.eval import (
    bench_build,
    bench_capture,
    bench_dataset,
    bench_edit,
    bench_embed,
    bench_recognize,
    bench_registration,
    bench_render,
    bench_transfer,
)
from gem3d.eval import cli as eval_cli
from gem3d.tools.cli.main import cli

KEYS = {"figure", "value", "target", "ratio", "met"}


def well_formed(rows: list[dict]) -> list[dict]:
    assert rows
    for row in rows:
        assert set(row) == KEYS
        assert all(isinstance(row[k], str) for k in KEYS - {"met"})
        assert row["figure"] and row["value"]
        assert row["met"] is None or type(row["met"]) is bool  # not np.bool_: JSON
        assert (row["met"] is None) == (row["target"] == "")
    return rows


def verdicts(report: str) -> list[bool]:
    """The report's "met"/"MISSED" verdicts, in order."""
    return [word == "met" for word in re.findall(r"\b(met|MISSED)\)", report)]


def agreeing(module, result: dict) -> list[dict]:
    """The headline rows, well formed, their verdicts the report's (in the same order)."""
    rows = well_formed(module.headline(result))
    met = [row["met"] for row in rows if row["met"] is not None]
    assert met == verdicts(module.format_report(result))
    return rows


# results of the shape each run() returns


def _measured(videos: int, worker_mb: float) -> dict:
    return {
        "seconds": 1.0, "build_process_mb": 190.0, "worker_mb": worker_mb, "videos": videos,
        "frames": 20 * videos, "largest_video_mb": 10.0, "database_mb": 10.0 * videos,
        "file_mb": 4.0 * videos,
    }  # fmt: skip


def build_result(two_workers_s: float = 110.0, worker_mb: float = 402.5) -> dict:
    return {
        "preset": "quick", "videos": 24, "frames": 480, "one_worker_s": 200.0,
        "two_workers_s": two_workers_s, "speedup": 200.0 / two_workers_s,
        "memory": [_measured(6, 400.0), _measured(24, worker_mb)],
        "targets": bench_build.TARGETS,
    }  # fmt: skip


def _summary(correct: float = 0.95, wrong: float = 0.001, rms: float = 0.3) -> dict:
    f = np.float64  # as evaluate_video's shares are
    return {
        "frames": 7, "visible": 20000, "correct_share": f(correct), "wrong_share": f(wrong),
        "wrong_at_visible_share": f(wrong), "spurious_share": f(0.0), "rejected_share": f(0.04),
        "depth_rms_mm": rms, "depth_p95_mm": 2 * rms, "depth_bias_mm": 0.0,
        "depth_rms_all_mm": rms, "surface_rms_mm": rms, "surface_p95_mm": 2 * rms,
        "outlier_share": f(0.0), "points_per_frame": 3000.0,
    }  # fmt: skip


CAPTURE_CASES = [f"{s}_{m}" for s in ("plane", "sphere", "bumpy") for m in ("static", "moving")]
CAPTURE_CASES += ["bumpy_moving_strict", "cluttered_static", "cluttered_moving"]


def capture_result(simulate_ms: float = 120.0, decode_ms: float = 8.0, wrong: float = 0.001):
    cases = {name: _summary() for name in CAPTURE_CASES}
    cases["bumpy_moving"] = _summary(wrong=wrong)
    speed = {
        "vertices": 5000, "quads": 4900, "render_ms": 10.0,
        "simulate_over_render": simulate_ms / 10.0, "graycode_decode_ms": 400.0,
        "graycode_over_bcsl_decode": 400.0 / decode_ms, "simulate_ms": simulate_ms,
        "simulate_truth_ms": simulate_ms + 20.0, "decode_ms": decode_ms,
        "decode_points": 3000.0,
    }  # fmt: skip
    return {
        "repeat": 1, "frames": 8, "threads": "process pinned to 1 CPU", "python": "3.12",
        "targets": bench_capture.TARGETS, "speed_targets_ms": bench_capture.SPEED_TARGETS_MS,
        "speed": speed, "cases": cases,
        "noise_sweep": {f"{s:g}": _summary() for s in bench_capture.NOISE_SCALES},
        "speed_sweep": {f"{v:g} mm/s, {w:g} deg/s": _summary() for v, w in bench_capture.SPEEDS},
    }  # fmt: skip


def dataset_result() -> dict:
    return {
        "frames": 72, "write_gem3d_s": 0.9, "write_h5py_s": 0.8, "read_gem3d_s": 0.3,
        "read_h5py_s": 0.25, "write_ratio": 0.9 / 0.8, "read_ratio": 0.3 / 0.25,
    }  # fmt: skip


def edit_result(total_ms: float = 30.0) -> dict:
    return {
        "frames": 60, "fired": 60, "recognise_ms": 2.0, "edit_ms": 6.0,
        "render_ms": total_ms - 6.0, "total_ms": total_ms, "ratio_to_recognition": 3.0,
        "target_ms": bench_edit.TARGET_MS,
    }  # fmt: skip


def embed_result(speedup: float = 150.0, paths_s: float = 40.0) -> dict:
    return {
        "small": 5000, "six_runs_s": 0.02, "all_pairs_s": 0.02 * speedup, "speedup": speedup,
        "large": 100_000, "graph_s": 20.0, "paths_s": paths_s,
        "target_speedup": bench_embed.TARGET_SPEEDUP, "target_large_s": bench_embed.TARGET_LARGE_S,
    }  # fmt: skip


def recognize_result(stream_ms: float = 1.4) -> dict:
    return {
        "recall": 1.0, "training_points": 48600, "frames": 90, "stream_ms": stream_ms,
        "batch_ms": 1.5, "ratio_to_batch": stream_ms / 1.5, "same_posterior": True,
        "decision": "surprise", "model_build_s": 30.0, "target_ms": bench_recognize.TARGET_MS,
    }  # fmt: skip


def registration_result(registration_only_ms: float = 250.0) -> dict:
    return {
        "videos": 4, "frames": 80, "decode_ms": 50.0,
        "registration_ms": 50.0 + registration_only_ms,
        "registration_only_ms": registration_only_ms,
        "ratio_to_decoding": (50.0 + registration_only_ms) / 50.0,
        "target_ms": bench_registration.TARGET_MS,
    }  # fmt: skip


def render_result() -> dict:
    return {
        "mesh": {"vertices": 4860, "quads": 4720, "triangles": 9440, "covered_pixels": 100000,
                 "coverage_fraction": 0.33},
        "camera": {"width": 640, "height": 480, "fx": 1500.0},
        "repeat": 1, "threads": "process pinned to 1 CPU", "python": "3.12", "ours_ms": 5.0,
        "ours_render_ms": 15.0, "peer": {"name": "embreex (Embree 4)", "version": "4.3"},
        "peer_cast_ms": 10.0, "peer_build_cast_ms": 20.0, "ratio_cast": 2.0,
        "ratio_build_cast": 4.0, "pixels_both_hit": 99000, "max_depth_diff_mm": 1e-4,
        "median_depth_diff_mm": 1e-6, "coverage_mismatch": 3, "same_triangle_fraction": 0.999,
    }  # fmt: skip


def _transfer_row(resolution: str, solver: str, frame_ms: float, speedup: float) -> dict:
    return {
        "resolution": resolution, "solver": solver, "frame_ms": frame_ms,
        "refactorise_ms": frame_ms * speedup, "speedup": speedup,
        "target_ms": bench_transfer.TARGET_MS.get((resolution, solver)),
    }  # fmt: skip


def transfer_result() -> dict:
    rows = [
        _transfer_row("coarse", "splu", 0.5, 6.0),  # no time target: met on the speed-up
        _transfer_row("dense", "cholmod", 2.5, 8.0),  # over 2 ms: MISSED
        _transfer_row("dense", "splu", 3.0, 3.0),  # within 5 ms, speed-up short: MISSED
    ]
    return {"frames": 40, "rows": rows, "target_speedup": bench_transfer.TARGET_SPEEDUP}


RESULTS = {
    "build": build_result, "capture": capture_result, "dataset": dataset_result,
    "edit": edit_result, "embed": embed_result, "recognize": recognize_result,
    "registration": registration_result, "render": render_result, "transfer": transfer_result,
}  # fmt: skip
MODULES = {
    "build": bench_build, "capture": bench_capture, "dataset": bench_dataset,
    "edit": bench_edit, "embed": bench_embed, "recognize": bench_recognize,
    "registration": bench_registration, "render": bench_render, "transfer": bench_transfer,
}  # fmt: skip


def test_the_results_cover_every_benchmark():
    assert set(RESULTS) == set(MODULES) == set(eval_cli.BENCHMARKS)
    assert all(MODULES[s].__name__ == eval_cli.BENCHMARKS[s] for s in MODULES)


# each module's headline against its report


@pytest.mark.parametrize(
    ("two_workers_s", "worker_mb", "met"),
    [(110.0, 402.5, [True, True]), (150.0, 402.5, [False, True]), (110.0, 420.0, [True, False])],
)
def test_build_headline(two_workers_s, worker_mb, met):
    rows = agreeing(bench_build, build_result(two_workers_s, worker_mb))
    assert [row["met"] for row in rows] == met
    assert rows[1]["value"] == f"{worker_mb - 400.0:+.1f} MB"


@pytest.mark.parametrize(("simulate_ms", "decode_ms", "wrong"), [(120, 8, 0.001), (160, 12, 0.01)])
def test_capture_headline(simulate_ms, decode_ms, wrong):
    r = capture_result(simulate_ms, decode_ms, wrong)
    rows = well_formed(bench_capture.headline(r))
    report = bench_capture.format_report(r)
    assert [row["met"] for row in rows[:2]] == verdicts(report)  # simulate, decode
    case_ok = {
        line.split()[0]: line.endswith(" ok")
        for line in report.splitlines()
        if line.split()[0] in CAPTURE_CASES
    }
    assert set(case_ok) == set(CAPTURE_CASES)
    assert rows[2]["met"] == case_ok["bumpy_moving"] == (wrong <= 0.005)
    assert rows[3]["met"] == all(case_ok.values())
    assert rows[3]["value"] == f"{sum(case_ok.values())}/{len(CAPTURE_CASES)} cases"
    assert json.dumps(rows)  # python bools, not numpy's


def test_dataset_headline_of_a_real_run():
    r = bench_dataset.run(repeat=1, n_frames=2)
    rows = agreeing(bench_dataset, r)
    assert [row["met"] for row in rows] == [None, None]
    assert rows[0]["ratio"] == f"{r['write_ratio']:.2f}x vs bare h5py"
    assert rows[1]["ratio"] == f"{r['read_ratio']:.2f}x vs bare h5py"


@pytest.mark.parametrize(("total_ms", "met"), [(30.0, True), (70.0, False)])
def test_edit_headline(total_ms, met):
    rows = agreeing(bench_edit, edit_result(total_ms))
    assert [row["met"] for row in rows] == [None, met]
    assert rows[0]["ratio"] == "3.0x vs recognition alone"


@pytest.mark.parametrize(
    ("speedup", "paths_s", "met"),
    [(150.0, 40.0, [True, True]), (50.0, 40.0, [False, True]), (150.0, 110.0, [True, False])],
)
def test_embed_headline(speedup, paths_s, met):
    rows = agreeing(bench_embed, embed_result(speedup, paths_s))
    assert [row["met"] for row in rows] == met


@pytest.mark.parametrize(("stream_ms", "met"), [(1.4, True), (2.5, False)])
def test_recognize_headline(stream_ms, met):
    (row,) = agreeing(bench_recognize, recognize_result(stream_ms))
    assert row["met"] is met and row["figure"] == "streaming recognition"
    assert row["value"] == f"{stream_ms:.2f} ms/frame" and row["target"] == "<= 2 ms/frame"
    assert row["ratio"] == f"{stream_ms / 1.5:.1f}x vs batch recognition"


@pytest.mark.parametrize(("registration_only_ms", "met"), [(250.0, True), (350.0, False)])
def test_registration_headline(registration_only_ms, met):
    rows = agreeing(bench_registration, registration_result(registration_only_ms))
    assert [row["met"] for row in rows] == [None, met]


def test_render_headline_of_a_real_run_and_with_the_peer():
    r = bench_render.run(repeat=1)
    rows = agreeing(bench_render, r)
    assert rows[0]["value"] == f"{r['ours_ms']:.2f} ms/frame"
    rows = agreeing(bench_render, render_result())
    assert [row["met"] for row in rows] == [None, None]
    assert "peer/ours 2.0x cast only, 4.0x BVH build + cast" in rows[0]["ratio"]


def test_transfer_headline():
    rows = agreeing(bench_transfer, transfer_result())
    assert [row["met"] for row in rows] == [True, False, False]
    assert rows[0]["target"] == "speed-up >= 4x"
    assert rows[1]["target"] == "<= 2 ms/frame, speed-up >= 4x"


# the command


@pytest.fixture
def fake_runs(monkeypatch) -> dict:
    """Every benchmark's run replaced by one returning its result above; the options each
    was given, by stage."""
    given: dict = {}

    def fake(stage: str):
        def run(**options) -> dict:
            given[stage] = options
            return RESULTS[stage]()

        return run

    for stage, module in MODULES.items():
        monkeypatch.setattr(module, "run", fake(stage))
    return given


def _table_rows(output: str) -> list[list[str]]:
    lines = [line for line in output.splitlines() if line.startswith("| ")]
    return [[cell.strip() for cell in line.strip("|").split(" | ")] for line in lines[1:]]


def _expected_rows() -> list[dict]:
    headlines = {s: MODULES[s].headline(RESULTS[s]()) for s in eval_cli.BENCHMARKS}
    return [{"stage": s, **row} for s, rows in headlines.items() for row in rows]


def test_bench_without_a_stage_prints_one_table(fake_runs):
    result = CliRunner().invoke(cli, ["eval", "bench"])
    assert result.exit_code == 0, result.output
    assert result.stdout.splitlines()[0] == "| stage | figure | value | target | ratio | met |"
    expected = _expected_rows()
    met = {True: "met", False: "MISSED", None: ""}
    assert _table_rows(result.stdout) == [
        [r["stage"], r["figure"], r["value"], r["target"], r["ratio"], met[r["met"]]]
        for r in expected
    ]
    assert re.search(r"^total: \d+\.\d s for 9 stages$", result.stdout, re.M)
    assert list(fake_runs) == list(eval_cli.BENCHMARKS)
    assert all(options == {} for options in fake_runs.values())  # each module's own default
    assert all(f"] {stage} benchmark ..." in result.stderr for stage in eval_cli.BENCHMARKS)


def test_bench_without_a_stage_as_json_passes_repeat_when_given(fake_runs):
    result = CliRunner().invoke(cli, ["eval", "bench", "--json", "--repeat", "2"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout) == _expected_rows()
    assert all(options == {"repeat": 2} for options in fake_runs.values())


def test_a_failing_benchmark_is_a_row_and_the_exit_status(fake_runs, monkeypatch):
    def broken(**options) -> dict:
        raise RuntimeError("the measured build failed:\nTraceback ...\nValueError: no videos")

    monkeypatch.setattr(bench_build, "run", broken)
    result = CliRunner().invoke(cli, ["eval", "bench"])
    assert result.exit_code == 1
    rows = _table_rows(result.stdout)
    assert rows[0] == [
        "build", "benchmark",
        "failed: RuntimeError: the measured build failed: ... ValueError: no videos", "", "", "",
    ]  # fmt: skip
    assert {row[0] for row in rows} == set(eval_cli.BENCHMARKS)  # the others still ran
    assert "failed: build" in result.stderr


def test_bench_of_one_stage_is_unchanged(fake_runs):
    result = CliRunner().invoke(cli, ["eval", "bench", "recognize"])
    assert result.exit_code == 0, result.output
    assert result.stdout.strip() == bench_recognize.format_report(recognize_result())
    assert fake_runs == {"recognize": {"repeat": 3}}
