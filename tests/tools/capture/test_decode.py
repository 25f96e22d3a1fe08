"""Tests of structured-light decoding (gem3d.tools.capture.decode) and its accuracy scoring."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from gem3d.eval.capture_scores import (
    evaluate_video,
    score_frame,
    summarize,
    visible_boundaries,
)
from gem3d.tools.capture.boundary_tracking import REASONS
from gem3d.tools.capture.decode import (
    FRAME_REASONS,
    DecodedFrame,
    Decoder,
    DecoderParams,
    decode_video,
)
from gem3d.tools.capture.field_sim import CaptureParams, simulate_video
from gem3d.tools.capture.rig import default_rig
from gem3d.tools.synth import surfaces

RIG = default_rig()
CAPTURE = Path(__file__).resolve().parents[3] / "tools" / "capture"
SCHEMA = Path(__file__).resolve().parents[3] / "schemas" / "gem3d-1.yaml"
MOVING = surfaces.RigidMotion(velocity=(48.0, 36.0, 80.0), angular_velocity_deg=(0.0, 30.0, 0.0),
                              pivot=(0.0, 60.0, 790.0))  # fmt: skip  # 100 mm/s, 30 deg/s


def _video(surface, n, motion=None, seed=0, params=None):
    motion = motion or surfaces.RigidMotion()
    albedo = surfaces.checker_albedo(surface.uv)
    return list(simulate_video(RIG, lambda t: motion.at(surface.vertices, t), surface.faces, n,
                               albedo, params=params, seed=seed, return_truth=True))  # fmt: skip


@pytest.fixture(scope="module")
def plane_video():
    return _video(surfaces.plane(160.0, 160.0, center=(0.0, 0.0, 700.0)), 4)


@pytest.fixture(scope="module")
def dome_video():
    return _video(surfaces.bumpy_sheet(), 8, MOVING, seed=2)


def _decode_all(video) -> list[DecodedFrame]:
    return list(decode_video(RIG, [fields for fields, _ in video]))


def test_first_frame_then_geometry_on_a_static_plane(plane_video) -> None:
    out = _decode_all(plane_video)
    assert [d.status for d in out] == ["first_frame", "ok", "ok", "ok"]
    assert out[0].points.shape == (0, 3) and out[0].counts["found"] > 1000
    assert [d.pattern for d in out] == [0, 1, 0, 1]
    for d, (_, truth) in zip(out[1:], plane_video[1:], strict=True):
        assert d.points.dtype == np.float32 and d.points.shape == (len(d.boundary), 3)
        assert d.pixels.dtype == np.float32 and d.boundary.dtype == np.int32
        assert d.texture.shape == (240, 640, 3) and d.texture.dtype == np.uint8
        # depth: the plane is at z = 700 exactly
        rms = np.sqrt(np.mean((d.points[:, 2] - 700.0) ** 2))
        assert rms < 0.5
        # stripe indices: every decoded point has the true index, every boundary is decoded
        score = score_frame(RIG, truth.reference, d.pixels, d.points, d.boundary)
        assert score.n_wrong_points == 0 and score.n_spurious == 0
        assert score.n_correct == score.n_visible > 4000
        assert np.allclose(d.pixels[:, 1] % 1.0, 0.25)  # field-0 rows r + 0.25


def test_moving_sphere_meets_the_accuracy_targets() -> None:
    video = _video(surfaces.sphere(75.0, center=(0.0, 0.0, 700.0)), 5, MOVING, seed=5)
    result = evaluate_video(RIG, video)
    assert result["statuses"] == {"first_frame": 1, "ok": 4}
    assert result["wrong_share"] <= 0.005
    assert result["correct_share"] >= 0.90
    assert result["depth_rms_mm"] <= 0.5
    assert result["surface_rms_mm"] <= 0.5


def test_moving_dome_indices_and_window(dome_video) -> None:
    out = _decode_all(dome_video)
    window = RIG.window()
    assert all(d.ok for d in out[1:])
    for d in out:
        assert np.all((d.boundary >= window.start) & (d.boundary < window.start + window.count - 1))
        assert set(d.counts["rejected"]) <= set(REASONS[1:]) | {"inconsistent_crossings"}
        assert d.counts["decoded"] == len(d.points) <= d.counts["found"]
    scores = [score_frame(RIG, t.reference, d.pixels, d.points, d.boundary)
              for d, (_, t) in zip(out[1:], dome_video[1:], strict=True)]  # fmt: skip
    s = summarize(scores)
    assert s["wrong_share"] <= 0.005 and s["correct_share"] >= 0.9 and s["depth_rms_mm"] <= 0.5


def test_skin_moving_along_the_stripes_is_matched_on_nearby_rows() -> None:
    """A bumpy sheet rising 150 mm/s (5 field rows a frame): on its own row a boundary
    often finds no previous one (other relief came into the row); on the nearby rows the
    same stripe is found, and every boundary decodes, none wrongly."""
    sheet = surfaces.bumpy_sheet(bumps=6.0)
    rising = _video(sheet, 6, surfaces.RigidMotion(velocity=(0.0, 150.0, 0.0)), seed=3)
    fields = [f for f, _ in rising]

    def scored(params):
        out = list(decode_video(RIG, fields, params))
        scores = [score_frame(RIG, t.reference, d.pixels, d.points, d.boundary)
                  for d, (_, t) in zip(out[1:], rising[1:], strict=True)]  # fmt: skip
        return summarize(scores), sum(d.counts["rejected"]["no_match"] for d in out[1:])

    (own_row, unmatched), (nearby, unmatched_nearby) = (
        scored(DecoderParams(match_rows=0)), scored(DecoderParams())
    )  # fmt: skip
    assert unmatched > 300 and own_row["rejected_share"] > 0.01
    assert unmatched_nearby < 0.1 * unmatched and nearby["rejected_share"] < 0.002
    assert nearby["wrong_share"] == own_row["wrong_share"] == 0.0


def test_black_frame_is_no_pattern_and_the_video_recovers(dome_video) -> None:
    frames = [f for f, _ in dome_video]
    frames[3] = np.zeros_like(frames[3])
    frames[4] = np.zeros_like(frames[4])  # two lost in a row: more than can be bridged
    status = [d.status for d in decode_video(RIG, frames)]
    assert status[3] == status[4] == "no_pattern"
    assert status[5] == "first_frame" and status[6:] == ["ok", "ok"]
    # a single black frame is bridged: the next frame decodes at once
    frames = [f for f, _ in dome_video]
    frames[3] = np.zeros_like(frames[3])
    out = list(decode_video(RIG, frames))
    assert [d.status for d in out[2:6]] == ["ok", "no_pattern", "ok", "ok"]
    score = score_frame(RIG, dome_video[4][1].reference, out[4].pixels, out[4].points,
                        out[4].boundary)  # fmt: skip
    assert score.n_wrong_points <= 0.005 * score.n_visible
    assert score.n_correct >= 0.8 * score.n_visible


def test_dropped_frame_mid_video(dome_video) -> None:
    frames = [f for f, _ in dome_video]
    frames[2] = None
    out = list(decode_video(RIG, frames))
    assert out[2].status == "missing_frame" and out[2].reason_code == 1
    assert [d.frame_index for d in out] == list(range(len(frames)))
    assert [d.pattern for d in out] == [k % 2 for k in range(len(frames))]
    assert all(d.ok for d in out[3:])  # bridged over the gap


def test_frame_lost_without_notice(dome_video) -> None:
    video = dome_video[:3] + dome_video[4:]  # frame 3 vanished: the pattern order slips
    out = _decode_all(video)
    assert [d.status for d in out] == ["first_frame"] + ["ok"] * 6
    assert "re-synchronised" in out[3].message
    assert [d.pattern for d in out] == [t.pattern for _, t in video]
    for d, (_, truth) in zip(out[1:], video[1:], strict=True):
        score = score_frame(RIG, truth.reference, d.pixels, d.points, d.boundary)
        assert score.n_wrong_points <= 0.005 * score.n_visible
        assert score.n_correct >= 0.6 * score.n_visible


@pytest.mark.parametrize(
    "fields, why",
    [
        (np.zeros((2, 240, 320, 3), np.uint8), "shape"),
        (np.zeros((2, 240, 640, 3), np.float32), "dtype"),
        ([[0]], "numpy array"),
        ("fields", "numpy array"),
    ],
)
def test_bad_fields(fields, why) -> None:
    d = Decoder(RIG).decode(fields)
    assert d.status == "bad_field" and why in d.message
    assert d.texture.shape == (240, 640, 3) and len(d.points) == 0


def test_bad_content(dome_video) -> None:
    fields = dome_video[1][0]
    saturated = fields.copy()
    saturated[:] = 255
    lost = fields.copy()
    lost[1] = 0
    same = np.stack([fields[0], fields[0]])
    assert Decoder(RIG).decode(saturated).status == "bad_field"
    assert Decoder(RIG).decode(lost).status == "bad_field"
    assert Decoder(RIG).decode(same).status == "no_pattern"  # no difference, no stripes
    decoder = Decoder(RIG)  # a bad frame mid-video is bridged like a dropped one ...
    frames = [dome_video[0][0], dome_video[1][0], saturated, dome_video[3][0]]
    assert [decoder.decode(f).status for f in frames] == ["first_frame", "ok", "bad_field", "ok"]
    decoder = Decoder(RIG)  # ... but after a first frame there is no code to bridge with
    frames = [dome_video[0][0], saturated, dome_video[2][0], dome_video[3][0]]
    assert [decoder.decode(f).status for f in frames] == [
        "first_frame",
        "bad_field",
        "first_frame",
        "ok",
    ]


def test_decoding_depends_only_on_the_fields_and_the_rig(dome_video) -> None:
    # the decoder's modules import nothing that knows the truth or the simulator
    for name in ("decode.py", "zero_crossings.py", "boundary_tracking.py"):
        tree = ast.parse((CAPTURE / name).read_text())
        imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        imported |= {n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        assert not {m for m in imported if "field_sim" in m or "capture_scores" in m
                    or "surfaces" in m}, name  # fmt: skip
    frames = [f.copy() for f, _ in dome_video[:4]]
    a = _decode_all(dome_video[:4])
    decoder = Decoder(RIG)
    b = [decoder.decode(f) for f in frames]
    decoder.reset()
    c = [decoder.decode(f) for f in frames]
    for x, y, z in zip(a, b, c, strict=True):
        for field in ("points", "pixels", "boundary", "texture"):
            assert np.array_equal(getattr(x, field), getattr(y, field))
            assert np.array_equal(getattr(x, field), getattr(z, field))
        assert x.status == y.status == z.status and x.counts == y.counts
    # another capture (noise, albedo, exposure) only changes what is in the fields
    other = dataclasses.replace(CaptureParams(), exposure=0.45, ambient=0.08)
    frames2 = [f for f, _ in _video(surfaces.bumpy_sheet(), 3, MOVING, seed=2, params=other)]
    assert not np.array_equal(frames2[1], frames[1])
    assert [d.status for d in decode_video(RIG, frames2)] == ["first_frame", "ok", "ok"]


def test_texture_is_the_sum_of_the_fields(plane_video) -> None:
    fields, truth = plane_video[1]
    d = Decoder(RIG).decode(fields)
    gamma = 0.45
    lin = (fields.astype(np.float64) / 255.0) ** (1.0 / gamma)
    expect = np.floor(255.0 * np.clip(lin[0] + lin[1], 0, 1) ** gamma + 0.5)
    assert np.array_equal(d.texture, expect.astype(np.uint8))
    lit = truth.reference.lit
    assert d.texture[lit].mean() > 3 * d.texture[~truth.reference.surface].mean()


def test_frame_reasons_are_the_schema_codes() -> None:
    codes = yaml.safe_load(SCHEMA.read_text())["enums"]["frame_reason"]
    for name, code in FRAME_REASONS.items():
        assert codes[code] == name


def test_scoring_of_perfect_and_shifted_decodes(plane_video) -> None:
    _, truth = plane_video[1]
    vis = visible_boundaries(RIG, truth.reference, margin_px=0)
    pixels = np.stack([vis.x, vis.row + 0.25], axis=1)
    rays = RIG.camera_field(0).pixel_rays(pixels)
    points = rays * 700.0
    perfect = score_frame(RIG, truth.reference, pixels, points, vis.index, visible=vis)
    assert perfect.n_correct == perfect.n_visible == len(vis)
    assert perfect.n_wrong_points == 0 and np.max(np.abs(perfect.depth_error)) < 1e-3
    assert np.nanmax(perfect.surface_distance) < 1e-3
    shifted = score_frame(RIG, truth.reference, pixels, points, vis.index + 1, visible=vis)
    assert shifted.n_correct == 0 and shifted.n_wrong == shifted.n_visible
    assert shifted.n_wrong_points == len(vis)
    empty = score_frame(RIG, truth.reference, np.zeros((0, 2)), np.zeros((0, 3)),
                        np.zeros(0, int), visible=vis)  # fmt: skip
    assert empty.n_rejected == empty.n_visible and empty.n_correct == 0
