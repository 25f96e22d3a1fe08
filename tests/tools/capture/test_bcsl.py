"""Tests of the (b,s)-BCSL colour boundary code."""

import itertools

import numpy as np
import pytest

from gem3d.tools.capture.bcsl import COLORS, BCSLCode, bcsl_code, classify_colors, complement

PARAMS = [(2, 1), (3, 1), (3, 2), (4, 2), (6, 2), (3, 3)]


@pytest.mark.parametrize(("b", "s"), PARAMS)
def test_boundary_codes_unique_and_counted(b, s):
    code = BCSLCode(b, s)
    assert code.n_boundaries == (b * (b - 1)) ** s
    assert code.n_stripes == code.n_boundaries + 1
    assert code.stripes.shape == (code.n_stripes, s)
    assert code.boundary_codes.shape == (code.n_boundaries, 2, s)
    flat = code.boundary_codes.reshape(code.n_boundaries, -1)
    assert len({tuple(row) for row in flat}) == code.n_boundaries
    assert code.stripes.min() >= 0 and code.stripes.max() < b


@pytest.mark.parametrize(("b", "s"), PARAMS)
def test_adjacent_stripes_differ_in_every_pattern(b, s):
    code = BCSLCode(b, s)
    assert np.all(code.stripes[1:] != code.stripes[:-1])
    # every allowed transition occurs: it is an Eulerian circuit
    allowed = [
        (u, v)
        for u in itertools.product(range(b), repeat=s)
        for v in itertools.product(range(b), repeat=s)
        if all(a != c for a, c in zip(u, v, strict=True))
    ]
    used = {(tuple(left), tuple(right)) for left, right in code.boundary_codes}
    assert used == set(allowed)
    assert np.array_equal(code.stripes[0], code.stripes[-1])  # closed circuit


@pytest.mark.parametrize(("b", "s"), PARAMS)
def test_decode_round_trip_and_rejects(b, s):
    code = BCSLCode(b, s)
    left, right = code.boundary_codes[:, 0], code.boundary_codes[:, 1]
    assert np.array_equal(code.decode(left, right), np.arange(code.n_boundaries))
    # equal colour in some pattern: never a boundary
    assert np.all(code.decode(left, left) == -1)
    same_first = right.copy()
    same_first[:, 0] = left[:, 0]
    assert np.all(code.decode(left, same_first) == -1)
    # out-of-range / unclassified colours
    bad = left.copy()
    bad[:, -1] = -1
    assert np.all(code.decode(bad, right) == -1)
    bad[:, -1] = b
    assert np.all(code.decode(bad, right) == -1)


def test_decode_is_vectorised_over_leading_axes():
    code = bcsl_code(6, 2)
    left = code.boundary_codes[:12, 0].reshape(3, 4, 2)
    right = code.boundary_codes[:12, 1].reshape(3, 4, 2)
    assert np.array_equal(code.decode(left, right), np.arange(12).reshape(3, 4))


def test_decode_unused_code_in_restricted_alphabet():
    # with 3 colours, a code using colour 5 (Y) does not occur
    code = BCSLCode(3, 2)
    assert code.decode(np.array([0, 1]), np.array([5, 0])) == -1


def test_deterministic():
    a, b = BCSLCode(6, 2), BCSLCode(6, 2)
    assert np.array_equal(a.stripes, b.stripes)
    assert bcsl_code(6, 2) is bcsl_code(6, 2)
    assert not bcsl_code(6, 2).stripes.flags.writeable


def test_paper_code_has_900_boundaries():
    code = bcsl_code(6, 2)
    assert code.n_boundaries == 900


def test_invalid_parameters():
    with pytest.raises(ValueError):
        BCSLCode(7, 2)
    with pytest.raises(ValueError):
        BCSLCode(1, 2)
    with pytest.raises(ValueError):
        BCSLCode(6, 0)


def test_pattern_colors_and_complement():
    code = bcsl_code(6, 2)
    for pattern in range(2):
        colors = code.pattern_colors(pattern)
        comp = code.pattern_colors(pattern, complement=True)
        assert colors.dtype == np.uint8 and colors.shape == (code.n_stripes, 3)
        assert set(np.unique(colors)) <= {0, 255}
        assert np.all(colors.astype(int) + comp == 255)
        assert np.array_equal(comp, complement(colors))
        # never all on or all off
        on = colors.sum(axis=1) // 255
        assert np.all((on == 1) | (on == 2))


def test_classify_colors():
    # pattern minus complement of each colour classifies back to it
    diff = COLORS.astype(float) * 255 - (1 - COLORS.astype(float)) * 255
    assert np.array_equal(classify_colors(diff, 10.0), np.arange(6))
    assert classify_colors(np.array([100.0, 100.0, 100.0]), 10.0) == -1  # all on
    assert classify_colors(np.array([-100.0, -100.0, -100.0]), 10.0) == -1  # all off
    assert classify_colors(np.array([100.0, 5.0, -100.0]), 10.0) == -1  # ambiguous
    assert classify_colors(np.array([100.0, np.nan, -100.0]), 10.0) == -1
    assert classify_colors(diff[5], 10.0, n_colors=3) == -1  # Y not in a 3-colour alphabet
    assert classify_colors(np.zeros((4, 5, 3)), 1.0).shape == (4, 5)


def test_window_decode_and_columns():
    code = bcsl_code(6, 2)
    win = code.window(400, 30)
    assert win.stripes.shape == (30, 2)
    assert np.array_equal(win.boundary_indices, np.arange(400, 429))
    left, right = code.boundary_codes[:, 0], code.boundary_codes[:, 1]
    decoded = win.decode(left, right)
    expected = np.where((np.arange(900) >= 400) & (np.arange(900) < 429), np.arange(900), -1)
    assert np.array_equal(decoded, expected)
    assert win.boundary_column(400, 12.0) == pytest.approx(11.5)
    assert win.boundary_column(401, 12.0) == pytest.approx(23.5)
    with pytest.raises(ValueError):
        code.window(890, 20)
    with pytest.raises(ValueError):
        code.window(0, 1)


@pytest.mark.parametrize("width_px", [12, 7.5])
def test_projector_image_stripes(width_px):
    code = bcsl_code(6, 2)
    start, width, height = 100, 1024, 8
    img = code.projector_image(1, False, width, height, width_px, start)
    comp = code.projector_image(1, True, width, height, width_px, start)
    assert img.shape == (height, width, 3) and img.dtype == np.uint8
    assert np.all(img == img[:1])  # vertical stripes
    assert np.all(img.astype(int) + comp == 255)  # complement sums to white
    colors = code.pattern_colors(1)
    row = img[0]
    # columns change exactly at the boundary columns, with the right colours
    changes = np.flatnonzero(np.any(row[1:] != row[:-1], axis=1)) + 0.5  # between pixels
    n = int(np.ceil(width / width_px))
    columns = code.boundary_column(np.arange(start, start + n - 1), width_px, start)
    columns = columns[columns < width - 1]
    # exact for integer widths; a fractional boundary is rasterised to the nearest pixel edge
    tol = 1e-12 if float(width_px).is_integer() else 0.5
    assert len(changes) == len(columns)
    assert np.all(np.abs(changes - columns) <= tol)
    for k in range(n):
        x = int(np.clip(np.round(k * width_px + width_px / 2 - 0.5), 0, width - 1))
        assert np.array_equal(row[x], colors[start + k])


def test_projector_image_window_count_and_range():
    code = bcsl_code(6, 2)
    win = code.window(408, 85)
    img = win.projector_image(0, False, 1024, 4, 12)
    comp = win.projector_image(0, True, 1024, 4, 12)
    assert np.all(img[:, 1020:] == 0) and np.all(comp[:, 1020:] == 0)  # unlit past the window
    assert np.all(img[:, :1020].astype(int) + comp[:, :1020] == 255)
    with pytest.raises(ValueError):
        code.projector_image(0, False, 1024, 4, 1.0, start=0)  # 1024 stripes > 901
