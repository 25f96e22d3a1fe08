"""A video's fit, frame after frame: the reference frame first, then every later frame.

The reference is the first frame with geometry, where the subject's neutral (fitted by hand,
agreed by its videos, or the most probable face of the neutral shape model) is placed on the
tracked points and the range surface. Every later frame fits that reference, moved with the
head (`frame_fit`); where the fit moved far from it, the frame is fitted again, similar to its
first fit there. Frames without enough tracked points are flagged and bridged from their
neighbours, and each frame's local shape is blended with its neighbours' (temporally
consistent).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial

import numpy as np
import scipy.sparse as sp
from threadpoolctl import threadpool_limits

from gem3d.dataset.schema import current_schema
from gem3d.tools.face.pose import robust_rigid_fit, weighted_kabsch
from gem3d.tools.face.topology import FaceModel

from .asap import AsapFit
from .frame_fit import (
    FrameFit,
    LipPulls,
    dense_interpolation,
    mesh_laplacian,
    place_model,
    tangent_planes,
    vertex_normals,
)
from .jaw_hinge import JawHinge, dense_carried_share
from .lines_of_sight import nearest_on_sights
from .lip_order import LipColumns, out_of_order
from .lip_rim import HoleExits, LipRim, where_parted
from .mouth_opening import LipEdges
from .params import OpeningFinder, RegistrationParams, SkinReacquirer, SkinTracker, Surface
from .range_surface import RangeSurface
from .shape_model import ShapeModel, population_shape_model
from .skin_reacquire import ReacquireParams
from .skin_tracking import SkinTrackingParams, SkinTracks, facing_camera
from .stripe_bias import DebiasedSurface
from .surface_icp import surface_icp, surface_misfit

REASON = {name: code for code, name in enumerate(current_schema().enums["frame_reason"])}
HEAD_FRAME_MODES = 30  # the shape model's modes a head frame is found with
HEAD_FRAME_NOISE_MM = 1.0  # ...and each vertex's tolerance there
MIN_TRACKED = 10  # feature points a video's reference frame needs (later ones: min_tracked)


@dataclass(frozen=True)
class LipBorders:
    """Where the lips' outer edges in the texture (the vermilion's borders) sit on the mesh:
    the mouth vertex nearest to each at the reference frame, (P, 2) indices (-1: none), and
    its offset from it there (P, 2, 3), camera frame. The lip line's vertices follow the
    inner rims; the borders hold the lips' other side, whose skin the trackers lose as a lip
    curls or rises (the upper lip's feature point, for one, is one of these vertices)."""

    vertices: np.ndarray
    offsets: np.ndarray

    @classmethod
    def at_reference(cls, edges: LipEdges, reference: np.ndarray, model: FaceModel) -> LipBorders:
        """The borders found in the reference frame's texture, `edges`, on its fit."""
        lips = np.asarray(model.coarse_lip_pairs).ravel()
        candidates = np.setdiff1d(model.coarse_regions["mouth"], lips)
        vertices = np.full(edges.outer_points.shape[:2], -1)
        offsets = np.zeros(edges.outer_points.shape)
        for k, j in np.ndindex(*vertices.shape):
            x = edges.outer_points[k, j]
            if np.isfinite(x).all():
                v = candidates[np.argmin(np.linalg.norm(reference[candidates] - x, axis=1))]
                vertices[k, j], offsets[k, j] = v, reference[v] - x
        return cls(vertices, offsets)

    def place(
        self, edges: LipEdges, R: np.ndarray, points: np.ndarray, normals: np.ndarray
    ) -> None:
        """Set the border vertices' planes (`points`, `normals`, (V, 3)) in a frame from its
        `edges`, each offset moved by the head's rotation `R` since the reference."""
        for k, j in np.ndindex(*self.vertices.shape):
            v, x = self.vertices[k, j], edges.outer_points[k, j]
            if v >= 0 and np.isfinite(x).all():
                points[v], normals[v] = x + R @ self.offsets[k, j], edges.outer_normals[k, j]


def on_vertices(edges: LipEdges, pairs: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The opening's edges per lip pair as points and normals (n, 3) on the pairs' vertices
    (upper, lower), NaN rows elsewhere."""
    points, normals = np.full((n, 3), np.nan), np.full((n, 3), np.nan)
    index = np.asarray(pairs).ravel()
    points[index], normals[index] = edges.points.reshape(-1, 3), edges.normals.reshape(-1, 3)
    return points, normals


def on_corners(
    edges: LipEdges, model: FaceModel, guess: np.ndarray, along: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The opening's ends as points and unit directions (V, 3) of lines of sight on the mouth
    corners' vertices (the one further along `along` in the mesh `guess` (V, 3) gets the
    +along end), NaN rows elsewhere; the points are the lines' nearest to `guess`."""
    points, directions = np.full(guess.shape, np.nan), np.full(guess.shape, np.nan)
    names = ("right_mouth_corner", "left_mouth_corner")
    corners = np.array([model.coarse_features[model.feature_names.index(k)] for k in names])
    corners = corners[np.argsort(guess[corners] @ along)]
    for v, d in zip(corners, edges.ends, strict=True):
        if np.isfinite(d).all():
            points[v], directions[v] = d * (d @ guess[v]), d
    return points, directions


def lost_lower_face(
    model: FaceModel,
    tracked: np.ndarray,
    guess: np.ndarray,
    prior: np.ndarray,
    params: ReacquireParams,
) -> np.ndarray:
    """Mouth, jaw and chin vertices (not feature points) with no skin point in `tracked`
    (V, 3), facing the camera in `guess` (V, 3) as squarely as the skin tracker asks of the
    vertices it follows, and predicted at least `params.min_deformation_mm` from the rigidly
    moved reference `prior`: where the skin stretches, and where a face that barely moves is
    better left to the fit."""
    lower = np.concatenate([model.coarse_regions[k] for k in ("mouth", "jaw", "chin")])
    lower = np.setdiff1d(lower, model.coarse_features)
    normals = vertex_normals(guess, model.coarse_faces)
    keep = (
        ~np.isfinite(tracked[lower]).all(axis=1)
        & facing_camera(guess[lower], normals[lower], SkinTrackingParams().min_facing)
        & (np.linalg.norm(guess[lower] - prior[lower], axis=1) >= params.min_deformation_mm)
    )
    return lower[keep]


def least_deforming(model: FaceModel, step: int = 3) -> np.ndarray:
    """Dense vertices of the forehead and nose (every `step`-th): the skin expressions move
    least, matched to the measured surface for the head's rigid motion."""
    region = np.concatenate([model.dense_regions["forehead"], model.dense_regions["nose"]])
    return np.sort(region)[::step]


def head_frame(model: FaceModel, neutral: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The head frame of a subject's neutral coarse fit (V, 3), camera frame, as a rigid
    motion head -> camera: turned as the neutral is most probable under the population's
    neutral shape model (`ShapeModel.pose_of`, its coefficients and pose fitted together over
    every vertex), its origin midway between the neutral's inner eye corners (as the generic
    model's is). It follows from the neutral alone (the population is drawn with a seed of
    its own), and what the modes explain of a face's own shape no longer turns it: on
    synthetic faces' true neutrals 0.0-0.5 degrees from the generator's frame, against
    0.0-2.1 for a rigid fit of the generic model over every vertex and 2-7 for its 9 rigid
    vertices."""
    with threadpool_limits(1):  # the same frame in a build's workers and in its own process
        R, _ = population_shape_model(HEAD_FRAME_MODES).pose_of(neutral, HEAD_FRAME_NOISE_MM)
    generic = model.coarse_vertices.astype(np.float64)
    corners = [model.feature(k) for k in ("right_eye_inner", "left_eye_inner")]
    return R, neutral[corners].mean(axis=0) - R @ generic[corners].mean(axis=0)


def head_pose(
    model: FaceModel, coarse: np.ndarray, reference: int
) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame rigid pose (T, 3, 3), (T, 3), head -> camera, of fitted coarse meshes (T, V,
    3): the head frame of the reference frame's fit (`head_frame`), and in every frame the
    robust weighted Kabsch of that fit's own rigid vertices onto the frame's."""
    R0, t0 = head_frame(model, coarse[reference])
    rigid = np.asarray(model.coarse_rigid)
    own = (np.asarray(coarse[reference][rigid], np.float64) - t0) @ R0  # head frame
    rotation = np.zeros((len(coarse), 3, 3))
    translation = np.zeros((len(coarse), 3))
    for t in range(len(coarse)):
        rotation[t], translation[t] = robust_rigid_fit(own, coarse[t][rigid])
    rotation[reference], translation[reference] = R0, t0
    return rotation, translation


def bridge(values: np.ndarray, good: np.ndarray) -> np.ndarray:
    """Frames (T, ...) not good, interpolated linearly from the nearest good ones."""
    idx = np.flatnonzero(good)
    out = values.copy()
    for t in np.flatnonzero(~good):
        before, after = idx[idx < t], idx[idx > t]
        if len(before) and len(after):
            a, b = before[-1], after[0]
            w = (t - a) / (b - a)
            out[t] = (1 - w) * values[a] + w * values[b]
        else:
            out[t] = values[before[-1] if len(before) else after[0]]
    return out


@dataclass
class SequenceFit:
    """Fitted meshes and head pose of one video (camera frame), frames without geometry
    bridged from their neighbours."""

    coarse: np.ndarray  # (T, V, 3) float64
    dense: np.ndarray  # (T, Vd, 3) float64
    rotation: np.ndarray  # (T, 3, 3) head -> camera
    translation: np.ndarray  # (T, 3) mm
    reason: np.ndarray  # (T,) uint8, with bridged frames marked
    reference: int  # the first frame with geometry: the generic model is placed there

    @property
    def local(self) -> np.ndarray:
        """The coarse local deformation (T, V, 3): head pose removed."""
        return np.einsum("tji,tvj->tvi", self.rotation, self.coarse - self.translation[:, None])


#: `track(textures, first) -> points`: the first frame's feature points (L, 2), field-0 pixels,
#: followed through a video's texture images (None where missing): (T, L, 2), NaN where lost.
FeatureTracker = Callable[[list[np.ndarray | None], np.ndarray], np.ndarray]


def frame_fit(model: FaceModel, params: RegistrationParams | None = None) -> FrameFit:
    """One frame's fit of the generic model's coarse and dense meshes, with `params`."""
    params = params or RegistrationParams()
    return FrameFit(
        AsapFit(model.coarse_faces, len(model.coarse_vertices)),
        mesh_laplacian(len(model.dense_vertices), model.dense_faces),
        dense_interpolation(model, params.dense_biharmonic),
        params,
        np.asarray(model.coarse_features),
        model.coarse_faces,
        model.dense_faces,
        np.asarray(model.coarse_to_dense),
    )


def fit_reference(
    model: FaceModel,
    fit: FrameFit,
    surface: Surface,
    feature_targets: np.ndarray,
    neutral: np.ndarray | None = None,
    shape: ShapeModel | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The coarse and dense fit of a video's reference frame (its first with geometry): the
    subject's neutral (else the shape model's most probable face, else the generic model)
    placed on the frame's 3D feature points (L, 3), laid onto its surface (each vertex's
    neighbourhood kept similar), then fitted as every frame; a capture's range surface with
    its bias between the stripes taken out, as it is on the face placed (`stripe_bias`),
    the face placed again on it first. `shape` None: the synthetic population's
    (`params.shape_modes` modes, none if 0)."""
    params = fit.params
    if shape is None and params.shape_modes > 0:
        shape = population_shape_model(params.shape_modes)
    planes = tangent_planes(surface, model.coarse_faces, params.min_facing, params.hidden_mm)
    # along camera rays a point's depth is the surface's at its pixel, the planes hold the
    # pose too, and those the stripes got wrong weigh less; a scan's closest-point surface
    # is fitted as before (on the real test scan the planes' pose folded the nose's sides)
    rays = surface.along_rays
    depth = params.reference_depth_share if rays else 1.0
    place = partial(
        place_model, model, feature_targets, neutral, shape, noise_mm=params.shape_noise_mm,
        depth_share=depth, robust_mm=params.shape_robust_mm if rays else None,
        pose_from_planes=rays,
    )  # fmt: skip
    placed = place(planes=planes)
    if rays and isinstance(surface, RangeSurface):
        captured = surface
        for _ in range(params.stripe_bias_rounds):
            # the surface's bias between its stripes, as it would be on the face just placed
            face = fit.upsample @ placed + generic_detail(
                model, fit.upsample, head_frame(model, placed)[0]
            )
            surface = DebiasedSurface.of(captured, face, model.dense_faces)
            planes = tangent_planes(
                surface, model.coarse_faces, params.min_facing, params.hidden_mm
            )
            placed = place(planes=planes)
    generic = neutral is None and shape is None
    # a face's own shape: laid as a frame, its points followed loosely (a hand annotation)
    lay_on = params.reference if generic else params.frame
    weight = params.feature_weight if generic else reference_weights(model, params)
    laid = fit.coarse(placed, feature_targets, surface, None, lay_on, None, weight, depth)
    detail = None
    if params.dense_detail:
        detail = generic_detail(model, fit.upsample, head_frame(model, laid)[0])
    return fit(
        laid, feature_targets, surface, feature_weight=weight, detail=detail, depth_share=depth
    )


def reference_weights(model: FaceModel, params: RegistrationParams) -> np.ndarray:
    """The weight of each feature point (L,) laying a face's own shape on the reference:
    `params.reference_feature_weight` (loosely, as a hand annotation), but
    `params.feature_weight` (as in every later frame) for those `params.reference_tight`
    names (ValueError for a name that is no feature point's)."""
    unknown = sorted(set(params.reference_tight) - set(model.feature_names))
    if unknown:
        raise ValueError(f"reference_tight: no feature point {', '.join(unknown)}")
    tight = np.isin(model.feature_names, params.reference_tight)
    return np.where(tight, params.feature_weight, params.reference_feature_weight)


def generic_detail(model: FaceModel, upsample: sp.csr_matrix, rotation: np.ndarray) -> np.ndarray:
    """The generic model's dense detail (Vd, 3): its dense vertices' offsets from its coarse
    mesh upsampled (by `upsample`, the model's), turned by `rotation` (head -> camera); where
    the range data show the skin the reference frame's dense fit replaces it with the
    subject's own."""
    coarse = model.coarse_vertices.astype(np.float64)
    offsets = model.dense_vertices.astype(np.float64) - upsample @ coarse
    return offsets @ np.asarray(rotation).T


def reference_alone(
    model: FaceModel,
    params: RegistrationParams | None,
    surface: Surface | None,
    feature_targets: np.ndarray,
    neutral: np.ndarray | None = None,
    shape: ShapeModel | None = None,
) -> np.ndarray | None:
    """A frame's coarse fit (V, 3) as `fit_sequence` fits its reference, when it can be one
    (a surface and `MIN_TRACKED` feature points on it; else None): the subjects' consensus
    neutrals are agreed from these before any video is registered."""
    if surface is None or np.isfinite(feature_targets).all(axis=1).sum() < MIN_TRACKED:
        return None
    fit = frame_fit(model, params)
    return fit_reference(model, fit, surface, feature_targets, neutral, shape)[0]


def fit_sequence(
    model: FaceModel,
    surfaces: list[Surface | None],
    feature_targets: np.ndarray,
    reason: np.ndarray,
    params: RegistrationParams | None = None,
    progress: Callable[[int], None] | None = None,
    skin: SkinTracker | None = None,
    neutral: np.ndarray | None = None,
    shape: ShapeModel | None = None,
    reacquire_skin: SkinReacquirer | None = None,
    find_opening: OpeningFinder | None = None,
) -> SequenceFit:
    """Fit the generic model to every frame of a video and separate the head pose.

    Parameters
    ----------
    model : the generic model
    surfaces : per frame, the range surface (None: no geometry)
    feature_targets : (T, L, 3) the feature points in 3D, NaN where lost
    reason : (T,) uint8 frame reasons so far (0: fine)
    params : the fit's weights
    progress : called with the number of frames just done
    skin : where the input has texture, the skin points of the reference frame's fit
        tracked through the video, and their lines of sight where a frame's surface has no
        point (see `skin_tracking`)
    neutral : the subject's neutral coarse mesh (V, 3) fitted by hand, any rigid frame: the
        reference frame starts from it instead of from the generic model
    shape : the neutral shape model placed on the reference frame when no `neutral` is
        given (default: the synthetic population's, `params.shape_modes` modes)
    reacquire_skin : where the input has texture, finds lower-face skin again whose track
        was lost, around the previous frame's deformation carried to this frame (see
        `skin_reacquire`)
    find_opening : where the input has texture, finds the lips' edges and the mouth's
        corners (see `mouth_opening`), looked for around that same carried deformation

    The reference is the first frame with a surface and `MIN_TRACKED` feature points; a
    later frame with fewer than `params.min_tracked` gets `tracking_lost`, a frame with no
    surface `fit_failed`; both are bridged. Raises ValueError (unusable) if no frame has geometry.
    """
    params = params or RegistrationParams()
    reason = np.asarray(reason, np.uint8).copy()
    n = len(surfaces)
    n_found = np.isfinite(feature_targets).all(axis=2).sum(axis=1)
    surfaced = np.array([s is not None for s in surfaces])
    if not (surfaced & (n_found >= MIN_TRACKED)).any():
        raise ValueError("unusable video: no valid first frame (no frame with geometry)")
    ref = int(np.flatnonzero(surfaced & (n_found >= MIN_TRACKED))[0])
    enough = n_found >= np.where(np.arange(n) > ref, params.min_tracked, MIN_TRACKED)
    has_geometry = surfaced & enough
    reason[(reason == 0) & ~enough] = REASON["tracking_lost"]
    reason[(reason == 0) & ~has_geometry] = REASON["fit_failed"]
    features = np.asarray(model.coarse_features)
    fit = frame_fit(model, params)
    coarse = np.zeros((n, len(model.coarse_vertices), 3))
    dense = np.zeros((n, len(model.dense_vertices), 3))
    coarse[ref], dense[ref] = fit_reference(
        model, fit, surfaces[ref], feature_targets[ref], neutral, shape
    )
    step = progress or (lambda n: None)
    step(1)
    reference = coarse[ref]
    # where the reference's feature vertices sit from the points it followed loosely: the
    # tracked points mark those skin points, the vertices the model's landmarks, in every frame
    # (a point not found at the reference has no offset; dropping it later measured the same)
    offsets = np.nan_to_num(reference[features] - feature_targets[ref])
    detail = dense[ref] - fit.upsample @ coarse[ref] if params.dense_detail else None
    still = least_deforming(model)
    still_skin = dense[ref][still], vertex_normals(dense[ref], model.dense_faces)[still]
    motion = rigid_motions(
        reference[features], feature_targets, surfaces, has_geometry, ref, still_skin
    )
    if skin is None:
        tracked, sights = SkinTracks.none((n, *reference.shape))
    else:
        tracked, sights = skin(reference, ref, motion)
    axes = head_frame(model, reference)[0]
    right, up = axes[:, 0], axes[:, 1]  # the head's axes in the camera frame
    rim = None
    if params.rim_weight > 0:
        rim = LipRim.at_reference(
            surfaces[ref], reference, model.coarse_lip_pairs, up,
            limit_mm=params.rim_offset_limit_mm,
        )  # fmt: skip
        mouth = model.coarse_regions["mouth"]
        hole = HoleExits.at_reference(
            surfaces[ref], reference, mouth, model.coarse_lip_pairs, up, right
        )
    n_v = len(reference)
    borders = None
    if find_opening is not None and params.opening_weight > 0:
        edges = find_opening(ref, reference, up, right)
        if edges is not None:
            borders = LipBorders.at_reference(edges, reference, model)
    columns = LipColumns.of(model)
    skin_first = None
    if borders is not None and params.border_skin_first:
        skin_first = np.isin(np.arange(n_v), borders.vertices)
    # each point's offset moved along with the head (none where its motion is unknown)
    targets = feature_targets + offsets @ np.nan_to_num(motion[:, :3, :3]).transpose(0, 2, 1)
    if params.feature_slip_mm is not None:
        targets[slid_features(targets, tracked[:, features], params.feature_slip_mm)] = np.nan
    if params.jaw_hinge:
        hinge, opening = jaw_openings(model, reference, tracked, targets, motion)
        dense_share = dense_carried_share(model)
    last = ref
    for t in np.flatnonzero(has_geometry):
        if t != ref:  # the reference mesh moved rigidly with the head, then pulled along
            R, tr = motion[t, :3, :3], motion[t, :3, 3]
            prior = reference @ R.T + tr
            moved = motion[t] @ np.linalg.inv(motion[last])  # since the last fitted frame
            guess = coarse[last] @ moved[:3, :3].T + moved[:3, 3]
            if reacquire_skin is not None:
                lower = lost_lower_face(model, tracked[t], guess, prior, params.reacquire)
                found = reacquire_skin(t, reference, ref, guess, lower)
                tracked[t][lower] = found[lower]  # a point found wins over a line of sight
            if params.jaw_hinge:
                prior = hinge.opened(reference, opening[t]) @ R.T + tr
            lips = LipPulls(R @ right)
            if rim is not None:
                lips = replace(
                    lips,
                    rim=rim.targets(surfaces[t], prior, R @ up),
                    exits=partial(hole.planes, surface=surfaces[t], up=R @ up, right=R @ right),
                )
            if find_opening is not None and params.opening_weight > 0:
                edges = find_opening(t, guess, R @ up, R @ right)
                if edges is not None:
                    points, normals = on_vertices(edges, model.coarse_lip_pairs, n_v)
                    if borders is not None:
                        borders.place(edges, R, points, normals)
                    if params.lip_order_mm is not None:  # slipped lip pulls dropped
                        order = partial(out_of_order, columns, edges, R @ up)
                        tracked[t][order(tracked[t], params.lip_order_mm)] = np.nan
                        if params.lip_order_sights:
                            on_sights = nearest_on_sights(sights[t], guess)
                            sights[t][order(on_sights, params.lip_order_mm)] = np.nan
                        slipped = order(points, params.lip_order_mm)
                        points[slipped], normals[slipped] = np.nan, np.nan
                    if lips.rim is not None and params.rim_where_parted:
                        pairs = model.coarse_lip_pairs
                        lips = replace(lips, rim=where_parted(lips.rim, pairs, edges.points))
                    lips = replace(
                        lips,
                        opening=(points, normals),
                        ends=on_corners(edges, model, guess, R @ right),
                        skin_first=skin_first,
                    )
            if detail is None:
                moved_detail = None
            elif params.jaw_hinge and params.dense_jaw:  # the detail, turned open too
                dense_prior = hinge.opened(dense[ref], opening[t], dense_share) @ R.T + tr
                moved_detail = dense_prior - fit.upsample @ prior
            else:
                moved_detail = detail @ R.T
            coarse[t], dense[t] = fit(
                prior, targets[t], surfaces[t], tracked[t], lips, detail=moved_detail,
                skin_sights=sights[t],
            )  # fmt: skip
            last = t
            step(1)
    coarse, dense = bridge(coarse, has_geometry), bridge(dense, has_geometry)
    reason[~has_geometry & (reason == 0)] = REASON["bridged"]
    step(int((~has_geometry).sum()))
    rotation, translation = head_pose(model, coarse, ref)
    for t in np.flatnonzero(has_geometry):  # the reference's pose moved with the head
        rotation[t] = motion[t, :3, :3] @ rotation[ref]
        translation[t] = motion[t, :3, :3] @ translation[ref] + motion[t, :3, 3]
    coarse, dense = smoothed_in_time(
        coarse, dense, still_vertices(model), has_geometry, params.temporal_weight
    )
    return SequenceFit(coarse, dense, rotation, translation, reason, ref)


def slid_features(targets: np.ndarray, skin: np.ndarray, limit_mm: float) -> np.ndarray:
    """(T, L) bool: the feature points `targets` (T, L, 3) farther than `limit_mm` from their
    vertices' skin tracks `skin` (T, L, 3); False where either is missing.

    A feature point's LK window can slide where its skin does not: a chin's went 28 px along
    the jaw's silhouette while the chin stood still (its flow track stayed within 3 mm), and
    the feature point, which wins over the skin, pulled the chin 13 mm sideways. Development
    paper seed 171's S04_happiness: coarse RMS 1.94 -> 1.76 mm, chin 4.50 -> 3.43, brows 1.92
    -> 0.78 (an outer brow's point slid as well)."""
    with np.errstate(invalid="ignore"):  # NaN rows compare False
        return np.linalg.norm(targets - skin, axis=2) > limit_mm


def jaw_openings(
    model: FaceModel,
    reference: np.ndarray,
    tracked: np.ndarray,
    targets: np.ndarray,
    motion: np.ndarray,
) -> tuple[JawHinge, np.ndarray]:
    """The subject's jaw hinge and the jaw's opening (T,) radians in every frame: turns about
    the hinge that take the reference's jaw vertices (V, 3) best onto their skin tracks
    `tracked` (T, V, 3) and the feature vertices' `targets` (T, L, 3) (a feature point wins,
    as in the fit), moved back by the head's `motion` (T, 4, 4) since the reference; the
    hinge placed where they agree best (`JawHinge.fitted`). A frame with too few tracked
    keeps the last one's opening (0 before any)."""
    hinge = JawHinge.at_reference(model, *head_frame(model, reference))
    after = tracked.copy()
    features = np.asarray(model.coarse_features)
    found = np.isfinite(targets).all(axis=2)
    for t in range(len(after)):
        after[t, features[found[t]]] = targets[t, found[t]]
    R, tr = motion[:, :3, :3], motion[:, :3, 3]
    back = np.einsum("tvi,tij->tvj", after[:, hinge.bone] - tr[:, None], R)  # NaN: no motion
    before = reference[hinge.bone]
    hinge = hinge.fitted(before, back)
    opening = np.zeros(len(after))
    last = 0.0
    for t in range(len(after)):
        theta = hinge.angle(before, back[t])
        opening[t] = last = last if theta is None else theta
    return hinge, opening


def rigid_motions(
    points: np.ndarray,
    feature_targets: np.ndarray,
    surfaces: list[Surface | None],
    has_geometry: np.ndarray,
    ref: int,
    still: tuple[np.ndarray, np.ndarray],
) -> np.ndarray:
    """The head's rigid motion (T, 4, 4) of each frame since the reference `ref` (NaN where
    the frame has no geometry, which the fit skips): the `still` skin (dense points and
    normals of the reference, `least_deforming`) matched to the frame's surface, from the
    reference's feature vertices `points` (L, 3) fitted robustly to the frame's (T, L, 3)
    and from the last fitted frame's motion, whichever lies on the surface better
    (`surface_misfit`). The head moves little from one frame to the next, while a smile
    moves half the feature points: their fit put development quick seed 221's
    S01_happiness 5 degrees and 8 mm off at its apex, the match from there settled 13 mm
    off, and the fit of those frames followed (coarse RMS 4.62 mm; 1.13 so)."""
    motion = np.full((len(surfaces), 4, 4), np.nan)
    motion[has_geometry] = np.eye(4)  # the reference is the first frame with geometry
    last = ref
    for t in np.flatnonzero(has_geometry):
        if t != ref:
            starts = (
                robust_rigid_fit(points, feature_targets[t]),
                (motion[last, :3, :3], motion[last, :3, 3]),
            )
            matched = [surface_icp(*still, surfaces[t], R, tr) for R, tr in starts]
            misfit = [surface_misfit(*still, surfaces[t], R, tr) for R, tr in matched]
            motion[t, :3, :3], motion[t, :3, 3] = matched[int(np.argmin(misfit))]
            last = t
    return motion


def still_vertices(model: FaceModel) -> np.ndarray:
    """Coarse vertices of the forehead and the model's rigid points (the eyes' inner corners,
    the orbits, the glabella, the nose's bridge): the skin expressions move least, over which
    neighbouring frames are matched."""
    return np.union1d(model.coarse_regions["forehead"], model.coarse_rigid)


def smoothed_in_time(
    coarse: np.ndarray,
    dense: np.ndarray,
    still: np.ndarray,
    fitted: np.ndarray,
    weight: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The coarse (T, V, 3) and dense (T, Vd, 3) meshes, camera frame, each fitted frame
    between two fitted neighbours blended with theirs: (1 - 2 w) x_t + w (M x_t-1 + M' x_t+1),
    M and M' the rigid motions that take each neighbour's `still` coarse vertices best onto
    this frame's. Each frame is fitted on its own, and at 30 fps its tracking and fitting
    errors change faster than the face does.

    The neighbours are brought over by their own still skin, not by the head poses: each
    frame's pose has an error of its own (in a disgust, whose nose and brows move, up to 4-5
    degrees), and blending the shapes in the head frame carried the neighbours' pose errors
    into every vertex. Development quick seeds 161 and 164, every video: coarse RMS 1.200 ->
    1.173 and 1.336 -> 1.240 mm, mouth p95 3.38 -> 3.32 and 3.30 -> 3.06 (quick 164's
    S02_disgust 2.71 -> 1.44, its forehead 1.74 -> 0.74); a weight of 1/3 instead of 1/4
    measured the same (1.243, 3.06)."""
    inner = np.flatnonzero(fitted[1:-1] & fitted[:-2] & fitted[2:]) + 1
    if weight <= 0 or not len(inner):
        return coarse, dense
    out_coarse, out_dense = coarse.copy(), dense.copy()
    ones = np.ones(len(still))
    for t in inner:
        out_coarse[t] = (1 - 2 * weight) * coarse[t]
        out_dense[t] = (1 - 2 * weight) * dense[t]
        for s in (t - 1, t + 1):
            R, shift = weighted_kabsch(coarse[s, still], coarse[t, still], ones)
            out_coarse[t] += weight * (coarse[s] @ R.T + shift)
            out_dense[t] += weight * (dense[s] @ R.T + shift)
    return out_coarse, out_dense
