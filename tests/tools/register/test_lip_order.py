"""Lip pulls on the wrong side of their lip's inner rim, on the generic model's lips."""

import numpy as np

from gem3d.tools.face.topology import generic_model
from gem3d.tools.register.lines_of_sight import nearest_on_sights
from gem3d.tools.register.lip_order import LipColumns, out_of_order
from gem3d.tools.register.mouth_opening import LipEdges

MODEL = generic_model()
UP = np.array([0.0, 1.0, 0.0])  # the generic model's head frame
FIELDS = ("normals", "outer_points", "outer_normals", "ends")


def edges_at(upper_mm: float, lower_mm: float) -> LipEdges:
    """The lip pairs' inner rims raised by `upper_mm` and `lower_mm` from the closed lips."""
    pairs = np.asarray(MODEL.coarse_lip_pairs)
    rims = MODEL.coarse_vertices[pairs].astype(np.float64)  # (P, 2, 3)
    rims[:, 0, 1] += upper_mm
    rims[:, 1, 1] += lower_mm
    none = np.full(rims.shape, np.nan)
    return LipEdges(rims, none, none, none, np.full((2, 3), np.nan))


def test_each_columns_upper_lip_lies_above_its_pair_and_its_lower_lip_below():
    columns = LipColumns.of(MODEL)
    V, pairs = MODEL.coarse_vertices, np.asarray(MODEL.coarse_lip_pairs)
    assert len(columns.upper) == len(columns.lower) == len(pairs)
    for k, (upper, lower) in enumerate(zip(columns.upper, columns.lower, strict=True)):
        assert len(upper) and len(lower)
        assert np.all(V[upper, 1] > V[pairs[k, 0], 1]) and np.all(V[lower, 1] < V[pairs[k, 1], 1])
        assert not set(upper) & set(pairs.ravel()) and set(upper) <= set(
            MODEL.coarse_regions["mouth"]
        )


def test_a_pull_left_below_a_raised_upper_rim_is_out_of_order():
    columns = LipColumns.of(MODEL)
    rest = MODEL.coarse_vertices.astype(np.float64)
    upper = np.concatenate(columns.upper)
    # the upper lip rose 10 mm: pulls left at rest more than 1 mm below its rim slipped
    wrong = out_of_order(columns, edges_at(10.0, 0.0), UP, rest, margin_mm=1.0)
    rim = MODEL.coarse_vertices[MODEL.coarse_lip_pairs[0][0], 1] + 10.0
    assert set(np.flatnonzero(wrong)) == set(upper[rest[upper, 1] < rim - 1.0])
    assert 0 < wrong.sum() < len(upper)
    # pulls that rose with it are in order, and so is everything under an unseen rim
    raised = rest.copy()
    raised[upper, 1] += 10.0
    assert not out_of_order(columns, edges_at(10.0, 0.0), UP, raised, 1.0).any()
    assert not out_of_order(columns, edges_at(np.nan, np.nan), UP, rest, 1.0).any()


def test_a_pull_left_above_a_dropped_lower_rim_is_out_of_order_and_nan_pulls_never():
    columns = LipColumns.of(MODEL)
    pulls = MODEL.coarse_vertices.astype(np.float64)
    lower = np.concatenate(columns.lower)
    pulls[lower[0]] = np.nan
    wrong = out_of_order(columns, edges_at(0.0, -20.0), UP, pulls, margin_mm=1.0)
    assert set(np.flatnonzero(wrong)) == set(lower[1:])
    # within the margin: kept
    assert not out_of_order(columns, edges_at(0.0, 0.5), UP, MODEL.coarse_vertices, 1.0).any()


def test_a_line_of_sight_left_below_a_raised_upper_rim_is_out_of_order():
    """A track off the range surface pulls onto its line of sight: a line through the upper
    lip's old place, under a rim risen 10 mm, slipped; one through its new place did not."""
    columns = LipColumns.of(MODEL)
    upper = np.concatenate(columns.upper)
    camera_frame = np.array([0.0, 0.0, 600.0])
    rest = MODEL.coarse_vertices.astype(np.float64) + camera_frame
    raised = rest.copy()
    raised[upper, 1] += 10.0
    edges = edges_at(10.0, 0.0)
    edges = LipEdges(edges.points + camera_frame, *[getattr(edges, f) for f in FIELDS])
    old_lines = rest / np.linalg.norm(rest, axis=1, keepdims=True)
    on_old = nearest_on_sights(old_lines, raised)  # the fit's guess rose with the lip
    np.testing.assert_allclose(np.linalg.norm(np.cross(on_old, old_lines), axis=1), 0, atol=1e-9)
    assert np.all(np.linalg.norm(on_old - rest, axis=1) < 2.0)  # the guess 10 mm off the line
    wrong = out_of_order(columns, edges, UP, on_old, margin_mm=1.0)
    assert set(np.flatnonzero(wrong)) == set(
        np.flatnonzero(out_of_order(columns, edges, UP, rest, margin_mm=1.0))
    )
    assert wrong[upper].sum() > 0
    new_lines = raised / np.linalg.norm(raised, axis=1, keepdims=True)
    assert not out_of_order(columns, edges, UP, nearest_on_sights(new_lines, raised), 1.0).any()
    lost = np.full_like(rest, np.nan)
    assert np.isnan(nearest_on_sights(lost, raised)).all()
