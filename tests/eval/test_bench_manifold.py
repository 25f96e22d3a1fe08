"""The manifold's benchmarks run and report what they measure (not their speed)."""

from __future__ import annotations

from gem3d.eval import bench_embed, bench_transfer


def test_the_embedding_benchmark_reports_its_ratio_and_its_large_run():
    r = bench_embed.run(small=400, large=1_500)
    assert r["small"] == 400 and r["large"] == 1_500
    assert r["speedup"] > 1 and r["graph_s"] > 0 and r["paths_s"] > 0
    text = bench_embed.format_report(r)
    assert "400 points" in text and "1500 points" in text and "target" in text


def test_the_transfer_benchmark_names_its_solver_and_baseline(monkeypatch):
    monkeypatch.setattr(bench_transfer, "FRAMES", 12)
    r = bench_transfer.run(repeat=1)
    assert {row["resolution"] for row in r["rows"]} == {"coarse", "dense"}
    assert all(row["solver"] in ("cholmod", "splu") and row["speedup"] > 1 for row in r["rows"])
    assert "refactorise" in bench_transfer.format_report(r)


def test_the_recognition_benchmark_streams_what_the_batch_gives():
    from gem3d.eval import bench_recognize

    r = bench_recognize.run(repeat=1, videos=12)
    assert r["training_points"] == 12 * bench_recognize.FRAMES and r["same_posterior"]
    assert r["recall"] == 1.0
    assert r["decision"] == "surprise" and "streaming" in bench_recognize.format_report(r)


def test_the_editing_benchmark_times_editing_and_rendering_apart():
    from gem3d.eval import bench_edit

    r = bench_edit.run(repeat=1)
    assert r["fired"] > 0 and r["edit_ms"] > 0 and r["render_ms"] > 0
    assert abs(r["total_ms"] - r["edit_ms"] - r["render_ms"]) < 1e-6
    assert "editing + rendering" in bench_edit.format_report(r)
