"""The head frame and head pose of a video's fit (`sequence_fit.head_frame`, `head_pose`), the
feature points' weights laying a face's shape on its reference frame, and the skin's lines of
sight followed in a later frame."""

import numpy as np
import pytest
from analytic_bowl import Bowl, skin_on_bowl
from scipy.spatial.transform import Rotation

from gem3d.eval.registration_score import rotation_angles
from gem3d.tools.face.pose import robust_rigid_fit, weighted_kabsch
from gem3d.tools.face.topology import generic_model, triangulate
from gem3d.tools.register.lip_order import LipColumns
from gem3d.tools.register.mouth_opening import LipEdges
from gem3d.tools.register.params import RegistrationParams
from gem3d.tools.register.scanned_video import ClosestPointSurface
from gem3d.tools.register.sequence_fit import (
    fit_sequence,
    head_frame,
    head_pose,
    reference_weights,
    rigid_motions,
)
from gem3d.tools.register.skin_tracking import SkinTracks
from gem3d.tools.synth import population

MODEL = generic_model()


def _pose(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    R = Rotation.from_rotvec(rng.normal(scale=0.3, size=3)).as_matrix()
    return R, rng.normal(scale=50, size=3) + (0, 0, 750)


def test_head_frame_of_the_generic_model_is_its_pose():
    R, t = _pose(1)
    found_R, found_t = head_frame(MODEL, MODEL.coarse_vertices @ R.T + t)
    assert rotation_angles(found_R[None], R[None])[0] < 0.02
    np.testing.assert_allclose(found_t, t, atol=1e-6)


def test_head_frame_of_synthetic_faces_is_the_generators_within_a_degree():
    """The generator's own frame (its true neutral, posed): the shape model's most probable
    pose finds it within a degree, where a rigid fit of the generic model over every vertex
    and one of its 9 rigid vertices are turned further on some face."""
    plan = population.Plan(population.PRESETS["quick"], 5)
    frame, generic, rigid = [], [], []
    for k, sid in enumerate(plan.subject_ids()):
        neutral = population.subject(plan, sid, MODEL).neutral[MODEL.coarse_to_dense]
        R, t = _pose(k)
        posed = neutral @ R.T + t
        found_R, found_t = head_frame(MODEL, posed)
        np.testing.assert_allclose(found_t, t, atol=1e-6)  # both: between the inner eye corners
        frame.append(rotation_angles(found_R[None], R[None])[0])
        whole = weighted_kabsch(MODEL.coarse_vertices.astype(float), posed, np.ones(len(posed)))
        generic.append(rotation_angles(whole[0][None], R[None])[0])
        r = np.asarray(MODEL.coarse_rigid)
        fit = robust_rigid_fit(MODEL.coarse_vertices[r].astype(float), posed[r])[0]
        rigid.append(rotation_angles(fit[None], R[None])[0])
    assert max(frame) < 1.0
    assert max(generic) > max(frame) and max(rigid) > max(frame)


def test_head_pose_follows_the_reference_frames_own_rigid_vertices():
    R0, t0 = _pose(2)
    plan = population.Plan(population.PRESETS["quick"], 6)
    neutral = population.subject(plan, "S01", MODEL).neutral[MODEL.coarse_to_dense]
    reference = neutral @ R0.T + t0
    M, m = _pose(3)
    moved = reference @ M.T + m
    rotation, translation = head_pose(MODEL, np.stack([moved, reference]), reference=1)
    hR, ht = head_frame(MODEL, reference)
    np.testing.assert_allclose(rotation[1], hR, atol=1e-9)
    np.testing.assert_allclose(rotation[0], M @ hR, atol=1e-9)
    np.testing.assert_allclose(translation[0], M @ ht + m, atol=1e-6)


def test_the_same_neutral_gives_the_same_head_frame_however_it_is_posed():
    """The frame follows from the neutral alone: its local shape is the same in any pose."""
    plan = population.Plan(population.PRESETS["quick"], 7)
    neutral = population.subject(plan, "S02", MODEL).neutral[MODEL.coarse_to_dense]
    local = []
    for seed in (4, 5):
        R, t = _pose(seed)
        posed = neutral @ R.T + t
        hR, ht = head_frame(MODEL, posed)
        local.append((posed - ht) @ hR)
    np.testing.assert_allclose(local[0], local[1], atol=1e-6)


def test_the_reference_follows_the_points_it_names_as_every_frame_the_rest_loosely():
    params = RegistrationParams()
    assert (reference_weights(MODEL, params) == params.reference_feature_weight).all()
    tight = ("nose_tip", "chin")
    weights = reference_weights(MODEL, RegistrationParams(reference_tight=tight))
    named = np.isin(MODEL.feature_names, tight)
    assert weights.shape == (len(MODEL.feature_names),) and named.sum() == 2
    assert (weights[named] == params.feature_weight).all()
    assert (weights[~named] == params.reference_feature_weight).all()
    with pytest.raises(ValueError, match="no feature point nose"):
        reference_weights(MODEL, RegistrationParams(reference_tight=("nose",)))


class Unmatched:
    """A surface nothing is matched on: the ICP keeps the feature points' motion."""

    along_rays = True

    def project_onto(self, points: np.ndarray) -> np.ndarray:
        return np.full(points.shape, np.nan)


def test_rigid_motions_are_the_feature_points_motion_and_nan_where_the_fit_skips_the_frame():
    rng = np.random.default_rng(5)
    points = rng.uniform(-60, 60, (22, 3)) + [0, 0, 700]
    R = Rotation.from_rotvec(np.radians(4.0) * np.array([0.2, 0.9, -0.1])).as_matrix()
    t = np.array([3.0, -2.0, 5.0])
    targets = np.stack([points, np.full_like(points, np.nan), points @ R.T + t])
    has_geometry = np.array([True, False, True])
    still = rng.uniform(-30, 30, (10, 3)), np.tile([0.0, 0.0, -1.0], (10, 1))
    motion = rigid_motions(points, targets, [Unmatched()] * 3, has_geometry, 0, still)
    expected = np.eye(4)
    expected[:3, :3], expected[:3, 3] = R, t
    np.testing.assert_allclose(motion[0], np.eye(4))
    assert np.isnan(motion[1]).all()
    np.testing.assert_allclose(motion[2], expected, atol=1e-9)  # bottom row (0, 0, 0, 1) too


def test_rigid_motions_start_from_the_last_frame_where_the_feature_points_slid():
    """Frame 1's head turned 3 degrees and moved 5 mm, its feature points with it; frame 2's
    head stayed, but its feature points slid 300 mm: the skin they put off the scanned bowl
    matches nothing, and the last frame's motion, matched on the bowl, wins."""
    rng = np.random.default_rng(6)
    bowl = Bowl()
    skin = skin_on_bowl(rng, 200)
    normals = bowl.normals(skin)
    R = Rotation.from_rotvec(np.radians(3.0) * np.array([0.3, -0.8, 0.5])).as_matrix()
    t = np.array([3.0, -4.0, 1.0])
    still = (skin - t) @ R, normals @ R  # the reference's skin, before the head moved
    points = rng.uniform(-60, 60, (22, 3)) + [0, 0, 700]
    moved = points @ R.T + t
    targets = np.stack([points, moved, moved + [300.0, 0.0, 0.0]])
    motion = rigid_motions(points, targets, [bowl] * 3, np.ones(3, bool), 0, still)
    for frame in (1, 2):
        assert rotation_angles(motion[None, frame, :3, :3], R[None])[0] < 0.02
        assert np.linalg.norm(motion[frame, :3, 3] - t) < 0.05


def test_a_frames_skin_lines_of_sight_draw_the_skin_they_saw():
    """The generic face, its skin beside the right mouth corner slid 5 mm sideways in the
    second frame: given only as lines of sight through where it went (no range data there,
    no skin points), the fit follows it; without them it stays behind."""
    coarse = MODEL.coarse_vertices.astype(np.float64) * (-1.0, 1.0, -1.0) + (0.0, 0.0, 700.0)
    dense = MODEL.dense_vertices.astype(np.float64) * (-1.0, 1.0, -1.0) + (0.0, 0.0, 700.0)
    corner = MODEL.coarse_vertices[MODEL.feature("right_mouth_corner")]
    near = np.linalg.norm(MODEL.coarse_vertices - corner, axis=1) < 12.0
    slid = near & ~np.isin(np.arange(len(coarse)), MODEL.coarse_features)
    moved = coarse.copy()
    moved[slid] += (5.0, 0.0, 0.0)
    triangles = triangulate(MODEL.dense_faces)
    surfaces = [ClosestPointSurface(dense, triangles)] * 2  # the skin slid along it
    targets = np.stack([coarse, moved])[:, MODEL.coarse_features]
    sights = np.full((2, *coarse.shape), np.nan)
    sights[1, slid] = moved[slid] / np.linalg.norm(moved[slid], axis=1, keepdims=True)
    params = RegistrationParams(shape_modes=0, rim_weight=0.0, temporal_weight=0)

    def miss(tracks):
        seq = fit_sequence(
            MODEL, surfaces, targets, np.zeros(2, np.uint8), params, skin=lambda *a: tracks
        )
        return np.linalg.norm(seq.coarse[1, slid] - moved[slid], axis=1).mean()

    without = miss(SkinTracks.none(sights.shape))
    with_sights = miss(SkinTracks(np.full_like(sights, np.nan), sights))
    assert slid.sum() >= 3 and with_sights < 0.5 * without, (with_sights, without)


def test_a_feature_point_that_slid_from_its_skin_track_is_dropped_and_the_skin_kept():
    """The generic face standing still; in the second frame the chin's feature point slid
    15 mm sideways (its LK window went along the jaw), while the flow's track of the chin's
    skin stayed. Checked against that track, the point is dropped and the chin stays; not
    checked, the point wins and drags it."""
    coarse = MODEL.coarse_vertices.astype(np.float64) * (-1.0, 1.0, -1.0) + (0.0, 0.0, 700.0)
    dense = MODEL.dense_vertices.astype(np.float64) * (-1.0, 1.0, -1.0) + (0.0, 0.0, 700.0)
    surfaces = [ClosestPointSurface(dense, triangulate(MODEL.dense_faces))] * 2
    chin = MODEL.feature_names.index("chin")
    targets = np.stack([coarse, coarse])[:, MODEL.coarse_features]
    targets[1, chin] += (15.0, 0.0, 0.0)
    skin = np.full((2, *coarse.shape), np.nan)
    skin[1, MODEL.coarse_features] = coarse[MODEL.coarse_features]  # the flow's tracks

    def miss(slip_mm):
        params = RegistrationParams(
            shape_modes=0, rim_weight=0.0, temporal_weight=0, feature_slip_mm=slip_mm
        )
        tracks = SkinTracks(skin, np.full_like(skin, np.nan))
        seq = fit_sequence(
            MODEL, surfaces, targets, np.zeros(2, np.uint8), params, skin=lambda *a: tracks
        )
        return np.linalg.norm(
            seq.coarse[1, MODEL.coarse_features[chin]] - coarse[MODEL.coarse_features[chin]]
        )

    checked, unchecked = miss(8.0), miss(None)
    assert checked < 1.0 and unchecked > 4.0, (checked, unchecked)  # measured 0.0 and 14.8


def test_a_line_of_sight_below_a_seen_upper_rim_is_dropped_with_the_lips_order():
    """The generic face standing still, its lips' inner rims seen in the texture where they
    are; in the second frame the upper lip's skin near its rim is given only as lines of
    sight 10 mm lower (LK left at a risen lip's old place, in the opening). Kept in order,
    those lines are dropped and the lip stays; not, they drag it down."""
    coarse = MODEL.coarse_vertices.astype(np.float64) * (-1.0, 1.0, -1.0) + (0.0, 0.0, 700.0)
    dense = MODEL.dense_vertices.astype(np.float64) * (-1.0, 1.0, -1.0) + (0.0, 0.0, 700.0)
    surfaces = [ClosestPointSurface(dense, triangulate(MODEL.dense_faces))] * 2
    targets = np.stack([coarse, coarse])[:, MODEL.coarse_features]
    pairs = np.asarray(MODEL.coarse_lip_pairs)
    columns = LipColumns.of(MODEL)
    rim_height = coarse[pairs[:, 0], 1]
    upper = np.concatenate(
        [u[coarse[u, 1] < rim_height[k] + 8.0] for k, u in enumerate(columns.upper)]
    )
    upper = np.setdiff1d(upper, MODEL.coarse_features)
    lower_place = coarse[upper] - (0.0, 10.0, 0.0)
    sights = np.full((2, *coarse.shape), np.nan)
    sights[1, upper] = lower_place / np.linalg.norm(lower_place, axis=1, keepdims=True)
    across = np.cross(coarse[pairs].reshape(-1, 3), (1.0, 0.0, 0.0))
    normals = (across / np.linalg.norm(across, axis=1, keepdims=True)).reshape(pairs.shape + (3,))
    none = np.full(normals.shape, np.nan)
    edges = LipEdges(coarse[pairs], normals, none, none, np.full((2, 3), np.nan))

    def miss(in_order: bool) -> float:
        params = RegistrationParams(
            shape_modes=0, rim_weight=0.0, temporal_weight=0, lip_order_sights=in_order
        )
        tracks = SkinTracks(np.full_like(sights, np.nan), sights.copy())  # the fit drops some
        seq = fit_sequence(
            MODEL, surfaces, targets, np.zeros(2, np.uint8), params,
            skin=lambda *a: tracks, find_opening=lambda *a: edges,
        )  # fmt: skip
        return np.linalg.norm(seq.coarse[1, upper] - coarse[upper], axis=1).mean()

    kept, dragged = miss(True), miss(False)
    assert len(upper) >= 3 and kept < 1.0 and dragged > 2.0, (kept, dragged)
