"""The jaw's opening about its hinge: closed-form turns of the generic model's lower face."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gem3d.tools.face.topology import generic_model
from gem3d.tools.register import jaw_hinge
from gem3d.tools.register.jaw_hinge import (
    HINGE_MM,
    JawHinge,
    carried_share,
    dense_carried_share,
)
from gem3d.tools.register.params import RegistrationParams
from gem3d.tools.register.scanned_video import ClosestPointSurface
from gem3d.tools.register.sequence_fit import fit_sequence, head_frame, jaw_openings
from gem3d.tools.register.skin_tracking import SkinTracks

MODEL = generic_model()


def head() -> tuple[np.ndarray, np.ndarray]:
    """A head frame turned 20 degrees about a slanted axis and 600 mm from the camera."""
    axis = np.array([0.3, 0.9, 0.3]) / np.linalg.norm([0.3, 0.9, 0.3])
    return Rotation.from_rotvec(np.radians(20.0) * axis).as_matrix(), np.array([10, -20, 600.0])


def reference_and_hinge() -> tuple[np.ndarray, JawHinge]:
    """The generic model posed by `head`, and the hinge its head frame places."""
    R, t = head()
    reference = MODEL.coarse_vertices.astype(np.float64) @ R.T + t
    return reference, JawHinge.at_reference(MODEL, *head_frame(MODEL, reference))


def turned(points: np.ndarray, hinge_point: np.ndarray, axis: np.ndarray, deg: float):
    return Rotation.from_rotvec(np.radians(deg) * axis).apply(points - hinge_point) + hinge_point


def test_the_lips_split_at_the_lip_line_and_the_chin_goes_whole():
    share = carried_share(MODEL)
    upper, lower = np.asarray(MODEL.coarse_lip_pairs).T
    assert np.all(share[upper] == 0.0) and np.all(share[lower] == 1.0)
    assert np.all(share[MODEL.coarse_regions["forehead"]] == 0.0)
    assert np.all(share[MODEL.coarse_regions["chin"]] == 1.0)
    corners = [MODEL.feature(k) for k in ("right_mouth_corner", "left_mouth_corner")]
    assert np.all((share[corners] > 0.2) & (share[corners] < 0.8))  # the corners stretch
    assert np.all((share >= 0.0) & (share <= 1.0))


def test_the_dense_lips_split_up_to_the_corners():
    share, coarse = dense_carried_share(MODEL), carried_share(MODEL)
    np.testing.assert_array_equal(share[MODEL.coarse_to_dense], coarse)
    upper, lower = np.asarray(MODEL.dense_lip_pairs).T
    assert np.all(share[upper] == 0.0) and np.all(share[lower] == 1.0)
    assert np.all((share >= 0.0) & (share <= 1.0))
    corner = MODEL.feature("right_mouth_corner")
    offset = MODEL.dense_vertices - MODEL.coarse_vertices[corner]
    inward = offset[:, 0] * np.sign(MODEL.coarse_vertices[corner, 0]) < -1.0  # toward the middle
    lips = np.isin(np.arange(len(share)), MODEL.dense_regions["mouth"]) & inward
    lips &= np.linalg.norm(offset, axis=1) < 8.0  # the lips beside the corner
    side = offset[:, 1]  # above the corner: > 0
    assert share[lips & (side < -2.0)].min() > coarse[corner]  # the lower lip goes further
    assert share[lips & (side > 2.0)].max() < coarse[corner]  # the upper lip less far


def test_the_hinge_sits_in_the_head_frame():
    reference, hinge = reference_and_hinge()
    R, t = head_frame(MODEL, reference)
    np.testing.assert_allclose(hinge.point, R @ np.asarray(HINGE_MM) + t)
    np.testing.assert_allclose(hinge.axis, R[:, 0])
    assert len(hinge.bone) > 10 and np.all(hinge.share[hinge.bone] == 1.0)


@pytest.mark.parametrize("deg", [-3.0, 0.0, 8.0, 16.0])
def test_the_angle_of_a_turn_about_the_hinge_is_recovered(deg):
    reference, hinge = reference_and_hinge()
    before = reference[hinge.bone]
    after = turned(before, hinge.point, hinge.axis, deg)
    after[0] = np.nan  # a lost track is skipped
    after[1] += 25.0 * hinge.axis[[1, 2, 0]]  # a slipped one is dropped
    assert np.degrees(hinge.angle(before, after)) == pytest.approx(deg, abs=1e-6)


def test_too_few_tracked_points_give_no_angle():
    reference, hinge = reference_and_hinge()
    before = reference[hinge.bone[:2]]
    assert hinge.angle(before, before.copy()) is None


def test_opened_turns_the_jaw_whole_and_leaves_the_forehead():
    reference, hinge = reference_and_hinge()
    opened = hinge.opened(reference, np.radians(12.0))
    np.testing.assert_allclose(
        opened[hinge.bone], turned(reference[hinge.bone], hinge.point, hinge.axis, 12.0)
    )
    forehead = MODEL.coarse_regions["forehead"]
    np.testing.assert_allclose(opened[forehead], reference[forehead])


def test_the_hinge_is_found_where_the_frames_turn_about(monkeypatch):
    reference, hinge = reference_and_hinge()
    R, _ = head()
    true_point = hinge.point + R @ np.array([0.0, -6.0, -12.0])  # lower and farther back
    before = reference[hinge.bone]
    after = np.stack([turned(before, true_point, hinge.axis, d) for d in (0.0, 6.0, 12.0, 18.0)])
    # the anatomical prior holds it back a little; without it, it is found exactly
    found = hinge.fitted(before, after)
    assert np.linalg.norm(found.point - true_point) < 0.25 * np.linalg.norm(
        hinge.point - true_point
    )
    monkeypatch.setattr(jaw_hinge, "HINGE_PRIOR", 1e-9)
    np.testing.assert_allclose(hinge.fitted(before, after).point, true_point, atol=1e-3)
    # a face that does not open leaves it where it was
    assert hinge.fitted(before, np.stack([before, before])).point == pytest.approx(hinge.point)


def test_a_videos_openings_come_from_skin_tracks_and_the_chin_moved_with_the_head():
    reference, hinge = reference_and_hinge()
    degrees = np.array([0.0, 5.0, 10.0, 4.0])
    n = len(degrees)
    motion = np.tile(np.eye(4), (n, 1, 1))
    motion[:, :3, :3] = Rotation.from_rotvec(
        np.radians(degrees)[:, None] * [0.0, 0.5, 0.0]
    ).as_matrix()
    motion[:, :3, 3] = degrees[:, None] * [1.0, 0.0, -2.0]
    tracked = np.full((n, *reference.shape), np.nan)
    features = np.asarray(MODEL.coarse_features)
    targets = np.full((n, len(features), 3), np.nan)
    chin = MODEL.feature_names.index("chin")
    for t, d in enumerate(degrees):
        opened = turned(reference, hinge.point, hinge.axis, d) @ motion[t, :3, :3].T
        opened += motion[t, :3, 3]
        tracked[t, hinge.bone[::2]] = opened[hinge.bone[::2]]
        targets[t, chin] = opened[features[chin]]
    tracked[3] = np.nan  # the last frame lost its skin tracks: it keeps the one before
    targets[3] = np.nan
    found, opening = jaw_openings(MODEL, reference, tracked, targets, motion)
    np.testing.assert_allclose(np.degrees(opening), [0.0, 5.0, 10.0, 10.0], atol=1e-6)


def test_a_frame_without_motion_keeps_the_last_opening():
    reference, hinge = reference_and_hinge()
    motion = np.tile(np.eye(4), (3, 1, 1))
    motion[1] = np.nan  # no geometry: the fit skips it
    tracked = np.full((3, *reference.shape), np.nan)
    for t, d in enumerate((6.0, 6.0, 9.0)):
        tracked[t, hinge.bone] = turned(reference[hinge.bone], hinge.point, hinge.axis, d)
    targets = np.full((3, len(MODEL.coarse_features), 3), np.nan)
    with np.errstate(all="raise"):
        _, opening = jaw_openings(MODEL, reference, tracked, targets, motion)
    np.testing.assert_allclose(np.degrees(opening), [6.0, 6.0, 9.0], atol=1e-6)


def test_the_fit_follows_an_opening_jaw_closer_with_the_hinge():
    """The generic face opened 12 degrees about the hinge, a third of its jaw's skin and its
    lower lip tracked: from the turned prior the fit is the opened face itself; from the
    closed one the jaw lags 4 mm."""
    R, t = head()
    hinge = JawHinge.at_reference(MODEL, R, t)
    coarse = MODEL.coarse_vertices.astype(np.float64) @ R.T + t
    dense = MODEL.dense_vertices.astype(np.float64) @ R.T + t
    opened = hinge.opened(coarse, np.radians(12.0))
    upsample = MODEL.upsample_matrix()
    quads = MODEL.dense_faces
    triangles = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    surfaces = [
        ClosestPointSurface(d, triangles) for d in (dense, dense + upsample @ (opened - coarse))
    ]
    truth = np.stack([coarse, opened])
    targets = truth[:, MODEL.coarse_features].copy()
    tracked = np.full(truth.shape, np.nan)
    seen = np.concatenate([hinge.bone[::3], np.asarray(MODEL.coarse_lip_pairs)[:, 1]])
    tracked[:, seen] = truth[:, seen]
    jaw = np.asarray(MODEL.coarse_regions["jaw"])
    skin = SkinTracks(tracked, np.full_like(tracked, np.nan))
    off = {}
    for on in (False, True):
        params = RegistrationParams(shape_modes=0, rim_weight=0.0, jaw_hinge=on, temporal_weight=0)
        seq = fit_sequence(
            MODEL, surfaces, targets, np.zeros(2, np.uint8), params, skin=lambda *a: skin
        )
        off[on] = np.sqrt(((seq.coarse[1, jaw] - opened[jaw]) ** 2).sum(axis=1).mean())
    assert off[True] < 0.01 and off[False] > 2.0


def test_the_dense_mesh_follows_the_opening_jaw_with_its_own_shares():
    """The generic face's dense mesh opened 12 degrees about the hinge by its own shares, the
    coarse fit given its truth: with `dense_jaw` the dense mouth is the opened one; carried
    from the coarse mesh alone, the lips beside the corners are millimetres off."""
    R, t = head()
    hinge = JawHinge.at_reference(MODEL, R, t)
    theta = np.radians(12.0)
    coarse = MODEL.coarse_vertices.astype(np.float64) @ R.T + t
    dense = MODEL.dense_vertices.astype(np.float64) @ R.T + t
    opened = hinge.opened(coarse, theta)
    opened_dense = hinge.opened(dense, theta, dense_carried_share(MODEL))
    quads = MODEL.dense_faces
    triangles = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    surfaces = [ClosestPointSurface(d, triangles) for d in (dense, opened_dense)]
    truth = np.stack([coarse, opened])
    targets = truth[:, MODEL.coarse_features].copy()
    skin = SkinTracks(truth.copy(), np.full_like(truth, np.nan))  # every vertex tracked
    mouth = MODEL.dense_regions["mouth"]
    off = {}
    for on in (False, True):
        params = RegistrationParams(shape_modes=0, rim_weight=0.0, dense_jaw=on, temporal_weight=0)
        seq = fit_sequence(
            MODEL, surfaces, targets, np.zeros(2, np.uint8), params, skin=lambda *a: skin
        )
        off[on] = np.linalg.norm(seq.dense[1, mouth] - opened_dense[mouth], axis=1).max()
    assert off[True] < 0.01 and off[False] > 2.0
