"""gem3d build on a real head scan (menpo3d's "james", tests/data/menpo3d-james, BSD 3-clause):
built from its LJSON landmarks; the same scan in metres is refused naming the unit before any
shard, and with --units m gives the same fit; its landmarks shuffled are flagged and the
summary names the video. One frame each (a fit is about 7 s)."""

from __future__ import annotations

import numpy as np
import pytest
from probe import run
from realscan import EXPRESSION_FOLDER, SUBJECT, VIDEO, james_folder

from gem3d.dataset import open_file, validate
from gem3d.tools.build.shards import shard_folder


def built(tmp_path, name, *options, **layout):
    """Build a scans folder of the real scan with `options`; the probe and the database."""
    source = james_folder(tmp_path / name, **layout)
    out = tmp_path / f"{name}.h5"
    return run(["build", str(source), "-o", str(out), *options], tmp_path), source, out


def coarse(db):
    with open_file(db) as f:
        return np.asarray(f.h5[f"videos/{VIDEO}/coarse"][()]), np.asarray(
            f.h5[f"videos/{VIDEO}/flags/reason"][()]
        )


@pytest.fixture(scope="module")
def mm_build(tmp_path_factory):
    probe, _, out = built(tmp_path_factory.mktemp("real"), "mm")
    assert probe.code == 0, probe.stderr
    return probe, out


def test_the_real_scan_builds_from_its_ljson_landmarks(mm_build):
    probe, out = mm_build
    assert "flagged frames: none" in probe.stderr + probe.stdout
    assert validate(out) == []
    mesh, reason = coarse(out)
    assert mesh.shape == (1, 268, 3) and np.isfinite(mesh).all() and reason.tolist() == [0]


def test_the_scan_in_metres_is_refused_and_with_units_m_gives_the_same_fit(mm_build, tmp_path):
    probe, source, out = built(tmp_path, "m", scale=0.001)
    probe.assert_clean_failure(1)
    line = probe.lines[0]
    assert f"{source}/{SUBJECT}/{EXPRESSION_FOLDER}/0000.obj" in line
    assert "looks like metres" in line and "--units m" in line
    assert not out.exists() and not shard_folder(out).exists()
    probe, _, converted = built(tmp_path, "m2", "--units", "m", scale=0.001)
    assert probe.code == 0, probe.stderr
    in_mm, _ = coarse(mm_build[1])
    in_m, _ = coarse(converted)
    np.testing.assert_allclose(in_m, in_mm, atol=1e-3)  # float32 mm: the same fit


def test_shuffled_landmarks_are_flagged_and_the_summary_names_the_video(tmp_path):
    order = np.random.default_rng(25).permutation(68)
    probe, _, out = built(tmp_path, "shuffled", permutation=order)
    assert probe.code == 0, probe.stderr
    text = probe.stderr + probe.stdout
    assert "flagged frames: implausible_landmarks 1" in text
    assert f"implausible_landmarks in {VIDEO}" in text
    assert "mm RMS from the generic model's feature points" in text
    _, reason = coarse(out)
    assert reason.tolist() == [10] and validate(out) == []


def test_a_landmark_convention_other_than_the_files_is_refused_before_any_shard(tmp_path):
    probe, source, out = built(tmp_path, "bu", "--landmarks", "bu4dfe83")
    probe.assert_clean_failure(1)
    assert f"{source}/{SUBJECT}/{EXPRESSION_FOLDER}/0000.ljson" in probe.lines[0]
    assert "holds ibug68 landmarks, not bu4dfe83 (--landmarks)" in probe.lines[0]
    assert not shard_folder(out).exists()


def test_units_and_landmarks_are_for_scans_only(tmp_path):
    probe = run(["build", str(tmp_path / "captures.h5"), "-o", str(tmp_path / "db.h5"),
                 "--units", "m"], tmp_path)  # fmt: skip
    assert probe.code == 2 and "--units and --landmarks are for a folder of scans" in probe.stderr
