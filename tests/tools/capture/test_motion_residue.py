"""Tests of the refill of the motion residue in a texture (gem3d.tools.capture.motion_residue)."""

from __future__ import annotations

import numpy as np
import pytest

from gem3d.tools.capture.decode import Decoder, DecoderParams
from gem3d.tools.capture.field_sim import simulate_fields
from gem3d.tools.capture.motion_residue import residue_filled
from gem3d.tools.capture.rig import default_rig
from gem3d.tools.capture.zero_crossings import field_tables, texture
from gem3d.tools.synth import surfaces

RIG = default_rig()
PLANE = surfaces.plane(160.0, 160.0, center=(0.0, 0.0, 700.0))
SKIN = surfaces.blotchy_texture(seed=1)


def _fields(depth_step_mm: float):
    """One frame of the textured plane, moved `depth_step_mm` away between its two fields
    (a still plane at the same mean depth: 0)."""
    half = np.array([0.0, 0.0, depth_step_mm / 2])
    moved = (PLANE.vertices - half, PLANE.vertices + half)
    return simulate_fields(
        RIG, moved, PLANE.faces, uv=PLANE.uv, texture=SKIN, seed=3, return_truth=True
    )


@pytest.fixture(scope="module")
def still():
    return _fields(0.0)


def _textures(fields):
    frame = Decoder(RIG).decode(fields)
    return frame.texture.astype(float), frame.refilled.astype(float)


@pytest.mark.parametrize("step_mm", [2.0, 5.0])
def test_refill_brings_a_moving_frame_near_the_still_texture(still, step_mm) -> None:
    # 2-5 mm between the fields: 120-300 mm/s in depth, a jaw opening fast
    fields, truth = still
    surface = truth.reference.surface
    reference = _textures(fields)[0]
    plain, filled = _textures(_fields(step_mm)[0])
    raw_error = np.abs(plain - reference)[surface].mean()
    assert raw_error > 4.0  # the stripes' bands are there
    assert np.abs(filled - reference)[surface].mean() < 0.55 * raw_error


def test_a_still_frame_keeps_its_texture(still) -> None:
    fields, truth = still
    plain, filled = _textures(fields)
    surface = truth.reference.surface
    assert np.abs(filled - plain)[surface].mean() < 1.0
    # the dark background's noise is black in both fields at places: smoothed a little there
    assert abs(filled[~surface].mean() - plain[~surface].mean()) < 2.0


def _row_fields(lit_pattern: np.ndarray, level: int = 150) -> np.ndarray:
    """(2, 1, W, 3) fields of one row: each channel lit in field 0 where `lit_pattern`
    (W, 3) is 1, in field 1 where 0, and lit in both where 2 (a moving boundary's band)."""
    on, off = level, 40
    f0 = np.where(lit_pattern >= 1, on, off)
    f1 = np.where((lit_pattern == 0) | (lit_pattern == 2), on, off)
    return np.stack([f0, f1])[:, None].astype(np.uint8)


def test_short_bands_are_refilled_linearly_and_long_runs_kept() -> None:
    tables = field_tables(0.45, 0.25, 0.012)
    pattern = np.tile(np.array([1, 0, 1]), (60, 1))
    pattern[20:23, 0] = 2  # a 3 px band in red
    pattern[40:55, 2] = 2  # a 15 px run in blue: longer than the refill's reach
    fields = _row_fields(pattern)
    plain = texture(fields, tables)
    filled = residue_filled(plain, fields, tables, share=0.6, max_gap_px=8)
    assert plain[0, 21, 0] > plain[0, 10, 0] + 30  # the band is bright in the sum
    assert np.array_equal(filled[0, 15:28, 0], np.full(13, plain[0, 10, 0]))
    assert np.array_equal(filled[0, :, 1], plain[0, :, 1])  # no band in green
    assert np.array_equal(filled[0, :, 2], plain[0, :, 2])


def test_the_decoders_refill_reaches_a_fast_lips_bands_and_keeps_the_mouths_hole() -> None:
    """A band 15 px wide (an upper lip rising fast, its stripes shifting sideways) is refilled
    at the decoder's wide reach, the flow's on the mouth; a run of 40 px (the mouth's hole,
    dark in both fields) is kept."""
    tables = field_tables(0.45, 0.25, 0.012)
    pattern = np.tile(np.array([1, 0, 1]), (120, 1))
    pattern[20:35, 0] = 2  # 15 px lit in both fields, in red
    pattern[60:100, 2] = 2  # 40 px in blue
    fields = _row_fields(pattern)
    plain = texture(fields, tables)
    filled = residue_filled(plain, fields, tables, 0.6, DecoderParams().residue_wide_gap_px)
    assert np.array_equal(filled[0, 15:40, 0], np.full(25, plain[0, 10, 0]))
    assert np.array_equal(filled[0, :, 2], plain[0, :, 2])


def test_decoder_gives_the_sum_and_beside_it_the_refilled_texture() -> None:
    fields, _ = _fields(5.0)
    tables = field_tables(0.45, 0.25, 0.012)
    frame = Decoder(RIG).decode(fields)
    assert np.array_equal(frame.texture, texture(fields, tables))
    for refilled, gap in (
        (frame.refilled, DecoderParams().residue_gap_px),
        (frame.refilled_wide, DecoderParams().residue_wide_gap_px),
    ):
        assert np.array_equal(refilled, residue_filled(frame.texture, fields, tables, 0.6, gap))
    assert not np.array_equal(frame.refilled, frame.refilled_wide)
    unfilled = Decoder(RIG, DecoderParams(residue_share=None)).decode(fields)
    assert unfilled.refilled is None and unfilled.refilled_wide is None
    narrow = Decoder(RIG, DecoderParams(residue_wide_gap_px=None)).decode(fields)
    assert np.array_equal(narrow.refilled, frame.refilled) and narrow.refilled_wide is None
