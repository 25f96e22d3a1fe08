"""Edits scored against the simulator's truth, with the two editing baselines."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from gem3d.dataset import GemFile
from gem3d.eval.editing import edits_folder
from gem3d.eval.editing_metrics import (
    closest_style,
    mean_distance,
    plan_of,
    score_edits,
    segments,
    summary,
    target_meshes,
)
from gem3d.eval.results_file import read_results
from gem3d.tools.synth import population


def test_segments_and_the_closest_style_per_segment():
    assert segments(np.array([0, 1, 1, 0, 1, 0, 0, 1], bool)) == [
        slice(1, 3), slice(4, 5), slice(7, 8)
    ]  # fmt: skip
    errors = {"a": np.array([1.0, 1.0, 5.0, 5.0]), "b": np.array([2.0, 2.0, 1.0, 1.0])}
    total, chosen = closest_style(errors, [slice(0, 2), slice(2, 4)])
    assert chosen == ["a", "b"] and total.tolist() == [1.0, 1.0, 1.0, 1.0]


def test_the_truth_of_a_videos_own_expression_is_its_mesh(direct_db):
    """Oracle: the target mesh of the input's own expression, style and intensity is the
    input, up to blinks and involuntary motion."""
    with GemFile(direct_db) as f:
        plan = plan_of(f)
        video = f.video("S02_happiness")
        truth = video["ground_truth"]
        meshes = target_meshes(
            population.subject(plan, "S02"), "happiness", truth["intensity"][()].astype(float),
            truth["rotation"][()].astype(float), truth["translation"][()].astype(float),
        )  # fmt: skip
        style, dense = video.attrs["style"], np.asarray(video["dense"][()], float)
    error = mean_distance(dense, meshes[style])
    assert error.mean() < 0.3 and error.max() < 0.6
    others = [mean_distance(dense, m).mean() for s, m in meshes.items() if s != style]
    assert all(o > error.mean() for o in others)


def test_a_subjects_file_the_database_was_not_made_from_is_refused(direct_db, tmp_path):
    from dataclasses import replace

    from gem3d.eval.editing_metrics import NoGroundTruth, WrongSubjectsFile
    from gem3d.tools.synth.subjects_file import write_subjects

    other = tmp_path / "subjects.h5"
    tiny = replace(population.PRESETS["quick"], name="tiny", n_subjects=1, texture_size=128,
                   probes_per_subject=0)  # fmt: skip
    write_subjects(other, population.Plan(tiny, 3))
    with GemFile(direct_db) as f:
        with pytest.raises(WrongSubjectsFile, match="not among the database's source_ids"):
            plan_of(f, other)
        assert plan_of(f) == population.Plan.from_json(f.attrs["synthetic_plan"])
    stripped = tmp_path / "built.h5"  # a database with no plan of its own
    stripped.write_bytes(direct_db.read_bytes())
    with h5py.File(stripped, "a") as h5:
        del h5.attrs["synthetic_plan"]
    with GemFile(stripped) as f, pytest.raises(NoGroundTruth, match="--subjects"):
        plan_of(f)


@pytest.fixture(scope="module")
def edited_run(loso_runs):
    return loso_runs["gem3d"]


def test_the_papers_edits_are_kept_and_scored_against_both_baselines(direct_db, edited_run):
    results = read_results(edited_run)
    fired = results.edits["fired"]
    assert set(fired) == set(results.videos) and results.edits["mapping"]["gamma"] == 0.5
    files = sorted(p.stem for p in edits_folder(edited_run).glob("*.h5"))
    assert files == sorted(v for v, n in fired.items() if n)
    with GemFile(direct_db) as f:
        scores = score_edits(results, edited_run, f)
        sad = [v for v in results.videos if f.video(v).expression == "sadness" and fired[v]]
    assert sorted(s.video for s in scores) == sorted(sad) and scores
    for s in scores:
        assert s.outside_identical and s.fired == fired[s.video]
        assert np.isfinite([s.error, s.error_no_edit, s.error_random_apex]).all()
        assert s.random_apex_video.endswith("_anger")
        assert s.random_apex_video.split("_")[0] != s.video.split("_")[0]  # a training subject
        assert 0 <= s.hit_rate <= 1 and s.rigid_motion < s.error + s.error_no_edit
    total = summary(scores, 3)
    assert total["fired_frames"] == sum(s.fired for s in scores)
    assert total["trigger_videos"] == 3 and total["outside_identical"] == 1.0


def test_the_leaderboard_shows_the_editing_columns(direct_db, edited_run):
    from click.testing import CliRunner

    from gem3d.tools.cli.main import cli

    result = CliRunner().invoke(cli, ["eval", "leaderboard", str(edited_run), "--db",
                                      str(direct_db)])  # fmt: skip
    assert result.exit_code == 0, result.output
    header = result.stdout.splitlines()[0]
    assert "edit error mm" in header and "random apex mm" in header and "target hit" in header
    assert "Targets (set for the large protocol; checked here on loso)" in result.stdout
    assert "gem3d beats nn-raw on frame acc." in result.stdout
