"""`gem3d eval accuracy scans DB`: the fit residuals of a database of scans, without ground
truth, on the real scan's one-frame build; the preset form (no database) is unchanged."""

from __future__ import annotations

import json
import shutil

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from realscan import VIDEO, james_database

from gem3d.eval.accuracy_scans import format_report, run_databases
from gem3d.tools.cli.main import cli


@pytest.fixture(scope="module")
def james_db(tmp_path_factory):
    return james_database(tmp_path_factory.mktemp("james"))


def test_the_residuals_are_reported_per_video_and_overall(james_db):
    result = run_databases([james_db])
    (row,) = result["rows"]
    with h5py.File(james_db) as f:
        stored = {k: float(v[0]) for k, v in f[f"videos/{VIDEO}/residuals"].items()}
    assert row["video"] == VIDEO and row["layout"] == "landmarks" and row["frames"] == 1
    assert row["dense_median_mm"] == pytest.approx(stored["dense_to_scan_median"])
    assert row["dense_p95_mm"] == pytest.approx(stored["dense_to_scan_p95"])
    assert row["coarse_median_mm"] == pytest.approx(stored["coarse_to_scan_median"])
    assert row["landmarks_median_mm"] == pytest.approx(stored["landmarks_median"])
    assert row["landmarks_max_mm"] == pytest.approx(stored["landmarks_max"])
    assert result["overall"]["dense_median_mm"] == pytest.approx(row["dense_median_mm"])
    assert result["truth"] == [] and result["without"] == {}
    text = format_report(result)
    assert VIDEO in text and f"{row['dense_median_mm']:.2f}" in text and "\nall " in text


def test_the_command_reports_them_as_text_and_json(james_db, tmp_path):
    text = CliRunner().invoke(cli, ["eval", "accuracy", "scans", str(james_db)])
    assert text.exit_code == 0, text.output
    assert "fit residuals" in text.output and VIDEO in text.output
    out = CliRunner().invoke(cli, ["eval", "accuracy", "scans", str(james_db), "--json"])
    assert out.exit_code == 0, out.output
    parsed = json.loads(out.output)
    assert np.isfinite(parsed["overall"]["dense_p95_mm"]) and parsed["rows"][0]["video"] == VIDEO
    again = shutil.copy(james_db, tmp_path / "again.h5")
    two = CliRunner().invoke(cli, ["eval", "accuracy", "scans", str(james_db), str(again)])
    assert two.exit_code == 0 and two.output.count("fit residuals") == 2


def test_a_database_without_residuals_says_so(james_db, tmp_path):
    bare = tmp_path / "bare.h5"
    shutil.copy(james_db, bare)
    with h5py.File(bare, "r+") as f:
        del f[f"videos/{VIDEO}/residuals"]
    result = CliRunner().invoke(cli, ["eval", "accuracy", "scans", str(bare)])
    assert result.exit_code == 1 and "no video has fit residuals" in result.output
    assert "Traceback" not in result.output
