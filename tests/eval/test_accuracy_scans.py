"""`gem3d eval accuracy scans`: a perfect build scores zero, errors show, every layout is scored
and the command runs (all on a tiny configuration: one subject, a small scanner)."""

import json
import shutil
from dataclasses import replace

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from gem3d.dataset import open_file
from gem3d.eval import accuracy_scans
from gem3d.eval.accuracy_scans import format_report, run, score_scanned
from gem3d.tools.build.database import build
from gem3d.tools.cli.main import cli
from gem3d.tools.synth import population
from gem3d.tools.synth.scan_sim import ScanParams, simulate_scans
from gem3d.tools.synth.subjects_file import write_subjects

SMALL = ScanParams(width=320, height=240, focal_px=500.0)
TINY = {"videos": 1, "subjects": 1, "scanner": SMALL}
VIDEO = "F001_anger"


@pytest.fixture(scope="module")
def registered_db(tmp_path_factory):
    """A database built from one video's registered-layout scans (noise 0.1 mm)."""
    tmp = tmp_path_factory.mktemp("acc-scans")
    preset = replace(
        population.PRESETS["quick"], n_subjects=1, texture_size=128, probes_per_subject=0
    )
    write_subjects(tmp / "subjects.h5", population.Plan(preset, 0))
    simulate_scans(
        tmp / "subjects.h5", tmp / "scans", layout="registered", videos=["S01_anger"], seed=0
    )
    return build(tmp / "scans", tmp / "db.h5").output


def test_a_perfect_build_scores_zero_and_errors_show(registered_db, tmp_path):
    with open_file(registered_db) as db:
        noisy = score_scanned(db.video(VIDEO))
    assert noisy["layout"] == "registered" and noisy["frames"] == noisy["total_frames"] > 10
    assert 0.1 < noisy["coarse_rms_mm"] < 0.3  # sqrt(3) x 0.1 mm of simulated noise
    perfect = tmp_path / "perfect.h5"
    shutil.copy(registered_db, perfect)
    with h5py.File(perfect, "r+") as f:
        v = f[f"videos/{VIDEO}"]
        gt = {k: v[f"ground_truth/{k}"][()].astype(np.float64) for k in v["ground_truth"]}
        R, t = gt["rotation"], gt["translation"]
        for name in ("coarse", "dense"):
            v[name][...] = np.einsum("tij,tvj->tvi", R, gt[name]) + t[:, None]
        v["pose/rotation"][...], v["pose/translation"][...] = R, t
        v["labels/intensity"][...] = 0.5 * gt["intensity"] + 0.1  # a linear relation
    with open_file(perfect) as db:
        s = score_scanned(db.video(VIDEO))
    for key in ("coarse_rms_mm", "coarse_p95_mm", "dense_rms_mm"):
        assert s[key] < 1e-3, key
    assert s["rotation_deg"] < 0.05 and s["intensity_corr"] > 0.9999
    bump = np.zeros((268, 3))
    bump[:, 0] = np.where(np.arange(268) % 2, 2.0, -2.0)  # 2 mm, alternately left and right
    with h5py.File(perfect, "r+") as f:
        v = f[f"videos/{VIDEO}"]
        v["coarse"][3] = v["coarse"][3] + bump
        v["flags/valid"][5] = False  # a flagged frame is not scored
    with open_file(perfect) as db:
        s = score_scanned(db.video(VIDEO))
    assert s["frames"] == s["total_frames"] - 1
    assert s["coarse_rms_mm"] == pytest.approx(2.0 / np.sqrt(s["frames"]), rel=0.05)
    assert s["dense_rms_mm"] < 1e-3  # only the coarse mesh was changed


def test_every_layout_is_scored_on_a_tiny_configuration():
    result = run(seed=0, **TINY)
    assert list(result["layouts"]) == ["textured", "landmarks", "registered"]
    assert result["videos"] == ["S01_anger"] and result["subjects"] == 1
    means = {layout: r["mean"] for layout, r in result["layouts"].items()}
    for layout, m in means.items():
        assert m["frames"] > 0.8 * m["total_frames"] > 10, layout
        assert [r["video"] for r in result["layouts"][layout]["rows"]] == [VIDEO]
    assert means["registered"]["coarse_rms_mm"] < 0.3 and means["registered"]["rotation_deg"] < 0.5
    assert means["landmarks"]["coarse_rms_mm"] < 5.0 and means["textured"]["coarse_rms_mm"] < 10.0
    assert all(m["rotation_deg"] < 3.0 and m["intensity_corr"] > 0.5 for m in means.values())
    overall = np.mean([m["coarse_rms_mm"] for m in means.values()])
    assert result["mean"]["coarse_rms_mm"] == pytest.approx(overall)
    text = format_report(result)
    assert "320x240" in text and "mean of layouts" in text
    assert all(f"{layout:11s} {VIDEO}" in text for layout in means)
    json.dumps(result)  # the --json output


def test_the_command(monkeypatch):
    real = accuracy_scans.run
    monkeypatch.setattr(
        accuracy_scans, "run", lambda seed: real(seed=seed, layouts=("registered",), **TINY)
    )
    result = CliRunner().invoke(cli, ["eval", "accuracy", "scans", "--seed", "3", "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert out["seed"] == 3 and list(out["layouts"]) == ["registered"]
    assert out["layouts"]["registered"]["mean"]["coarse_rms_mm"] < 0.3
    result = CliRunner().invoke(cli, ["eval", "accuracy", "nope"])
    assert result.exit_code == 2 and "scans" in result.output


def test_an_unknown_layout_is_refused():
    with pytest.raises(ValueError, match="layout must be one of"):
        run(layouts=("painted",))
