"""Scoring registration against the truth: a perfect registration scores zero, errors show."""

from dataclasses import replace

import numpy as np
from click.testing import CliRunner

from gem3d.eval import accuracy_registration
from gem3d.eval.accuracy_registration import one_per_expression, score_video
from gem3d.tools.cli.main import cli
from gem3d.tools.face.topology import generic_model
from gem3d.tools.register.frame_fit import vertex_normals
from gem3d.tools.register.registered import RegisteredVideo
from gem3d.tools.synth import population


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
