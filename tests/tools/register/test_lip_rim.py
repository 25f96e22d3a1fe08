"""The lips' edges from the range data's hole: measured at the reference, followed after."""

import numpy as np
import pytest

from gem3d.tools.register.lip_rim import HoleExits, LipRim, RimParams, hole_edges, where_parted

UP = np.array([0.0, -1.0, 0.0])  # the camera's y points down: the head's up is -y
DEPTH = 600.0


class PlaneWithHole:
    """The plane Z = DEPTH seen along camera rays, with no surface for head heights in
    (low, high) (mm along UP), like a mouth."""

    along_rays = True

    def __init__(self, low: float | None, high: float | None):
        self.low, self.high = low, high

    def project_onto(self, points):
        foot = points * (DEPTH / points[:, 2:])
        if self.low is not None:
            height = foot @ UP
            foot[(height > self.low) & (height < self.high)] = np.nan
        return foot


class MouthHole(PlaneWithHole):
    """`PlaneWithHole` whose hole ends `half_width` from x = 0, like an opened mouth's."""

    def __init__(self, low: float | None, high: float | None, half_width: float = np.inf):
        super().__init__(low, high)
        self.half_width = half_width

    def project_onto(self, points):
        foot = points * (DEPTH / points[:, 2:])
        hole = np.isnan(super().project_onto(points)).any(axis=1)
        foot[hole & (np.abs(foot[:, 0]) < self.half_width)] = np.nan
        return foot


def lips(upper: float, lower: float) -> tuple[np.ndarray, np.ndarray]:
    """Three lip pairs across the mouth at the given heights, on the plane."""
    x = np.array([-10.0, 0.0, 10.0])
    V = np.zeros((6, 3))
    V[:3, 0] = V[3:, 0] = x
    V[:3, 1], V[3:, 1] = -upper, -lower
    V[:, 2] = DEPTH
    return V, np.column_stack([np.arange(3), np.arange(3, 6)])


def test_hole_edges_are_found_along_up():
    V, pairs = lips(0.0, 0.0)
    edges, feet = hole_edges(PlaneWithHole(-8.0, 6.0), V, pairs, UP, RimParams())
    np.testing.assert_allclose(edges, [[6.0, -8.0]] * 3, atol=0.5)
    np.testing.assert_allclose(feet[:, 0] @ UP, 6.0, atol=0.5)
    np.testing.assert_allclose(feet[:, 1, 2], DEPTH)


def test_lips_follow_the_edges_of_the_hole_they_had_at_the_reference():
    rest, pairs = lips(0.0, 0.0)  # closed lips whose vermilion does not decode
    rim = LipRim.at_reference(PlaneWithHole(-8.0, 6.0), rest, pairs, UP)
    np.testing.assert_allclose(rim.offsets, [[6.0, -8.0]] * 3, atol=0.5)
    targets = rim.targets(PlaneWithHole(-15.0, 9.0), rest, UP)  # the mouth opens
    np.testing.assert_allclose(targets[:3] @ UP, 3.0, atol=1.0)
    np.testing.assert_allclose(targets[3:] @ UP, -7.0, atol=1.0)
    np.testing.assert_allclose(targets[:, 0], rest[:, 0], atol=1e-9)


def test_an_edge_far_from_its_lip_at_the_reference_pulls_nothing():
    """The hole reached 15 mm above the closed lips at the reference (the skin over the lip
    turned from the projector): that edge is not the upper lip's, whose pulls are dropped
    at every later frame; the lower lip's, 8 mm away, are kept."""
    rest, pairs = lips(0.0, 0.0)
    rim = LipRim.at_reference(PlaneWithHole(-8.0, 15.0), rest, pairs, UP, limit_mm=12.0)
    assert np.isnan(rim.offsets[:, 0]).all()
    np.testing.assert_allclose(rim.offsets[:, 1], -8.0, atol=0.5)
    targets = rim.targets(PlaneWithHole(-15.0, 20.0), rest, UP)
    assert np.isnan(targets[:3]).all()
    np.testing.assert_allclose(targets[3:] @ UP, -7.0, atol=1.0)
    unlimited = LipRim.at_reference(PlaneWithHole(-8.0, 15.0), rest, pairs, UP)
    assert np.isfinite(unlimited.targets(PlaneWithHole(-15.0, 20.0), rest, UP)).all()


def test_decoded_lips_put_the_rims_on_the_opening():
    rest, pairs = lips(0.0, 0.0)
    rim = LipRim.at_reference(PlaneWithHole(None, None), rest, pairs, UP)
    assert np.all(rim.offsets == 0.0)
    targets = rim.targets(PlaneWithHole(-12.0, 4.0), rest, UP)
    np.testing.assert_allclose(targets[:3] @ UP, 4.0, atol=0.6)
    np.testing.assert_allclose(targets[3:] @ UP, -12.0, atol=0.6)


def test_a_hole_the_texture_sees_closed_pulls_nothing_there():
    """Decoded lips at the reference; later the vermilion stops decoding with the lips still
    closed: the hole's edges would part them, so only the pair the texture sees parted keeps
    its pulls."""
    rest, pairs = lips(0.0, 0.0)
    rim = LipRim.at_reference(PlaneWithHole(None, None), rest, pairs, UP)
    targets = rim.targets(PlaneWithHole(-7.0, 7.0), rest, UP)
    assert np.isfinite(targets).all()
    inner = np.full((3, 2, 3), np.nan)  # the texture's opening: closed but at the middle pair
    inner[1] = rest[pairs[1]] + [[0.0, -3.0, 0.0], [0.0, 3.0, 0.0]]
    kept = where_parted(targets, pairs, inner)
    np.testing.assert_array_equal(kept[pairs[1]], targets[pairs[1]])
    assert np.isnan(kept[pairs[[0, 2]].ravel()]).all()
    assert np.isfinite(targets).all()  # the input is left as it was


@pytest.mark.parametrize(
    "surface",
    [
        PlaneWithHole(None, None),
        PlaneWithHole(-60.0, 60.0),
        PlaneWithHole(-0.5, 0.5),
        PlaneWithHole(15.0, 25.0),
    ],
    ids=["closed", "unbounded", "too-thin", "a-nostril-not-the-mouth"],
)
def test_no_hole_near_the_lips_pulls_nothing(surface):
    rest, pairs = lips(0.0, 0.0)
    rim = LipRim.at_reference(PlaneWithHole(None, None), rest, pairs, UP)
    assert np.isnan(rim.targets(surface, rest, UP)).all()


def test_an_upper_lip_raised_30_mm_is_found():
    rest, pairs = lips(0.0, 0.0)
    rim = LipRim.at_reference(PlaneWithHole(None, None), rest, pairs, UP)
    targets = rim.targets(PlaneWithHole(3.0, 30.0), rest, UP)
    np.testing.assert_allclose(targets[:3] @ UP, 30.0, atol=0.6)
    np.testing.assert_allclose(targets[3:] @ UP, 3.0, atol=0.6)


def test_a_surface_matched_by_closest_point_shows_no_hole():
    surface = PlaneWithHole(-8.0, 6.0)
    surface.along_rays = False
    rest, pairs = lips(0.0, 0.0)
    assert np.isnan(hole_edges(surface, rest, pairs, UP, RimParams())[0]).all()


RIGHT = np.array([1.0, 0.0, 0.0])


def skin_around_lips():
    """Closed lips (six vertices on the lip line, 10 mm apart), four more mouth vertices, two
    5 mm above it and two 5 mm below, and the corners on the line 25 mm out."""
    V, pairs = lips(0.0, 0.0)
    around = [[-5.0, -5.0], [5.0, -5.0], [-5.0, 5.0], [5.0, 5.0], [-25.0, 0.0], [25.0, 0.0]]
    return np.vstack([V, np.column_stack([around, np.full(6, DEPTH)])]), pairs


def no_planes(x):
    return np.full(x.shape, np.nan), np.full(x.shape, np.nan)


def test_decoded_skin_inside_a_later_hole_is_drawn_to_its_edge_on_its_way_out():
    rest, pairs = skin_around_lips()
    exits = HoleExits.at_reference(MouthHole(None, None), rest, np.arange(12), pairs, UP, RIGHT)
    np.testing.assert_array_equal(exits.vertices, [6, 7, 8, 9, 10, 11])  # not the rim's pairs
    np.testing.assert_array_equal(exits.way, [[1, 0], [1, 0], [-1, 0], [-1, 0], [0, -1], [0, 1]])
    opened = MouthHole(-9.0, 7.0, half_width=30.0)  # all that skin now inside the hole
    points, normals = exits.planes(no_planes, opened, UP, RIGHT)(rest)
    np.testing.assert_allclose(points[6:8] @ UP, 7.0, atol=0.6)  # up to the upper edge
    np.testing.assert_allclose(points[8:10] @ UP, -9.0, atol=0.6)  # down to the lower edge
    np.testing.assert_allclose(points[10:, 0], [-30.0, 30.0], atol=0.6)  # corners outward
    np.testing.assert_allclose(normals[6:], [UP, UP, -UP, -UP, -RIGHT, RIGHT])
    assert np.isnan(points[:6]).all()  # the rim's pairs: untouched
    parted = MouthHole(-3.0, 3.0, half_width=20.0)  # the skin off the hole: untouched too
    assert np.isnan(exits.planes(no_planes, parted, UP, RIGHT)(rest)[0]).all()


def test_skin_that_did_not_decode_at_the_reference_may_stay_in_the_hole():
    rest, pairs = skin_around_lips()
    dark = MouthHole(-6.0, 6.0, half_width=30.0)  # closed lips whose skin does not decode
    assert len(HoleExits.at_reference(dark, rest, np.arange(12), pairs, UP, RIGHT).vertices) == 0
    seen_closest = MouthHole(None, None)
    seen_closest.along_rays = False
    exits = HoleExits.at_reference(seen_closest, rest, np.arange(12), pairs, UP, RIGHT)
    assert len(exits.vertices) == 0
