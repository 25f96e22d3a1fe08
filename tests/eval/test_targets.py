"""The targets stated on a run: met, MISSED or not run, from the paired rows and the edits."""

from __future__ import annotations

from types import SimpleNamespace

from gem3d.eval.targets import BEATEN, html, markdown, targets


def paired(method: str, frame_low: float, apex_low: float) -> dict:
    def test(low: float) -> dict:
        return {"difference": low + 0.02, "low": low, "high": low + 0.04, "p_value": 0.01}

    return {"reference": "gem3d", "method": method, "frame_accuracy": test(frame_low),
            "sequence_accuracy_apex": test(apex_low)}  # fmt: skip


def entry(name: str, editing: dict | None = None) -> SimpleNamespace:
    return SimpleNamespace(results=SimpleNamespace(name=name), editing=editing)


def test_each_statement_is_met_missed_or_not_run():
    edits = {"fired_frames": 40, "error_mm": 1.2, "error_no_edit_mm": 1.1,
             "error_random_apex_mm": 1.3}  # fmt: skip
    rows = [paired("nn-raw", 0.01, -0.02), paired("gem3d-euclidean", 0.0, 0.03)]
    found = {t.statement: t for t in targets([entry("gem3d", edits), entry("nn-raw")], rows)}
    assert len(found) == 2 * len(BEATEN) + 2
    assert found["gem3d beats nn-raw on frame acc. (interval above 0)"].verdict == "met"
    assert found["gem3d beats nn-raw on apex acc. (interval above 0)"].verdict == "MISSED"
    assert found["gem3d beats gem3d-euclidean on frame acc. (interval above 0)"].met is False
    assert found["gem3d beats gem3d-no-filter on apex acc. (interval above 0)"].met is None
    no_edit = found["gem3d's editing ground-truth error is below no edit"]
    apex = found["gem3d's editing ground-truth error is below random apex"]
    assert (no_edit.verdict, no_edit.figure) == ("MISSED", "1.200 vs 1.100 mm")
    assert apex.verdict == "met"
    text = markdown(list(found.values()), "kfold-10")
    assert "checked here on kfold-10" in text and "| MISSED |" in text
    assert "<table class='sortable' id='targets'>" in html(list(found.values()), "loso")


def test_without_edits_the_editing_targets_are_not_run():
    found = targets([entry("gem3d", {"fired_frames": 0})], [])
    assert all(t.met is None for t in found)
