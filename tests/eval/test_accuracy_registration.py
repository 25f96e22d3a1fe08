"""Scoring registration against the truth: a perfect registration scores zero, errors show."""

import json
import shutil
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from gem3d.eval import accuracy_registration
from gem3d.eval.accuracy_registration import one_per_expression, run_databases, score_video
from gem3d.eval.error_pool import ErrorPool
from gem3d.eval.registration_score import FORMS, RESOLUTIONS
from gem3d.eval.score_database import score_database
from gem3d.tools.cli.main import cli
from gem3d.tools.face.topology import generic_model
from gem3d.tools.register.frame_fit import vertex_normals
from gem3d.tools.register.registered import RegisteredVideo
from gem3d.tools.synth import population
from gem3d.tools.synth.subjects_file import write_direct_database

EXPRESSIONS = ("anger", "disgust", "fear", "happiness", "sadness", "surprise")


def test_a_perfect_registration_scores_zero(registered_video):
    s = score_video(registered_video(np.random.default_rng(0)))
    for key in ("coarse_rms_mm", "coarse_all_frames_rms_mm", "dense_rms_mm", "mouth_p95_mm",
                "dense_mouth_p95_mm", "deformation_rms_mm"):  # fmt: skip
        assert s[key] < 1e-6, key
    assert s["rotation_deg"] < 1e-4 and s["translation_mm"] < 1e-6
    assert s["drift_px"] == 0.0 and s["lost"] == 0.0 and s["seen_fraction"] == 1.0
    assert s["frames"] == s["total_frames"] == 4
    assert s["intensity_corr"] > 1 - 1e-9


def test_vertex_noise_shows_as_its_rms_and_unseen_vertices_are_split_off(registered_video):
    s = score_video(registered_video(np.random.default_rng(1), error_mm=1.0, unseen_far=True))
    assert 1.3 < s["coarse_rms_mm"] < 1.8  # sqrt(3) x 1 mm, less what rigid alignment absorbs
    assert 0.4 < s["seen_fraction"] < 0.6
    assert s["seen_rms_mm"] > 1.0 and s["unseen_rms_mm"] > 1.0


def test_a_dense_mouth_error_shows_in_the_dense_mouth_figures_alone(registered_video):
    r = registered_video(np.random.default_rng(6))
    mouth = np.asarray(generic_model().dense_regions["mouth"])
    sign = np.where(np.arange(len(mouth)) % 2, 1.0, -1.0)[:, None]  # no rigid part
    offset = np.zeros_like(r.dense[0])
    offset[mouth] = 2.0 * sign * np.array([0.0, 0.0, 1.0])  # 2 mm along the depth
    r.dense = r.dense + np.einsum("tij,vj->tvi", r.rotation, offset)
    s = score_video(r)
    assert 1.8 < s["dense_mouth_p95_mm"] < 2.1 and 1.8 < s["dense_mouth_rms_mm"] < 2.1
    assert s["dense_rms_mm"] < s["dense_mouth_rms_mm"] and s["coarse_rms_mm"] < 1e-6


def test_one_video_per_expression_in_turn_from_the_next_subject():
    ids = [f"S0{s}_{e}" for s in (1, 2) for e in ("anger", "fear", "sadness")]
    chosen = one_per_expression(ids, {v: v.split("_")[1] for v in ids}, 4)
    assert chosen == ["S01_anger", "S02_fear", "S01_sadness", "S02_anger"]


def test_flagged_frames_are_left_out_of_the_score_but_not_of_the_all_frames_figure(
    registered_video,
):
    r = registered_video(np.random.default_rng(2))
    r.valid[2], r.reason[2] = False, 8  # bridged
    r.coarse[2] += np.random.default_rng(3).normal(0, 2.0, r.coarse[2].shape)
    s = score_video(r)
    assert s["frames"] == 3 and s["coarse_rms_mm"] < 1e-6
    assert 1.5 < s["coarse_all_frames_rms_mm"] < 2.0  # sqrt(3 x 4 / 4) ~ 1.7 mm


def _static(registered_video, rng) -> RegisteredVideo:
    """A perfect registration of a face that keeps the generic model's neutral shape."""
    r = registered_video(rng)
    T = r.n_frames
    neutral = generic_model().coarse_vertices.astype(np.float64)
    r.ground_truth["coarse"] = np.repeat(neutral[None], T, axis=0)
    r.coarse = np.einsum("tij,vj->tvi", r.rotation, neutral) + r.translation[:, None]
    return r


def _offset_in_head_frame(r: RegisteredVideo, offset: np.ndarray) -> RegisteredVideo:
    """`r` with every fitted coarse mesh moved by `offset` (V, 3) in the head frame."""
    r.coarse = r.coarse + np.einsum("tij,vj->tvi", r.rotation, offset)
    return r


def test_error_splits_into_along_the_normal_and_along_the_skin(registered_video):
    model = generic_model()
    truth = model.coarse_vertices.astype(np.float64)
    normals = vertex_normals(truth, model.coarse_faces)
    tangents = np.cross(normals, [0.0, 0.0, 1.0])
    tangents /= np.maximum(np.linalg.norm(tangents, axis=1, keepdims=True), 1e-9)
    sign = np.where(np.arange(len(truth)) % 2, 1.0, -1.0)[:, None]  # no rigid part
    still = np.random.default_rng(4)
    off_surface = score_video(
        _offset_in_head_frame(_static(registered_video, still), 1.0 * sign * normals)
    )
    sliding = score_video(
        _offset_in_head_frame(_static(registered_video, still), 1.0 * sign * tangents)
    )
    assert 0.9 < off_surface["normal_rms_mm"] < 1.05 and off_surface["tangential_rms_mm"] < 0.3
    assert sliding["normal_rms_mm"] < 0.3 and 0.9 < sliding["tangential_rms_mm"] < 1.05
    assert abs(sliding["reference_rms_mm"] - sliding["coarse_rms_mm"]) < 0.05  # every frame
    assert sliding["deformation_rms_mm"] < 0.05  # the same error each frame: no deformation


def test_the_command_writes_its_figures(monkeypatch, tmp_path):
    tiny = replace(population.PRESETS["quick"], n_subjects=1, texture_size=128)
    monkeypatch.setitem(population.PRESETS, "quick", tiny)
    real = accuracy_registration.run
    monkeypatch.setattr(
        accuracy_registration,
        "run",
        lambda seed, figures=None: real(seed=seed, videos=1, noise_levels=(), figures=figures),
    )
    result = CliRunner().invoke(
        cli, ["eval", "accuracy", "registration", "--figures", str(tmp_path / "figs")]
    )
    assert result.exit_code == 0, result.output
    figure = tmp_path / "figs" / "registration-errors.png"
    assert f"figure: {figure}" in result.output and figure.stat().st_size > 10_000
    assert "dmouth95" in result.output and "dense mouth p95" in result.output
    assert "with the feature points tracked perfectly" in result.output
    assert "from its own first frame" in result.output
    assert "tracked by Lucas-Kanade alone" in result.output
    assert "not to their edges and the mouth's corners in the texture" in result.output
    assert "neutrals the videos started from: S01_anger consensus" in result.output
    assert "the same videos scored as a built database is (seed 0" in result.output
    assert "coarse mesh (mm)" in result.output and "per subject" in result.output
    refused = CliRunner().invoke(cli, ["eval", "accuracy", "capture", "--figures", "x"])
    assert refused.exit_code == 2 and "draws no figures" in refused.output


def test_pose_translation_is_measured_at_the_head_not_at_the_camera(registered_video):
    r = registered_video(np.random.default_rng(5))
    turn = np.array([[np.cos(0.01), -np.sin(0.01), 0.0], [np.sin(0.01), np.cos(0.01), 0.0],
                     [0.0, 0.0, 1.0]])  # fmt: skip
    r.rotation, r.translation = r.rotation.copy(), r.translation.copy()  # not the truth's
    r.rotation[1:] = r.rotation[1:] @ turn  # 0.57 deg off, about the head's own origin
    r.translation[3] += (0.0, 0.0, 2.0)  # the last frame's head 2 mm too far
    s = score_video(r)
    assert abs(s["rotation_deg"] - 0.75 * np.degrees(0.01)) < 1e-6
    assert abs(s["translation_mm"] - 0.5) < 1e-6  # 2 mm in one of 4 frames


# --- scoring a built database (every video, every frame) -------------------------------------

#: written straight from the truth (its meshes ARE the truth); two subjects for its splits,
#: the first one's six basic videos kept
ORACLE = replace(
    population.PRESETS["quick"], name="oracle", n_subjects=2, texture_size=128,
    probes_per_subject=0,
)  # fmt: skip
SCORED = ("rms_mm", "p95_mm", "mouth_rms_mm", "mouth_p95_mm")


@pytest.fixture(scope="module")
def oracle_db(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("oracle") / "oracle.h5"
    write_direct_database(path, population.Plan(ORACLE, 7))
    with h5py.File(path, "r+") as f:
        for video_id in [v for v in f["videos"] if not v.startswith("S01_")]:
            del f["videos"][video_id]
    return path


def _changed(oracle_db: Path, tmp_path: Path, change, name: str = "db.h5") -> Path:
    """A copy of the oracle database with `change(video_group)` applied to every video."""
    path = tmp_path / name
    shutil.copy(oracle_db, path)
    with h5py.File(path, "r+") as f:
        for video in f["videos"].values():
            change(video)
    return path


def _figures(score: dict, res: str, form: str) -> list[float]:
    s = score[res][form]
    return [s[k] for k in SCORED] + [r[k] for r in s["regions"].values() for k in SCORED[:2]]


def test_an_oracle_database_scores_zero_in_every_form(oracle_db):
    result = run_databases([oracle_db])
    assert len(result["videos"]) == 6 and result["skipped"] == []
    assert sorted(result["expressions"]) == sorted(EXPRESSIONS)
    for s in [*result["videos"], *result["expressions"].values(), result["pooled"]]:
        for res in RESOLUTIONS:
            for form in FORMS:
                assert max(_figures(s, res, form)) < 1e-3, (res, form)
        assert max(s["rotation"].values()) < 1e-3
        assert s["flagged_frames"] == 0 and s["scored_frames"] == s["frames"] > 0
    assert set(result["pooled"]["coarse"]["camera"]["regions"]) >= {"mouth", "jaw", "eyes"}
    assert all(result["checks"].values())


def _shift(video, d=(3.0, 0.0, 0.0)) -> None:
    """Every posed mesh and the head pose moved 3 mm along x: a rigid offset in the camera."""
    for key in ("coarse", "dense", "pose/translation"):
        video[key][...] = video[key][()] + np.float32(d)


def _tilt(video, degrees=2.0) -> None:
    """The head frame turned by a constant rotation Q (R' = R Q), the meshes as they were."""
    a = np.radians(degrees)
    q = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(a), -np.sin(a)], [0.0, np.sin(a), np.cos(a)]])
    video["pose/rotation"][...] = video["pose/rotation"][()] @ q.astype(np.float32)


def test_a_rigid_offset_shows_in_the_camera_frame_and_vanishes_with_the_pose(oracle_db, tmp_path):
    moved = run_databases([_changed(oracle_db, tmp_path, _shift)])["pooled"]
    for res in RESOLUTIONS:
        assert all(abs(x - 3.0) < 0.01 for x in _figures(moved, res, "camera"))
        assert max(_figures(moved, res, "local")) < 1e-3  # the pose moved with the meshes
        assert max(_figures(moved, res, "procrustes")) < 1e-3
    assert max(moved["rotation"].values()) < 1e-3
    tilted_db = run_databases([_changed(oracle_db, tmp_path, _tilt, "tilt.h5")])
    assert abs(tilted_db["subjects"]["S01"]["absolute_mean_deg"] - 2.0) < 1e-3
    tilted = tilted_db["pooled"]
    assert max(_figures(tilted, "coarse", "camera")) < 1e-3  # the meshes are right
    assert tilted["coarse"]["local"]["rms_mm"] > 1.0  # the head frame's tilt shows locally
    assert max(_figures(tilted, "coarse", "procrustes")) < 1e-3
    assert abs(tilted["rotation"]["absolute_mean_deg"] - 2.0) < 1e-3
    assert tilted["rotation"]["relative_max_deg"] < 1e-3  # constant: the relative figure hides it


def _mouth_offset(mouth: np.ndarray):
    """A change moving the coarse mouth vertices 2 mm along the head's depth, alternately
    forward and back (no rigid part to speak of)."""
    sign = np.where(np.arange(len(mouth)) % 2, 1.0, -1.0)[:, None]
    offset = np.zeros((generic_model().coarse_vertices.shape[0], 3))
    offset[mouth] = 2.0 * sign * np.array([0.0, 0.0, 1.0])

    def change(video) -> None:
        rotation = video["pose/rotation"][()].astype(np.float64)
        moved = video["coarse"][()] + np.einsum("tij,vj->tvi", rotation, offset)
        video["coarse"][...] = moved.astype(np.float32)

    return change


def test_a_mouth_offset_raises_the_mouth_figures_alone(oracle_db, tmp_path):
    with h5py.File(oracle_db) as f:
        mouth = f["model/regions/mouth/coarse_index"][()]
    result = run_databases([_changed(oracle_db, tmp_path, _mouth_offset(mouth))])
    for s in [*result["videos"], result["pooled"]]:
        for form in FORMS:
            c = s["coarse"][form]
            assert 1.9 < c["mouth_rms_mm"] < 2.1 and 1.9 < c["mouth_p95_mm"] < 2.1, form
            others = [r["rms_mm"] for name, r in c["regions"].items() if name != "mouth"]
            assert max(others) < (0.25 if form == "procrustes" else 1e-3), form
            assert 0.5 < c["rms_mm"] < c["mouth_rms_mm"]
            assert max(_figures(s, "dense", form)) < 1e-3  # the dense mesh is untouched
    assert abs(result["headline"]["worst_video_coarse_mouth_p95_mm"] - 2.0) < 0.1


def _flag(video) -> None:
    """Frames 2 and 3 flagged bridged and 5 mm off; the rest exact."""
    video["flags/valid"][2:4] = False
    video["flags/reason"][2:4] = 8
    for key in ("coarse", "dense"):
        video[key][2:4] = video[key][2:4] + np.float32([0.0, 0.0, 5.0])


def test_flagged_frames_are_counted_apart_not_scored(oracle_db, tmp_path):
    path = _changed(oracle_db, tmp_path, _flag)
    result = run_databases([path])
    pooled = result["pooled"]
    n = 2 * len(result["videos"])
    assert pooled["flagged_frames"] == n and pooled["flagged_reasons"] == {"bridged": n}
    assert pooled["scored_frames"] == pooled["frames"] - n
    for res in RESOLUTIONS:
        for form in FORMS:
            assert max(_figures(pooled, res, form)) < 1e-3
        assert abs(pooled["flagged_camera_rms_mm"][res] - 5.0) < 0.01
    assert all(v["flagged_frames"] == 2 for v in result["videos"])
    figures = tmp_path / "figs"
    text = CliRunner().invoke(
        cli, ["eval", "accuracy", "registration", str(path), "--figures", str(figures)]
    )
    assert text.exit_code == 0, text.output
    assert "bridged 2" in text.output and "[all]" in text.output and "mouth" in text.output
    maps = sorted(figures.glob("registration-errors-*.png"))  # a sheet per expression
    assert [m.stem.rsplit("-", 1)[1] for m in maps] == sorted(EXPRESSIONS)
    assert f"figure: {maps[0]}" in text.output and maps[0].stat().st_size > 10_000


def test_the_command_scores_databases_and_their_spread(oracle_db, tmp_path):
    shifted = _changed(oracle_db, tmp_path, _shift)
    one = CliRunner().invoke(cli, ["eval", "accuracy", "registration", str(oracle_db), "--json"])
    assert one.exit_code == 0, one.output
    assert json.loads(one.output)["headline"]["coarse_rms_mm"] < 1e-3
    two = CliRunner().invoke(
        cli, ["eval", "accuracy", "registration", str(oracle_db), str(shifted), "--json"]
    )
    assert two.exit_code == 0, two.output
    s = json.loads(two.output)["spread"]
    rms = s["figures"]["coarse_rms_mm"]
    assert rms["min"] < 1e-3 and abs(rms["max"] - 3.0) < 0.01 and abs(rms["mean"] - 1.5) < 0.01
    assert s["worst_video"]["draw"] == str(shifted) and not s["every_draw_met"]["coarse_rms_mm"]
    refused = CliRunner().invoke(
        cli, ["eval", "accuracy", "registration", str(oracle_db), "--seed", "1"]
    )
    assert refused.exit_code == 2 and "scored as built" in refused.output
    refused = CliRunner().invoke(cli, ["eval", "accuracy", "capture", str(oracle_db)])
    assert refused.exit_code == 2 and "scores no database" in refused.output


def test_several_seeds_report_each_and_the_spread(oracle_db, tmp_path, monkeypatch):
    shifted = _changed(oracle_db, tmp_path, _shift)
    scores = {0: score_database(oracle_db), 1: score_database(shifted)}
    monkeypatch.setattr(accuracy_registration, "run", lambda seed: {"seed": seed,
                        "score": scores[seed]})  # fmt: skip
    monkeypatch.setattr(accuracy_registration, "_format_preset", lambda r: f"seed {r['seed']}")
    result = CliRunner().invoke(cli, ["eval", "accuracy", "registration", "--seeds", "0,1"])
    assert result.exit_code == 0, result.output
    assert "seed 0" in result.output and "seed 1" in result.output
    assert "spread over draws" in result.output and "targets missed on some draw" in result.output
    assert "worst video" in result.output and "of seed 1" in result.output
    bad = CliRunner().invoke(cli, ["eval", "accuracy", "registration", "--seeds", "0,x"])
    assert bad.exit_code == 2


def test_pooled_percentiles_match_numpy_in_bounded_memory():
    rng = np.random.default_rng(8)
    a, b = rng.gamma(2.0, 1.0, 50_000), rng.gamma(3.0, 0.5, 20_000)
    pool, other = ErrorPool(), ErrorPool()
    pool.add(a)
    other.add(b)
    pool.merge(other)
    both = np.concatenate([a, b])
    for q in (50, 95, 99):
        assert abs(pool.percentile(q) - np.percentile(both, q)) < 2e-3 * np.percentile(both, q)
    assert abs(pool.rms - np.sqrt((both**2).mean())) < 1e-9 and pool.max == both.max()
    assert abs(pool.mean - both.mean()) < 1e-9 and ErrorPool().percentile(95) != 0.0
