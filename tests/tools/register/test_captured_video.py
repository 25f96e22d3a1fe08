"""Registration of one captured video: shapes, flags, pose, labels, no use of ground truth."""

import shutil
from dataclasses import replace

import cv2
import h5py
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gem3d.dataset import open_file
from gem3d.eval.accuracy_registration import score_video
from gem3d.tools.capture.rig import PinholeIntrinsics
from gem3d.tools.face.pose import rigid_align, robust_rigid_fit, umeyama
from gem3d.tools.face.topology import generic_model
from gem3d.tools.register.annotations import Annotations
from gem3d.tools.register.captured_video import (
    register_reference,
    register_video,
    texture_skin_tracker,
)
from gem3d.tools.register.frame_fit import (
    LipPulls,
    pull_lips,
    released_rest,
    turned_away,
    vertex_normals,
)
from gem3d.tools.register.mouth_opening import LipEdges
from gem3d.tools.register.params import RegistrationParams
from gem3d.tools.register.scanned_video import ClosestPointSurface
from gem3d.tools.register.sequence_fit import (
    MIN_TRACKED,
    REASON,
    LipBorders,
    fit_sequence,
    frame_fit,
    lost_lower_face,
    on_corners,
    smoothed_in_time,
)
from gem3d.tools.register.tracking import track_points

VIDEO = "S01_happiness"


@pytest.fixture(scope="module")
def captures(tiny_captures):
    return tiny_captures(4, [VIDEO]) / "captures.h5"


@pytest.fixture(scope="module")
def registered(captures):
    with open_file(captures) as f:
        return register_video(f, VIDEO)


def test_registered_video_is_complete(registered):
    r = registered
    T = r.n_frames
    assert r.coarse.shape == (T, 268, 3) and r.dense.shape == (T, 4856, 3)
    assert np.isfinite(r.coarse).all() and np.isfinite(r.dense).all()
    assert r.texture.shape == (T, 240, 640, 3) and r.feature_points.shape == (T, 22, 2)
    assert (
        r.reason[0] == 5 and not r.valid[0] and r.valid[1:].mean() > 0.8
    )  # first frame: no geometry
    assert r.intensity_source == "derived" and 0 <= r.intensity.min() and r.intensity.max() == 1


def test_the_reference_frame_alone_is_fitted_as_in_the_whole_video(captures, registered):
    with open_file(captures) as f:
        alone = register_reference(f, VIDEO)
    assert registered.neutral_source == "first_frame"
    ref = int(np.flatnonzero(registered.valid)[0])
    np.testing.assert_allclose(alone, registered.coarse[ref], atol=1e-3)


def test_a_consensus_neutral_is_where_every_frame_starts(captures, registered):
    """Given the true neutral, moved anywhere, as the subject's consensus: the video starts
    from it (its reference frame much closer) and says so."""
    with open_file(captures) as f:
        truth = f.video(VIDEO)["ground_truth/coarse"][0].astype(np.float64)
        turn = Rotation.from_rotvec([0.1, -0.2, 0.05]).as_matrix()
        notes = Annotations(consensus={"S01": truth @ turn.T + [5.0, -3.0, 40.0]})
        agreed = register_video(f, VIDEO, annotations=notes)
    assert agreed.neutral_source == "consensus"
    before, after = score_video(registered), score_video(agreed)
    assert after["reference_rms_mm"] < 0.75 * before["reference_rms_mm"], (before, after)


def test_pose_follows_the_head(registered):
    r, gt = registered, registered.ground_truth
    rel = [r.rotation[t] @ r.rotation[1].T for t in range(1, r.n_frames)]
    true = [gt["rotation"][t] @ gt["rotation"][1].T for t in range(1, r.n_frames)]
    errors = [
        np.degrees(np.arccos(np.clip((np.trace(a @ b.T) - 1) / 2, -1, 1)))
        for a, b in zip(rel, true, strict=True)
    ]
    assert (
        np.mean(errors) < 3.0
    )  # measured ~1 degree; the target (1 degree) is not yet met everywhere


def test_derived_intensity_follows_the_truth(registered):
    assert np.corrcoef(registered.intensity, registered.ground_truth["intensity"])[0, 1] > 0.8


def test_registration_reads_no_ground_truth(captures, registered, tmp_path):
    stripped = tmp_path / "stripped.h5"
    shutil.copy(captures, stripped)
    with h5py.File(stripped, "r+") as f:
        del f[f"videos/{VIDEO}/ground_truth"]
    with open_file(stripped) as f:
        again = register_video(f, VIDEO)
    assert again.ground_truth is None
    for name in (
        "coarse",
        "dense",
        "rotation",
        "translation",
        "intensity",
        "feature_points",
        "reason",
    ):
        assert np.array_equal(getattr(again, name), getattr(registered, name), equal_nan=True), name


def test_similarity_and_robust_pose_recover_known_transforms():
    rng = np.random.default_rng(0)
    source = rng.normal(size=(20, 3)) * 30
    angle = np.deg2rad(12)
    R = np.array([[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]])
    s, R1, t1 = umeyama(source, 1.1 * source @ R.T + [1, 2, 3])
    assert s == pytest.approx(1.1) and np.allclose(R1, R) and np.allclose(t1, [1, 2, 3])
    target = source @ R.T + [5, 0, 700]
    target[:3] += 25  # outliers
    R2, t2 = robust_rigid_fit(source, target)
    assert np.allclose(R2, R, atol=1e-6) and np.allclose(t2, [5, 0, 700], atol=1e-4)


def test_accuracy_scores_against_the_truth(registered):
    from gem3d.eval.accuracy_registration import score_video

    s = score_video(registered)
    assert s["frames"] >= 10 and s["drift_px"] < 1.0 and s["rotation_deg"] < 3.0
    assert 0 < s["coarse_rms_mm"] < 8.0 and s["coarse_p95_mm"] >= s["coarse_rms_mm"] * 0.8


def test_a_given_feature_tracker_replaces_the_images_one(captures, registered):
    """The eval's perfect tracker: the annotated points moved as the true ones, so nothing
    drifts or is lost, and the fit uses exactly those points."""
    from gem3d.eval.accuracy_registration import perfect_tracker, score_video

    with open_file(captures) as f:
        track = perfect_tracker(f, VIDEO)
        truth = f.video(VIDEO)["ground_truth/feature_points"][()]
        r = register_video(f, VIDEO, track_features=track)
    ok = np.isfinite(r.feature_points).all(axis=(1, 2))
    moved = r.feature_points[ok] - r.feature_points[0]
    assert ok.sum() >= len(ok) - 2
    assert np.allclose(moved, truth[ok] - truth[0], atol=1e-3)
    s = score_video(r)
    assert s["drift_px"] < 1e-3 and s["lost"] == 0.0
    assert not np.allclose(r.coarse, registered.coarse)  # not the images' tracks


def generic_face_at_600(model) -> tuple[ClosestPointSurface, np.ndarray, np.ndarray]:
    """The generic dense face 600 mm in front of the camera as a surface, its feature
    points (L, 3) and its coarse mesh (V, 3)."""
    shift = np.array([0.0, 0.0, 600.0])
    quads = model.dense_faces
    triangles = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    surface = ClosestPointSurface(model.dense_vertices.astype(np.float64) + shift, triangles)
    coarse = model.coarse_vertices.astype(np.float64) + shift
    return surface, coarse[model.coarse_features], coarse


def test_a_later_frame_is_fitted_from_six_feature_points_and_bridged_with_fewer():
    """Fitting a frame after the reference from 6 points is as good as bridging it or better
    (measured over every frame of the quick development seeds); below that the frame is
    flagged and its meshes come from its neighbours."""
    model = generic_model()
    surface, features, truth = generic_face_at_600(model)
    targets = np.repeat(features[None], 3, axis=0)
    targets[1, 6:] = np.nan
    targets[2, 5:] = np.nan
    params = RegistrationParams(shape_modes=0, rim_weight=0.0)
    seq = fit_sequence(model, [surface] * 3, targets, np.zeros(3, np.uint8), params)
    assert params.min_tracked == 6 and seq.reason[0] == seq.reason[1] == 0
    assert seq.reason[2] == REASON["tracking_lost"]
    np.testing.assert_allclose(seq.coarse[2], seq.coarse[1])
    assert np.sqrt(((seq.coarse[1] - truth) ** 2).sum(axis=1).mean()) < 1.0


def test_later_frames_are_fitted_from_min_tracked_points_the_reference_needs_ten():
    model = generic_model()
    surface, features, truth = generic_face_at_600(model)
    targets = np.repeat(features[None], 4, axis=0)
    targets[0, MIN_TRACKED - 1 :] = np.nan  # 9 points: no reference yet
    targets[2, 6:] = np.nan  # 6 points after the reference: fitted
    targets[3, 5:] = np.nan  # 5: bridged
    params = RegistrationParams(shape_modes=0, rim_weight=0.0)
    seq = fit_sequence(model, [surface] * 4, targets, np.zeros(4, np.uint8), params)
    assert seq.reference == 1
    assert list(seq.reason) == [REASON["tracking_lost"], 0, 0, REASON["tracking_lost"]]
    assert np.sqrt(((seq.coarse[2] - truth) ** 2).sum(axis=1).mean()) < 1.0


def test_only_lost_lower_face_skin_that_moved_is_looked_for_again():
    model = generic_model()
    facing = model.coarse_vertices.astype(np.float64) * [-1, 1, -1] + [0, 0, 600]
    mouth, forehead = model.coarse_regions["mouth"], model.coarse_regions["forehead"]
    guess = facing.copy()
    guess[mouth, 1] -= 6.0  # the mouth predicted 6 mm down, the forehead 6 mm up
    guess[forehead, 1] += 6.0
    tracked = np.full(guess.shape, np.nan)
    tracked[mouth[:3]] = guess[mouth[:3]]  # these still have their skin tracks
    chosen = lost_lower_face(model, tracked, guess, facing, RegistrationParams().reacquire)
    assert len(chosen) > 10 and set(chosen) <= set(mouth) - set(mouth[:3])
    assert not set(chosen) & set(model.coarse_features)
    guess[mouth, 1] += 2.0  # 4 mm: too little to bother
    assert len(lost_lower_face(model, tracked, guess, facing, RegistrationParams().reacquire)) == 0


NO_IMAGES = [None] * 3  # the fake trackers below do not look at the images


def still(n: int) -> np.ndarray:
    """No head motion over n frames."""
    return np.tile(np.eye(4), (n, 1, 1))


class RaysAt600:
    """A surface at depth 600 mm seen by K: every pixel lifts onto it."""

    K = PinholeIntrinsics(600.0, 300.0, 319.5, 119.5, 640, 240)

    def point_at(self, pixels: np.ndarray) -> np.ndarray:
        rays = self.K.pixel_rays(np.asarray(pixels, np.float64))
        return rays * (600.0 / rays[:, 2:3])


def test_optical_flow_fills_in_only_the_mouth_skin_lk_lost():
    model = generic_model()
    facing = model.coarse_vertices.astype(np.float64) * [-1, 1, -1] + [0, 0, 600]
    mouth = np.setdiff1d(model.coarse_regions["mouth"], model.coarse_features)
    kept = mouth[:4]  # LK keeps these mouth points, and every point outside the mouth

    surface = RaysAt600()
    start = surface.K.project(facing)

    def lk(images, pixels):  # loses the mouth's skin but for `kept`
        vertex = np.argmin(np.linalg.norm(pixels[:, None] - start[None], axis=2), axis=1)
        out = np.repeat(pixels[None], 3, axis=0)
        out[1:, np.isin(vertex, mouth) & ~np.isin(vertex, kept)] = np.nan
        return out

    def flow(images, pixels):
        return np.repeat(pixels[None], 3, axis=0) + [[[0.0, 0.0]], [[3.0, 0.0]], [[6.0, 0.0]]]

    without = texture_skin_tracker(model, [surface] * 3, surface.K, NO_IMAGES, lk, stabilized=())(
        facing, 0, still(3)
    ).points
    chosen = np.flatnonzero(np.isfinite(without[0]).all(axis=1))  # seen squarely at frame 0
    mouth_only = ("mouth",)
    skin = texture_skin_tracker(
        model, [surface] * 3, surface.K, NO_IMAGES, lk, flow, fill=mouth_only, stabilized=()
    )(facing, 0, still(3)).points
    filled = np.isfinite(skin[2]).all(axis=1) & ~np.isfinite(without[2]).all(axis=1)
    assert set(np.flatnonzero(filled)) == set(chosen) & (set(mouth) - set(kept))
    np.testing.assert_allclose(skin[2][kept], without[2][kept])  # LK's own tracks are kept
    moved = skin[2][filled] - surface.point_at(start[filled])
    np.testing.assert_allclose(moved[:, 0], 6.0, atol=1e-6)  # 6 px at 600 mm, f = 600 px


def test_the_flows_follow_their_own_textures_and_lk_the_plain_ones():
    """The refilled textures (`tracking.flow_texture`) go to the flow, on the images
    themselves and stabilized (the chin, named steady), the plain sums to LK."""
    model = generic_model()
    facing = model.coarse_vertices.astype(np.float64) * [-1, 1, -1] + [0, 0, 600]
    surface = RaysAt600()
    plain = [np.full((240, 640, 3), k, np.uint8) for k in range(3)]
    refilled = [np.full((240, 640, 3), 10 + k, np.uint8) for k in range(3)]
    seen = {"lk": [], "flow": []}

    def tracker(name):
        def track(images, pixels):
            seen[name].append([int(im[120, 320, 0]) for im in images])
            out = np.repeat(pixels[None], 3, axis=0)
            out[1:] = np.nan  # lost: the flow fills in
            return out

        return track

    texture_skin_tracker(
        model, [surface] * 3, surface.K, plain, tracker("lk"), tracker("flow"), stabilized=(),
        steady_fill=("chin",), flow_textures=refilled,
    )(facing, 0, still(3))  # fmt: skip
    assert seen == {"lk": [[0, 1, 2]], "flow": [[10, 11, 12], [10, 11, 12]]}


class LeftHalfUnseen(RaysAt600):
    """The surface at 600 mm with no point left of the image's centre (stripes lost)."""

    def point_at(self, pixels: np.ndarray) -> np.ndarray:
        points = super().point_at(pixels)
        points[np.asarray(pixels)[:, 0] < self.K.cx] = np.nan
        return points


def test_only_the_sighted_regions_skin_keeps_its_lines_of_sight():
    """Half the face has no range data: its skin is tracked, and only in the `sighted`
    regions (here the mouth) keeps the lines of sight through its pixels; off them, and
    where the surface has a point at the tracked pixel, none."""
    model = generic_model()
    facing = model.coarse_vertices.astype(np.float64) * [-1, 1, -1] + [0, 0, 600]
    surface = LeftHalfUnseen()
    mouth = np.isin(np.arange(len(facing)), model.coarse_regions["mouth"])
    features = np.isin(np.arange(len(facing)), model.coarse_features)
    shifted = surface.K.project(facing) + [2.0, 0.0]
    off_surface = ~np.isfinite(surface.point_at(shifted)).all(axis=1)

    def lk(images, pixels):
        return np.stack([pixels, pixels + [2.0, 0.0]])

    for sighted in ((), ("mouth",)):
        points, sights = texture_skin_tracker(
            model, [surface] * 2, surface.K, NO_IMAGES, lk, sighted=sighted, stabilized=()
        )(facing, 0, still(2))  # fmt: skip
        has = np.isfinite(sights[1]).all(axis=1)
        assert not (has & ~off_surface).any() and not np.isfinite(points[1][has]).any()
        if not sighted:
            assert not has.any()
            continue
        assert has[mouth & off_surface & ~features].mean() > 0.8 and not has[~mouth].any()
        rays = surface.K.pixel_rays(shifted[has])
        np.testing.assert_allclose(sights[1][has], rays / np.linalg.norm(rays, axis=1)[:, None])


def test_lk_on_images_stabilized_by_the_heads_motion_follows_the_moved_skin():
    """A textured plane at 600 mm shifted 6 mm right (its image 6 px, fx = 600): LK runs on
    the images with that motion undone, where nothing moves, and its tracks carried back
    into the frame lift onto skin 6 mm right of where it was."""
    model = generic_model()
    facing = model.coarse_vertices.astype(np.float64) * [-1, 1, -1] + [0, 0, 600]
    surface = RaysAt600()
    rng = np.random.default_rng(3)
    grey = cv2.GaussianBlur(rng.uniform(0, 255, (240, 640)), (0, 0), 2.0)
    first = np.repeat(np.clip(grey, 0, 255).astype(np.uint8)[..., None], 3, axis=2)
    motion = still(2)
    motion[1, 0, 3] = 6.0
    seen = []

    def lk(images, pixels):
        seen.append(images[1])
        return track_points(images, pixels)[0]

    skin = texture_skin_tracker(
        model, [surface] * 2, surface.K, [first, np.roll(first, 6, axis=1)], lk, None
    )(facing, 0, motion).points
    tracked = np.isfinite(skin[1]).all(axis=1)
    assert tracked.sum() > 50
    np.testing.assert_allclose(
        skin[1][tracked] - skin[0][tracked],
        np.broadcast_to([6.0, 0.0, 0.0], (tracked.sum(), 3)),
        atol=0.1,
    )
    np.testing.assert_array_equal(seen[0][:, 20:-20], first[:, 20:-20])  # nothing moves there


def test_the_steady_regions_are_flowed_on_the_stabilized_images_over_the_same_points():
    """The head moves 6 mm right with the skin still on it; a flow that sees no motion is
    right on the stabilized images only. The chin, named steady, is flowed there and moves
    with the head, except where the flow on the images themselves lost it (left of the
    image's centre); the mouth, on the images themselves, stays; both flows follow the same
    points (so the flow's box, and the mouth's result, do not depend on the choice)."""
    model = generic_model()
    facing = model.coarse_vertices.astype(np.float64) * [-1, 1, -1] + [0, 0, 600]
    surface = RaysAt600()
    first = np.full((240, 640, 3), 128, np.uint8)
    motion = still(2)
    motion[1, 0, 3] = 6.0
    n = len(facing)
    features = np.isin(np.arange(n), model.coarse_features)
    chin, mouth = (
        np.isin(np.arange(n), model.coarse_regions[k]) & ~features for k in ("chin", "mouth")
    )
    asked = []

    def lk(images, pixels):  # loses every skin point after the first frame
        out = np.repeat(pixels[None], 2, axis=0)
        out[1:] = np.nan
        return out

    def flow(images, pixels):  # sees no motion; on the images themselves loses the left half
        asked.append(pixels.copy())
        out = np.repeat(pixels[None], 2, axis=0)
        if images[0] is first:
            out[1, pixels[:, 0] < surface.K.cx] = np.nan
        return out

    skin = texture_skin_tracker(
        model, [surface] * 2, surface.K, [first, first.copy()], lk, flow, fill=("mouth", "chin"),
        stabilized=(), steady_fill=("chin",),
    )(facing, 0, motion).points  # fmt: skip
    start = surface.K.project(facing)
    moved = skin[1] - surface.point_at(start)
    on_chin, on_mouth = (m & np.isfinite(moved).all(axis=1) for m in (chin, mouth))
    assert on_chin.sum() > 5 and on_mouth.sum() > 5
    assert not (on_chin | on_mouth)[start[:, 0] < surface.K.cx].any()
    np.testing.assert_allclose(moved[on_chin], [[6.0, 0.0, 0.0]] * on_chin.sum(), atol=0.05)
    np.testing.assert_allclose(moved[on_mouth], 0.0, atol=1e-9)
    assert len(asked) == 2 and np.array_equal(asked[0], asked[1])


@pytest.mark.parametrize("slid_px", [4.0, 30.0])  # px = mm at 600 mm
def test_an_lk_track_far_from_the_flows_has_slid_and_the_flows_replaces_it(slid_px):
    """LK moves every point `slid_px` right (so no neighbour check rejects them), the flow
    keeps them still: 30 mm apart the mouth's tracks are the flow's, 4 mm apart LK's; outside
    the mouth LK's are kept either way (the flow does not cover it)."""
    model = generic_model()
    facing = model.coarse_vertices.astype(np.float64) * [-1, 1, -1] + [0, 0, 600]
    mouth = np.isin(np.arange(len(facing)), model.coarse_regions["mouth"])
    mouth &= ~np.isin(np.arange(len(facing)), model.coarse_features)
    surface = RaysAt600()

    def lk(images, pixels):
        return np.stack([pixels, pixels + [slid_px, 0.0]])

    def flow(images, pixels):
        return np.stack([pixels, pixels])

    skin = texture_skin_tracker(
        model, [surface] * 2, surface.K, NO_IMAGES, lk, flow, 8.0, ("mouth",), stabilized=()
    )(facing, 0, still(2)).points
    tracked = np.isfinite(skin[1]).all(axis=1)
    moved = skin[1] - skin[0]
    assert tracked[mouth].sum() > 10 and tracked[~mouth].sum() > 50
    np.testing.assert_allclose(moved[tracked & ~mouth, 0], slid_px, atol=1e-9)
    np.testing.assert_allclose(
        moved[tracked & mouth, 0], slid_px if slid_px < 8 else 0.0, atol=1e-9
    )


@pytest.mark.parametrize("skin_px", [0.0, 12.0])
def test_parted_tracks_keep_the_one_that_looks_like_its_skin(skin_px):
    """A textured plane at 600 mm whose image moves `skin_px` right; LK says 12 px, the flow
    0: 12 mm apart, so one slid. By appearance the one on the moved skin is kept (LK's where
    the skin moved, the flow's where it did not); without, always the flow's."""
    model = generic_model()
    facing = model.coarse_vertices.astype(np.float64) * [-1, 1, -1] + [0, 0, 600]
    mouth = np.isin(np.arange(len(facing)), model.coarse_regions["mouth"])
    mouth &= ~np.isin(np.arange(len(facing)), model.coarse_features)
    surface = RaysAt600()
    grey = cv2.GaussianBlur(np.random.default_rng(4).uniform(0, 255, (240, 640)), (0, 0), 2.0)
    first = np.repeat(np.clip(grey, 0, 255).astype(np.uint8)[..., None], 3, axis=2)
    images = [first, np.roll(first, int(skin_px), axis=1)]

    def lk(images, pixels):
        return np.stack([pixels, pixels + [12.0, 0.0]])

    def flow(images, pixels):
        return np.stack([pixels, pixels])

    def moved(by_appearance):
        skin = texture_skin_tracker(
            model, [surface] * 2, surface.K, images, lk, flow, 8.0, ("mouth",), stabilized=(),
            by_appearance=by_appearance,
        )(facing, 0, still(2)).points  # fmt: skip
        tracked = np.isfinite(skin[1]).all(axis=1) & mouth
        assert tracked.sum() > 10
        return (skin[1] - skin[0])[tracked, 0]

    np.testing.assert_allclose(moved(True), skin_px, atol=1e-9)
    np.testing.assert_allclose(moved(False), 0.0, atol=1e-9)


def test_lips_are_pulled_across_their_edges_and_free_along_the_lip_line():
    """Vertex 0 has a hole's edge agreeing with the opening's, 1 one 10 mm across it (merged
    with a hole above the lip), 2 the opening alone, 3 the hole's edge alone."""
    params = RegistrationParams()
    along, up = np.array([1.0, 0.0, 0.0]), np.array([0.0, -1.0, 0.0])
    rim = np.full((5, 3), np.nan)
    rim[[0, 1, 3]] = [[0.0, -3.0, 600.0], [5.0, -12.0, 600.0], [0.0, 0.0, 600.0]]
    points = np.full((5, 3), np.nan)
    points[:3] = [[0.0, -2.0, 600.0], [0.0, -2.0, 600.0], [0.0, -2.0, 600.0]]
    normals = np.full((5, 3), np.nan)
    normals[:3] = np.cross(points[:3], along)
    normals[:3] /= np.linalg.norm(normals[:3], axis=1, keepdims=True)
    handles = np.full((5, 3), np.nan)
    weights = np.tile(np.eye(3), (5, 1, 1))
    pull_lips(handles, weights, LipPulls(along, rim, (points, normals)), params)
    np.testing.assert_allclose(weights[:4] @ along, 0.0, atol=1e-12)  # free along the lips
    rim_w = params.rim_weight * (np.eye(3) - np.outer(along, along))
    opening_w = params.opening_weight * normals[:3, :, None] * normals[:3, None, :]
    np.testing.assert_allclose(weights[0], rim_w + opening_w[0])  # both: summed
    np.testing.assert_allclose(  # at the summed pulls' minimum
        weights[0] @ handles[0], rim_w @ rim[0] + opening_w[0] @ points[0], atol=1e-9
    )
    assert abs(handles[0] @ up - 2.5) < 0.01  # between the two, 3 and 2 mm up
    np.testing.assert_allclose(weights[[1, 2]], opening_w[[1, 2]])  # the far edge dropped
    np.testing.assert_allclose(((handles[[1, 2]] - points[[1, 2]]) * normals[[1, 2]]).sum(1), 0)
    np.testing.assert_allclose(weights[3], rim_w)
    np.testing.assert_allclose(handles[3], rim[3])
    assert np.isnan(handles[4]).all() and np.allclose(weights[4], np.eye(3))  # untouched


def test_at_the_vermilions_borders_a_skin_track_wins_over_a_disagreeing_opening():
    """Vertices 0 and 1 are borders with skin tracks, 1 mm and 10 mm across the opening's
    edge: the near one is summed with the edge, the far one kept alone; vertex 2, not a
    border, with a track 10 mm across, is the edge's."""
    params = RegistrationParams()
    along = np.array([1.0, 0.0, 0.0])
    points = np.tile([0.0, -2.0, 600.0], (3, 1))
    normals = np.cross(points, along)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    skin = points - normals * [[1.0], [10.0], [10.0]]
    handles, weights = skin.copy(), np.tile(params.skin_weight * np.eye(3), (3, 1, 1))
    skin_first = np.array([True, True, False])
    pulls = LipPulls(along, opening=(points, normals), skin_first=skin_first)
    pull_lips(handles, weights, pulls, params)
    opening_w = params.opening_weight * normals[:, :, None] * normals[:, None, :]
    np.testing.assert_allclose(weights[0], params.skin_weight * np.eye(3) + opening_w[0])
    np.testing.assert_allclose(handles[1], skin[1])
    np.testing.assert_allclose(weights[1], params.skin_weight * np.eye(3))
    np.testing.assert_allclose(weights[2], opening_w[2])
    np.testing.assert_allclose((handles[2] - points[2]) @ normals[2], 0.0, atol=1e-9)


def edges_with(outer: np.ndarray, ends: np.ndarray) -> LipEdges:
    """Lip edges with the given outer points (P, 2, 3) and ends (2, 3); nothing else seen."""
    closed = np.full(outer.shape, np.nan)
    normals = np.cross(outer, [1.0, 0.0, 0.0])
    return LipEdges(closed, closed, outer, normals, ends)


def test_the_mouth_corners_are_drawn_onto_the_lines_through_the_openings_ends():
    model = generic_model()
    guess = model.coarse_vertices.astype(np.float64) * [-1, 1, -1] + [0, 0, 600]  # facing
    along = np.array([-1.0, 0.0, 0.0])  # the head's right, in the camera frame
    ends = np.array([[-0.04, 0.1, 1.0], [0.05, 0.1, 1.0]])
    ends /= np.linalg.norm(ends, axis=1, keepdims=True)
    points, directions = on_corners(
        edges_with(np.full((3, 2, 3), np.nan), ends), model, guess, along
    )
    corner = {k: model.coarse_features[model.feature_names.index(k)] for k in
              ("right_mouth_corner", "left_mouth_corner")}  # fmt: skip
    lower, upper = sorted(corner.values(), key=lambda v: guess[v] @ along)
    np.testing.assert_allclose(directions[[lower, upper]], ends)  # the -along end first
    assert np.isfinite(points).all(axis=1).sum() == 2
    for v in (lower, upper):  # on its line, the point nearest to the mesh's corner
        d = directions[v]
        np.testing.assert_allclose(np.cross(points[v], d), 0.0, atol=1e-9)
        np.testing.assert_allclose((guess[v] - points[v]) @ d, 0.0, atol=1e-9)
    handles = np.full(guess.shape, np.nan)
    weights = np.tile(np.eye(3), (len(guess), 1, 1))
    pull_lips(handles, weights, LipPulls(along, ends=(points, directions)), RegistrationParams())
    np.testing.assert_allclose(weights[lower] @ directions[lower], 0.0, atol=1e-12)  # free along
    assert np.linalg.matrix_rank(weights[lower]) == 2


def test_lip_borders_keep_their_vertex_and_offset_from_the_reference_on():
    """The lips' outer edges at the reference pick the nearest mouth vertex (not a lip line
    one); a later frame's edges place it at the same offset, turned with the head."""
    model = generic_model()
    reference = model.coarse_vertices.astype(np.float64) * [-1, 1, -1] + [0, 0, 600]
    pairs = np.asarray(model.coarse_lip_pairs)
    up = np.array([0.0, -1.0, 0.0])
    centres = 0.5 * (reference[pairs[:, 0]] + reference[pairs[:, 1]])
    outer = np.stack([centres + 6.0 * up, centres - 9.0 * up], axis=1)
    borders = LipBorders.at_reference(edges_with(outer, np.full((2, 3), np.nan)), reference, model)
    mouth = np.setdiff1d(model.coarse_regions["mouth"], pairs.ravel())
    for k, j in np.ndindex(*borders.vertices.shape):
        v = borders.vertices[k, j]
        assert v in mouth
        distances = np.linalg.norm(reference[mouth] - outer[k, j], axis=1)
        assert np.isclose(np.linalg.norm(reference[v] - outer[k, j]), distances.min())
        np.testing.assert_allclose(borders.offsets[k, j], reference[v] - outer[k, j])
    R = Rotation.from_rotvec([0.0, 0.2, 0.0]).as_matrix()
    later = outer + [0.0, -5.0, 0.0]  # raised 5 mm
    points, normals = np.full(reference.shape, np.nan), np.full(reference.shape, np.nan)
    borders.place(edges_with(later, np.full((2, 3), np.nan)), R, points, normals)
    v = borders.vertices[1, 0]
    np.testing.assert_allclose(points[v], later[1, 0] + R @ borders.offsets[1, 0])
    assert np.isfinite(points).all(axis=1).sum() == len(np.unique(borders.vertices))


def test_the_rest_shape_is_released_only_where_the_first_fit_moved_far():
    prior = np.zeros((4, 3))
    fitted = np.array([[1.0, 0, 0], [0, 4.0, 0], [0, 0, 6.0], [0, 0, 9.0]])
    rest = released_rest(prior, fitted, 2.0, 6.0)
    np.testing.assert_allclose(rest[[0, 2, 3]], [[0, 0, 0], [0, 0, 6.0], [0, 0, 9.0]])
    np.testing.assert_allclose(rest[1], [0, 2.0, 0])  # half-way up the smooth step
    assert released_rest(prior, fitted[:1], 2.0, 6.0) is prior  # nothing moved far: one pass


@pytest.mark.parametrize("drop_mm", [1.0, 12.0])
def test_a_frame_that_moved_far_is_fitted_again_closer(drop_mm):
    """A jaw opened 12 mm (all 22 points and the surface given): fitted again from the first
    fit where it moved far, the mesh lands closer to the open face; opened 1 mm, nothing
    moved far enough and the fit is the single pass's."""
    model = generic_model()
    shift, upsample = np.array([0.0, 0.0, 600.0]), model.upsample_matrix()
    triangles = np.concatenate([model.dense_faces[:, [0, 1, 2]], model.dense_faces[:, [0, 2, 3]]])
    neutral = model.coarse_vertices.astype(np.float64)
    lips = neutral[model.coarse_features[model.feature_names.index("upper_lip")], 1]
    carried = np.clip((lips - neutral[:, 1]) / 20.0, 0.0, 1.0)  # fully 20 mm below the lips
    opened = neutral - drop_mm * carried[:, None] * [0.0, 1.0, 0.3]
    surfaces = [ClosestPointSurface(upsample @ x + shift, triangles) for x in (neutral, opened)]
    targets = np.stack([x[model.coarse_features] + shift for x in (neutral, opened)])
    errors = {}
    for refit in (None, (2.0, 6.0)):
        params = RegistrationParams(shape_modes=0, rim_weight=0.0, refit_mm=refit)
        seq = fit_sequence(model, surfaces, targets, np.zeros(2, np.uint8), params)
        errors[refit] = np.sqrt(((seq.coarse[1] - opened - shift) ** 2).sum(axis=1).mean())
    if drop_mm > 6:
        assert errors[(2.0, 6.0)] < 0.92 * errors[None]
    else:
        assert errors[(2.0, 6.0)] == errors[None]


def test_annotation_errors_bend_neither_the_reference_nor_the_frames_after_it():
    """A face given as the subject's neutral, its first-frame points annotated 2 mm off: the
    reference follows them loosely, staying near the face, and the later frames (the head
    turned) keep each point's offset, so their shape is the reference's: no deformation."""
    model = generic_model()
    quads, shift = model.dense_faces, np.array([0.0, 0.0, 600.0])
    triangles = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    face, dense = model.coarse_vertices.astype(np.float64), model.dense_vertices.astype(float)
    error = np.random.default_rng(3).normal(0, 1, (len(model.feature_names), 3))
    error *= 2.0 / np.linalg.norm(error, axis=1, keepdims=True)
    surfaces, targets = [], []
    for angle in (0.0, 0.05, 0.1):
        turn = Rotation.from_rotvec([0.0, angle, 0.0]).as_matrix()
        surfaces.append(ClosestPointSurface(dense @ turn.T + shift, triangles))
        targets.append((face[model.coarse_features] + error) @ turn.T + shift)
    params = RegistrationParams(rim_weight=0.0, temporal_weight=0.0)
    seq = fit_sequence(model, surfaces, np.stack(targets), np.zeros(3, np.uint8), params,
                       neutral=face)  # fmt: skip
    rms = lambda a, b: np.sqrt(((rigid_align(a, b) - b) ** 2).sum(axis=1).mean())  # noqa: E731
    assert rms(seq.coarse[0], face + shift) < 0.5  # measured 0.40
    local = seq.local
    for t in (1, 2):
        assert rms(local[t], local[0]) < 0.05  # measured 0.02
    strict = fit_sequence(model, surfaces, np.stack(targets), np.zeros(3, np.uint8),
                          replace(params, reference_feature_weight=20.0), neutral=face)  # fmt: skip
    assert rms(strict.coarse[0], face + shift) > 1.6 * rms(seq.coarse[0], face + shift)  # 0.79


def test_smoothing_in_time_keeps_the_motion_and_a_steady_expression_and_damps_jitter():
    rng = np.random.default_rng(3)
    T, face = 7, rng.normal(0, 30, (50, 3))
    still = np.arange(10)  # the skin no expression moves
    rotation = Rotation.from_euler("y", np.linspace(0, 20, T)[:, None], degrees=True).as_matrix()
    translation = np.column_stack([np.linspace(0, 15, T), np.zeros(T), np.full(T, 700.0)])
    moving = np.arange(50) >= 10
    opening = np.linspace(0, 1, T)[:, None, None] * rng.normal(0, 3, (1, 50, 3)) * moving[:, None]
    sign = np.where(np.arange(T) % 2, 0.4, -0.4)[:, None, None]
    jitter = sign * rng.normal(0, 1, (1, 50, 3)) * moving[:, None]
    fitted = np.array([True, True, True, True, False, True, True])

    def camera(local):
        return np.einsum("tij,tvj->tvi", rotation, local) + translation[:, None]

    steady = camera(face + opening)  # the head turns, the expression grows steadily
    dense = camera(rng.normal(0, 30, (80, 3)) + 2 * opening[:, :40].repeat(2, axis=1))
    coarse_out, dense_out = smoothed_in_time(steady, dense, still, fitted, 0.25)
    np.testing.assert_allclose(coarse_out, steady, atol=1e-9)
    np.testing.assert_allclose(dense_out, dense, atol=1e-9)
    noisy = camera(face + opening + jitter)
    out, _ = smoothed_in_time(noisy, noisy, still, fitted, 0.25)
    inner = [1, 2]  # both neighbours fitted; 3, 5 and 6 border a gap or the end
    np.testing.assert_allclose(out[inner], steady[inner], atol=1e-9)  # [1 2 1] / 4 cancels it
    np.testing.assert_array_equal(out[[0, 3, 4, 5, 6]], noisy[[0, 3, 4, 5, 6]])
    assert smoothed_in_time(noisy, noisy, still, fitted, 0.0)[0] is noisy


class _FartherAlongRays:
    """A surface 2 mm beyond every point along its camera ray."""

    def __init__(self, along_rays: bool) -> None:
        self.along_rays = along_rays

    def project_onto(self, points: np.ndarray) -> np.ndarray:
        return points * (1 + 2.0 / np.linalg.norm(points, axis=1, keepdims=True))


def test_only_dense_vertices_facing_the_camera_are_drawn_along_its_rays():
    model = generic_model()
    coarse = model.coarse_vertices.astype(np.float64) * [-1, 1, -1] + [0, 0, 600]  # facing
    fit = frame_fit(model)
    upsampled = fit.upsample @ coarse
    rays, anywhere = (fit.dense(coarse, _FartherAlongRays(b)) for b in (True, False))
    away = turned_away(upsampled, vertex_normals(upsampled, model.dense_faces), 0.3)
    assert 0.03 < away.mean() < 0.3  # the jaw's sides, under the chin, the nose's flanks
    moved = np.linalg.norm(rays - upsampled, axis=1)
    assert np.median(moved[~away]) > 1.0  # toward the surface 2 mm away (less the prior)
    assert moved[away].mean() < 0.5 * np.linalg.norm(anywhere - upsampled, axis=1)[away].mean()


def test_optical_flow_fills_the_regions_asked_for_and_lost_feature_points():
    """With `fill` naming the brows and "features", the flow fills what LK lost there and the
    feature vertices (which LK's skin tracks leave to the feature tracker), and nowhere else."""
    model = generic_model()
    facing = model.coarse_vertices.astype(np.float64) * [-1, 1, -1] + [0, 0, 600]
    surface = RaysAt600()
    n = len(facing)
    features = np.isin(np.arange(n), model.coarse_features)
    brows = np.isin(np.arange(n), model.coarse_regions["brows"]) & ~features

    def lk(images, pixels):  # loses every skin point after the first frame
        out = np.repeat(pixels[None], 2, axis=0)
        out[1:] = np.nan
        return out

    def flow(images, pixels):
        return np.repeat(pixels[None], 2, axis=0)

    skin = texture_skin_tracker(
        model, [surface] * 2, surface.K, NO_IMAGES, lk, flow, fill=("brows", "features"),
        stabilized=(),
    )(facing, 0, still(2)).points  # fmt: skip
    seen = np.isfinite(skin[0]).all(axis=1) | features  # frame 0: LK's own, feature vertices not
    filled = np.isfinite(skin[1]).all(axis=1)
    assert filled[brows & seen].all() and filled[features & seen].sum() >= 15
    assert not filled[~(brows | features)].any()


def test_untracked_vertices_get_no_skin_tracks_from_lk_or_the_flow():
    """The lips' inner rims left out (the hole opens under them at a closed reference):
    neither tracker gives them a point; the rest of the mouth is filled."""
    model = generic_model()
    facing = model.coarse_vertices.astype(np.float64) * [-1, 1, -1] + [0, 0, 600]
    surface = RaysAt600()
    rims = np.ravel(model.coarse_lip_pairs)
    mouth = np.setdiff1d(model.coarse_regions["mouth"], [*rims, *model.coarse_features])

    def track(images, pixels):
        return np.repeat(pixels[None], 2, axis=0)

    def lk(images, pixels):  # loses every point after the first frame: the flow fills
        out = track(images, pixels)
        out[1:] = np.nan
        return out

    for first in (track, lk):
        skin = texture_skin_tracker(
            model, [surface] * 2, surface.K, NO_IMAGES, first, track, fill=("mouth",),
            untracked=rims, stabilized=(),
        )(facing, 0, still(2)).points  # fmt: skip
        assert np.isnan(skin[:, rims]).all()
        assert np.isfinite(skin[1, mouth]).all(axis=1).sum() >= len(mouth) // 2
