"""Registration of one captured video (paper Sec. 3.2): from raw fields to fitted meshes.

Per frame: decode the fields (texture, range points), smooth the range points into a surface
(RBF), track the 22 feature points in the texture from the first frame's annotation (a lost
point is looked for again where the head's rigid motion in 3D puts it). On the first frame
with geometry the subject's neutral fitted by hand (`annotations`) or agreed by its videos
(`consensus`), else the most probable face of a neutral shape model (`shape_model`), is
placed on the tracked points lifted onto the range surface and on that surface, and laid
onto it as similarly as possible to itself (`asap`), following the annotated points only
loosely; every later frame fits that reference mesh, moved with the head, the same way: the
feature points (each kept at its offset from the reference's vertex) and the skin points
tracked in the texture between them (`skin_tracking`; mouth skin the tracker lost or let
slide, followed by optical flow, `skin_flow`) pull it, the lip vertices are pulled to the
edges of the range data's hole at the mouth (`lip_rim`; mouth skin found inside the hole is
drawn out of it) and drawn onto the edges of the mouth's dark opening in the texture
(`mouth_opening`), both free along the lip line, and every vertex facing the camera is drawn
onto the surface's tangent planes; where that fit moved far from the
moved reference, the frame is fitted again, similar to its first fit there. The dense mesh
follows through the fixed correspondence and is refined on the range data; the rigid head
pose is separated from the local deformation, and each frame's local shape is blended with
its neighbours' (temporally consistent). Frames without geometry are flagged, bridged.

The paper warps the mesh's 2D projection by the 22 points and recovers depth; a 2D warp does
not follow the mesh's topology (it closes the parted lips, drags the jaw), so the pull is done
in 3D over the mesh instead, and keeping each vertex's neighbourhood similar to the model's
puts the vertices between the points where the model's proportions along the skin put them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cached_property, partial
from itertools import islice
from typing import Any, Protocol

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import SuperLU, splu

from gem3d.dataset.errors import GemFileError
from gem3d.dataset.reader import GemFile
from gem3d.dataset.schema import current_schema
from gem3d.tools.capture.captures_file import decode_video, session_rig
from gem3d.tools.capture.decode import DecodedFrame
from gem3d.tools.capture.rig import PinholeIntrinsics
from gem3d.tools.face.pose import rigid_align, robust_rigid_fit
from gem3d.tools.face.topology import FaceModel, generic_model

from .annotations import Annotations, first_frame_annotation
from .asap import AsapFit, AsapParams, SurfaceTargets
from .lip_rim import HoleExits, LipRim
from .mouth_opening import LipEdges, opening_edges
from .range_surface import fit_range_surface
from .registered import RegisteredVideo
from .rigid_prediction import rigid_predictor
from .shape_model import ShapeModel, population_shape_model
from .skin_flow import FlowParams, flow_tracks
from .skin_reacquire import ReacquireParams, local_affines, reacquire
from .skin_tracking import SkinTrackingParams, facing_camera, track_skin
from .surface_icp import surface_icp
from .tracking import (
    TrackerParams,
    contrast_gain,
    frame_texture,
    from_tracking,
    to_tracking,
    track_points,
    tracking_image,
)

REASON = {name: code for code, name in enumerate(current_schema().enums["frame_reason"])}
MIN_TRACKED = 10  # feature points a frame needs to be fitted; with fewer it is bridged
REFERENCE_SEARCH = 10  # first frames `register_reference` looks for the reference in


class SkinReacquirer(Protocol):
    """Skin of the reference frame's coarse fit `reference` (V, 3), frame `ref`, looked for
    again in frame `t` around `guess` (V, 3), for the vertices `candidates`: (V, 3)
    camera-frame targets, NaN where none."""

    def __call__(
        self, t: int, reference: np.ndarray, ref: int, guess: np.ndarray, candidates: np.ndarray
    ) -> np.ndarray: ...


class SkinTracker(Protocol):
    """Skin points of the reference frame's coarse fit (V, 3) at frame `ref`, tracked
    through the video: (T, V, 3) camera-frame targets, NaN where none."""

    def __call__(self, reference: np.ndarray, ref: int) -> np.ndarray: ...


class OpeningFinder(Protocol):
    """The lips' edges and the mouth's corners in frame `t`'s texture (`mouth_opening`),
    looked for on the lines along `up` through the lip pairs of the mesh placed there,
    `vertices` (V, 3); `along` is the lip line's direction. None where the frame has no
    texture."""

    def __call__(
        self, t: int, vertices: np.ndarray, up: np.ndarray, along: np.ndarray
    ) -> LipEdges | None: ...


class Surface(Protocol):
    """A frame's measured surface, as the fit queries it."""

    #: whether `project_onto` matches a point along its camera ray (from the origin), so only
    #: points whose surface faces the camera can be matched (else by closest point)
    along_rays: bool

    def project_onto(self, points: np.ndarray) -> np.ndarray:
        """The surface point (m, 3) matched to each point (m, 3); NaN rows where none."""
        ...


@dataclass(frozen=True)
class RegistrationParams:
    """Weights of the per-frame fit (all in one place; a mesh edge and a vertex drawn onto
    the surface weigh 1)."""

    feature_weight: float = 20.0  # tracked feature points
    reference_feature_weight: float = 1.0  # the annotated first-frame points on a face's shape
    skin_weight: float = 4.0  # skin points tracked in the texture (or by flow, at the mouth)
    rim_weight: float = 10.0  # lips pulled to the mouth hole's edges (0: off, no exits either)
    opening_weight: float = 10.0  # lips' edges and corners seen in the texture (0: off)
    opening_agreement_mm: float = 4.0  # other lip pulls farther across the opening: dropped
    lk_slip_mm: float = 8.0  # an LK mouth track this far from the flow's slid: the flow's kept
    frame: AsapParams = AsapParams(iterations=3)  # each frame, from the moved reference
    reference: AsapParams = AsapParams(iterations=15)  # laying the generic model on the first
    shape_modes: int = 30  # modes of the neutral shape model placed first (0: generic model)
    shape_noise_mm: float = 1.0  # its fit's tolerance at a point or a tangent plane
    min_facing: float = 0.3  # cosine between a vertex normal and its ray, to be drawn along it
    dense_smoothness: float = 2.0  # weight of the Laplacian of the dense refinement
    dense_prior: float = 0.2  # pull of the dense refinement toward the upsampled coarse fit
    refit_mm: tuple[float, float] | None = (2.0, 6.0)  # fitted again where it moved this far
    temporal_weight: float = 0.25  # each neighbour frame's share in a frame's local shape
    reacquire: ReacquireParams = ReacquireParams()  # lost lower-face skin looked for again
    flow: FlowParams | None = FlowParams()  # mouth skin LK lost, followed by optical flow


def umeyama(source: np.ndarray, target: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Similarity (scale, R, t) minimising |s R source + t - target|^2, points (n, 3)."""
    ms, mt = source.mean(axis=0), target.mean(axis=0)
    a, b = source - ms, target - mt
    U, S, Vt = np.linalg.svd(b.T @ a / len(a))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    s = float(np.trace(np.diag(S) @ D) / (a**2).sum(axis=1).mean())
    return s, R, mt - s * R @ ms


def mesh_laplacian(n: int, faces: np.ndarray) -> sp.csr_matrix:
    """Uniform graph Laplacian (n, n) of a quad mesh's edges."""
    edges = np.concatenate([faces[:, [k, (k + 1) % 4]] for k in range(4)])
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    A = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    A = (A + A.T).tocsr()
    degree = np.asarray(A.sum(axis=1)).ravel()
    return (sp.diags(degree) - A).tocsr()


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit vertex normals (n, 3) of a quad mesh: the sum of its quads' diagonal crosses."""
    q = vertices[faces]
    face_normals = np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 1])
    n = np.zeros_like(vertices)
    for k in range(4):
        np.add.at(n, faces[:, k], face_normals)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def normal_foot(surface: Surface, vertices: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Surface points matched to vertices (n, 3) along their normals, not their camera rays:
    a vertex drawn along its ray slides sideways on slanted skin, differently as the head
    turns. One step: the ray foot's tangent plane (the vertex normal's) is met, then
    the surface point on that point's ray is taken."""
    foot = surface.project_onto(vertices)
    step = ((vertices - foot) * normals).sum(axis=1, keepdims=True) * normals
    return surface.project_onto(np.where(np.isfinite(foot), vertices - step, vertices))


def rays(intrinsics: PinholeIntrinsics, pixels: np.ndarray) -> np.ndarray:
    """Ray directions (n, 3) with z = 1 through field pixels (n, 2)."""
    uv = intrinsics.undistort_points(pixels)
    return np.column_stack([uv, np.ones(len(uv))])


def turned_away(vertices: np.ndarray, normals: np.ndarray, min_facing: float) -> np.ndarray:
    """Vertices (n,) whose normal faces the camera (at the origin) at a cosine below
    `min_facing`: a surface matched along camera rays meets them elsewhere, if at all."""
    sight = vertices / np.linalg.norm(vertices, axis=1, keepdims=True)
    return (normals * sight).sum(axis=1) > -min_facing


def tangent_planes(surface: Surface, faces: np.ndarray, min_facing: float) -> SurfaceTargets:
    """The surface's tangent planes a mesh's vertices are drawn onto: through each vertex's
    matched surface point, normal to the mesh there (to first order the same plane as at the
    foot along the normal); for a surface matched along camera rays only where the vertex
    faces the camera (the underside of the chin would meet the front of the face)."""

    def planes(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        normals = vertex_normals(vertices, faces)
        foot = surface.project_onto(vertices)
        if surface.along_rays:
            foot[turned_away(vertices, normals, min_facing)] = np.nan
        return foot, normals

    return planes


def place_model(
    model: FaceModel,
    targets: np.ndarray,
    neutral: np.ndarray | None = None,
    shape: ShapeModel | None = None,
    planes: SurfaceTargets | None = None,
    noise_mm: float = 1.0,
) -> np.ndarray:
    """The subject's coarse mesh (V, 3) placed on one frame's 3D feature points (L, 3), NaN
    rows where unknown (the paper fits the first frame by hand): its hand-fitted neutral
    (V, 3) rigidly when annotated, else the most probable face of the `shape` model on the
    points and the surface's tangent `planes`, else the generic model by a similarity."""
    ok = np.isfinite(targets).all(axis=1)
    if ok.sum() < 6:
        raise ValueError("no valid first frame: too few feature points on the range data")
    features = np.asarray(model.coarse_features)
    if neutral is not None:
        R, t = robust_rigid_fit(neutral[features], targets)
        return neutral @ R.T + t
    if shape is not None:
        return shape.fit(features, targets, planes, noise_mm)
    generic = model.coarse_vertices.astype(np.float64)
    s, R, t = umeyama(generic[features][ok], targets[ok])
    return s * generic @ R.T + t


@dataclass(frozen=True)
class LipPulls:
    """A frame's pulls on the lips, each free along the lip line (`along`, (3,)): an edge
    shows where a lip is up and down, not where along the lip line a vertex sits (a smile
    widens the mouth; pinned along it, the lips would hold the neutral's width).
    `rim` (V, 3): points on the edges of the range data's hole (`lip_rim`); `opening`: points
    (V, 3) and normals (V, 3) of the planes through the lips' edges in the texture, inner
    and outer (`mouth_opening`); `ends`: points (V, 3) and unit directions (V, 3) of the
    lines of sight through the opening's ends, for the mouth's corners; NaN rows where none.
    `exits` adds to the surface's tangent planes those drawing mouth skin out of the hole."""

    along: np.ndarray
    rim: np.ndarray | None = None
    opening: tuple[np.ndarray, np.ndarray] | None = None
    ends: tuple[np.ndarray, np.ndarray] | None = None
    exits: Callable[[SurfaceTargets], SurfaceTargets] | None = None


def pull_lips(
    handles: np.ndarray, weights: np.ndarray, lips: LipPulls, params: RegistrationParams
) -> None:
    """Add the lips' pulls to the fit's `handles` (V, 3) and their weight matrices (V, 3, 3),
    in place. Where the opening is seen, a vertex's other pull (a hole's edge, a skin track)
    farther than `opening_agreement_mm` across it is dropped (skin above the lip turned from
    the projector merges with the lip's hole, whose edge is then far above the lip's); where
    both agree the two pulls are summed. A mouth corner is drawn onto the line of sight
    through its end of the opening (where its feature point is tracked, that point wins)."""
    u = lips.along / np.linalg.norm(lips.along)
    if lips.rim is not None:
        on_rim = np.isfinite(lips.rim).all(axis=1)
        handles[on_rim] = lips.rim[on_rim]
        weights[on_rim] = params.rim_weight * (np.eye(3) - np.outer(u, u))
    if lips.ends is not None:
        points, directions = lips.ends
        seen = np.isfinite(points).all(axis=1)
        across = np.eye(3) - directions[seen, :, None] * directions[seen, None, :]
        handles[seen], weights[seen] = points[seen], params.opening_weight * across
    if lips.opening is None:
        return
    points, normals = lips.opening
    seen = np.isfinite(points).all(axis=1)
    W = params.opening_weight * normals[seen, :, None] * normals[seen, None, :]
    across = np.abs(((handles[seen] - points[seen]) * normals[seen]).sum(axis=1))
    both = across <= params.opening_agreement_mm  # False where the vertex has no pull (NaN)
    total = W + np.where(both[:, None, None], weights[seen], 0.0)
    pulled = W @ points[seen, :, None] + np.where(
        both[:, None, None], weights[seen] @ np.nan_to_num(handles[seen])[:, :, None], 0.0
    )
    handles[seen] = (np.linalg.pinv(total) @ pulled)[:, :, 0]  # the summed pulls' minimum
    weights[seen] = total


@dataclass
class _FrameFit:
    """One frame's fit: a prior mesh (the reference moved with the head) is fitted as
    similarly as possible to itself, the tracked feature points and skin points lifted onto
    the range surface as handles, every vertex that faces the camera drawn onto the
    surface's tangent planes (`asap`); the dense mesh follows and is refined likewise."""

    asap: AsapFit
    Ld: sp.csr_matrix
    upsample: sp.csr_matrix
    params: RegistrationParams
    features: np.ndarray  # (L,) coarse feature vertices
    coarse_faces: np.ndarray
    dense_faces: np.ndarray

    def __call__(
        self,
        prior: np.ndarray,
        feature_targets: np.ndarray,
        surface: Surface,
        skin_targets: np.ndarray | None = None,
        lips: LipPulls | None = None,
        feature_weight: float | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The coarse and dense fit of one frame; `skin_targets` (n, 3), NaN rows where
        none, are vertices' skin points tracked in the texture, `lips` the pulls on the lip
        vertices; `feature_weight` None: `params.feature_weight`."""
        coarse = self.coarse(
            prior, feature_targets, surface, skin_targets, self.params.frame, lips, feature_weight
        )
        return coarse, self.dense(coarse, surface)

    def dense(self, coarse: np.ndarray, surface: Surface) -> np.ndarray:
        """The dense mesh (Vd, 3): the coarse fit upsampled, its vertices drawn onto the
        surface along their normals; for a surface matched along camera rays only those that
        face the camera, as in the coarse fit (a vertex at a grazing angle would meet the
        surface anywhere along its ray)."""
        D0 = self.upsample @ coarse
        normals = vertex_normals(D0, self.dense_faces)
        onto = normal_foot(surface, D0, normals)
        if surface.along_rays:
            onto[turned_away(D0, normals, self.params.min_facing)] = np.nan
        return D0 + self._dense_solver.solve(np.nan_to_num(onto - D0))

    def coarse(
        self,
        prior: np.ndarray,
        feature_targets: np.ndarray,
        surface: Surface,
        skin_targets: np.ndarray | None,
        asap: AsapParams,
        lips: LipPulls | None = None,
        feature_weight: float | None = None,
    ) -> np.ndarray:
        """The coarse mesh (V, 3) fitted from `prior`, as similar to it as possible; where
        that fit moved far from `prior` (`params.refit_mm`), fitted again from it."""
        p = self.params
        handles = np.full(prior.shape, np.nan) if skin_targets is None else skin_targets.copy()
        weights = np.tile(p.skin_weight * np.eye(3), (len(prior), 1, 1))
        if lips is not None:
            pull_lips(handles, weights, lips, p)
        found = np.isfinite(feature_targets).all(axis=1)  # a lost one keeps the lips' pull
        handles[self.features[found]] = feature_targets[found]
        weights[self.features[found]] = (
            p.feature_weight if feature_weight is None else feature_weight
        ) * np.eye(3)
        planes = tangent_planes(surface, self.coarse_faces, p.min_facing)
        if lips is not None and lips.exits is not None:
            planes = lips.exits(planes)
        fitted = self.asap(prior, handles, weights, planes, asap)
        if p.refit_mm is None:
            return fitted
        rest = released_rest(prior, fitted, *p.refit_mm)
        return fitted if rest is prior else self.asap(rest, handles, weights, planes, asap)

    @cached_property
    def _dense_solver(self) -> SuperLU:
        """The dense refinement's system, factorised once: every dense vertex is drawn
        toward its surface point, or where it has none toward the upsampled coarse fit
        (min |x - onto|^2 + smooth |L (x - D0)|^2 + prior |x - D0|^2)."""
        p = self.params
        n = self.Ld.shape[0]
        A = sp.identity(n) * (1.0 + p.dense_prior) + p.dense_smoothness * (self.Ld.T @ self.Ld)
        return splu(A.tocsc())


def released_rest(
    prior: np.ndarray, fitted: np.ndarray, start_mm: float, full_mm: float
) -> np.ndarray:
    """The shape (V, 3) a frame is fitted again to stay similar to: `prior` where the first
    fit `fitted` stayed within `start_mm` of it, the first fit where it moved `full_mm` or
    more, blended smoothly between; `prior` itself where nothing moved that far.

    The fit is kept similar to the neutral reference, which holds a large deformation (an
    open jaw, a wide smile) back: the stretch is what the neutral's similarity penalises.
    Where the first fit already moved far, the data are taken to show it, and the second
    fit keeps only the first one's shape."""
    moved = fitted - prior
    u = np.clip((np.linalg.norm(moved, axis=1) - start_mm) / (full_mm - start_mm), 0.0, 1.0)
    if not u.any():
        return prior
    return prior + (u * u * (3.0 - 2.0 * u))[:, None] * moved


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


def derived_intensity(local: np.ndarray, reference: np.ndarray) -> tuple[np.ndarray, int]:
    """Intensity (T,) from the local deformation's magnitude (neutral 0, apex 1) and the apex.

    Each frame's points (T, n, 3) are first rigidly aligned to the reference (n, 3): what is
    left of the pose's error is not expression. The magnitude is the 90th percentile of the
    points' displacements, not their RMS: an expression moves part of the face, and the mean
    over all of it dilutes it with the fit's noise.
    """
    aligned = np.stack([rigid_align(x, reference) for x in local])
    magnitude = np.percentile(np.linalg.norm(aligned - reference, axis=2), 90, axis=1)
    smooth = np.convolve(np.pad(magnitude, 2, mode="edge"), np.ones(5) / 5, mode="valid")
    low, high = np.percentile(smooth, 5), smooth.max()
    intensity = np.clip((smooth - low) / max(high - low, 1e-6), 0, 1)
    return intensity.astype(np.float32), int(np.argmax(smooth))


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


def frame_fit(model: FaceModel, params: RegistrationParams | None = None) -> _FrameFit:
    """One frame's fit of the generic model's coarse and dense meshes, with `params`."""
    return _FrameFit(
        AsapFit(model.coarse_faces, len(model.coarse_vertices)),
        mesh_laplacian(len(model.dense_vertices), model.dense_faces),
        model.upsample_matrix(),
        params or RegistrationParams(),
        np.asarray(model.coarse_features),
        model.coarse_faces,
        model.dense_faces,
    )


def fit_reference(
    model: FaceModel,
    fit: _FrameFit,
    surface: Surface,
    feature_targets: np.ndarray,
    neutral: np.ndarray | None = None,
    shape: ShapeModel | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The coarse and dense fit of a video's reference frame (its first with geometry): the
    subject's neutral (else the shape model's most probable face, else the generic model)
    placed on the frame's 3D feature points (L, 3), laid onto its surface (each vertex's
    neighbourhood kept similar), then fitted as every frame. `shape` None: the synthetic
    population's (`params.shape_modes` modes, none if 0)."""
    params = fit.params
    if shape is None and params.shape_modes > 0:
        shape = population_shape_model(params.shape_modes)
    planes = tangent_planes(surface, model.coarse_faces, params.min_facing)
    placed = place_model(model, feature_targets, neutral, shape, planes, params.shape_noise_mm)
    generic = neutral is None and shape is None
    # a face's own shape: laid as a frame, its points followed loosely (a hand annotation)
    lay_on = params.reference if generic else params.frame
    weight = params.feature_weight if generic else params.reference_feature_weight
    laid = fit.coarse(placed, feature_targets, surface, None, lay_on, feature_weight=weight)
    return fit(laid, feature_targets, surface, feature_weight=weight)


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
        tracked through the video (see `skin_tracking`)
    neutral : the subject's neutral coarse mesh (V, 3) fitted by hand, any rigid frame: the
        reference frame starts from it instead of from the generic model
    shape : the neutral shape model placed on the reference frame when no `neutral` is
        given (default: the synthetic population's, `params.shape_modes` modes)
    reacquire_skin : where the input has texture, finds lower-face skin again whose track
        was lost, around the previous frame's deformation carried to this frame (see
        `skin_reacquire`)
    find_opening : where the input has texture, finds the lips' edges and the mouth's
        corners (see `mouth_opening`), looked for around that same carried deformation

    Frames with too few feature points get `tracking_lost`, frames with no surface
    `fit_failed`; both are bridged. Raises ValueError (unusable) if no frame has geometry.
    """
    params = params or RegistrationParams()
    reason = np.asarray(reason, np.uint8).copy()
    n = len(surfaces)
    n_found = np.isfinite(feature_targets).all(axis=2).sum(axis=1)
    has_geometry = np.array([s is not None for s in surfaces]) & (n_found >= MIN_TRACKED)
    reason[(reason == 0) & (n_found < MIN_TRACKED)] = REASON["tracking_lost"]
    reason[(reason == 0) & ~has_geometry] = REASON["fit_failed"]
    if not has_geometry.any():
        raise ValueError("unusable video: no valid first frame (no frame with geometry)")

    ref = int(np.flatnonzero(has_geometry)[0])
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
    still = _least_deforming(model)
    still_points = dense[ref][still]
    still_normals = vertex_normals(dense[ref], model.dense_faces)[still]
    tracked = skin(reference, ref) if skin is not None else np.full((n, *reference.shape), np.nan)
    axes = head_pose(model, reference[None])[0][0]
    right, up = axes[:, 0], axes[:, 1]  # the head's axes in the camera frame
    rim = None
    if params.rim_weight > 0:
        rim = LipRim.at_reference(surfaces[ref], reference, model.coarse_lip_pairs, up)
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
    motion = np.tile(np.eye(4), (n, 1, 1))  # rigid motion of each frame since the reference
    last = ref
    for t in np.flatnonzero(has_geometry):
        if t != ref:  # the reference mesh moved rigidly with the head, then pulled along
            R, tr = robust_rigid_fit(reference[features], feature_targets[t])
            R, tr = surface_icp(still_points, still_normals, surfaces[t], R, tr)
            motion[t, :3, :3], motion[t, :3, 3] = R, tr
            prior = reference @ R.T + tr
            moved = motion[t] @ np.linalg.inv(motion[last])  # since the last fitted frame
            guess = coarse[last] @ moved[:3, :3].T + moved[:3, 3]
            if reacquire_skin is not None:
                lower = lost_lower_face(model, tracked[t], guess, prior, params.reacquire)
                found = reacquire_skin(t, reference, ref, guess, lower)
                tracked[t][lower] = found[lower]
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
                    lips = replace(
                        lips,
                        opening=(points, normals),
                        ends=on_corners(edges, model, guess, R @ right),
                    )
            targets = feature_targets[t] + offsets @ R.T  # each point's offset moved along
            coarse[t], dense[t] = fit(prior, targets, surfaces[t], tracked[t], lips)
            last = t
            step(1)
    coarse, dense = bridge(coarse, has_geometry), bridge(dense, has_geometry)
    reason[~has_geometry & (reason == 0)] = REASON["bridged"]
    step(int((~has_geometry).sum()))
    rotation, translation = head_pose(model, coarse)
    for t in np.flatnonzero(has_geometry):  # the reference's pose moved with the head
        rotation[t] = motion[t, :3, :3] @ rotation[ref]
        translation[t] = motion[t, :3, :3] @ translation[ref] + motion[t, :3, 3]
    w = params.temporal_weight
    coarse = smoothed_in_time(coarse, rotation, translation, has_geometry, w)
    dense = smoothed_in_time(dense, rotation, translation, has_geometry, w)
    return SequenceFit(coarse, dense, rotation, translation, reason, ref)


def smoothed_in_time(
    meshes: np.ndarray,
    rotation: np.ndarray,
    translation: np.ndarray,
    fitted: np.ndarray,
    weight: float,
) -> np.ndarray:
    """Meshes (T, V, 3), camera frame, whose local shape (head pose removed) at every
    fitted frame between two fitted neighbours is blended with theirs: (1 - 2 w) x_t +
    w (x_t-1 + x_t+1); the head pose is kept. Each frame is fitted on its own, and at 30
    fps its tracking and fitting errors change faster than the face does."""
    inner = np.flatnonzero(fitted[1:-1] & fitted[:-2] & fitted[2:]) + 1
    if weight <= 0 or not len(inner):
        return meshes
    local = np.einsum("tji,tvj->tvi", rotation, meshes - translation[:, None])
    blended = (1 - 2 * weight) * local[inner] + weight * (local[inner - 1] + local[inner + 1])
    out = meshes.copy()
    out[inner] = np.einsum("tij,tvj->tvi", rotation[inner], blended) + translation[inner, None]
    return out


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
    """Mouth, jaw and chin vertices (not feature points) with no skin track in `tracked`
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


def texture_skin_reacquirer(
    model: FaceModel,
    surfaces: list[Surface | None],
    intrinsics: PinholeIntrinsics,
    textures: list[np.ndarray | None],
    params: ReacquireParams,
) -> SkinReacquirer:
    """The skin re-acquirer of a video with texture images seen by `intrinsics`."""
    tracker = TrackerParams()
    edges = mesh_laplacian(len(model.coarse_vertices), model.coarse_faces)
    rings = [np.setdiff1d(edges[i].indices, [i]) for i in range(edges.shape[0])]
    images: dict[int, np.ndarray] = {}
    gains: dict[int, float] = {}

    def image(t: int, ref: int) -> np.ndarray:  # LK's image of frame t, in the reference's gain
        if ref not in gains:
            gains[ref] = contrast_gain(textures[ref])
        if t not in images:
            images[t] = tracking_image(textures[t], gains[ref], tracker)
        return images[t]

    def again(
        t: int, reference: np.ndarray, ref: int, guess: np.ndarray, candidates: np.ndarray
    ) -> np.ndarray:
        out = np.full(reference.shape, np.nan)
        if not len(candidates) or textures[t] is None:
            return out
        at_ref = to_tracking(intrinsics.project(reference), tracker).astype(np.float64)
        at_guess = to_tracking(intrinsics.project(guess), tracker).astype(np.float64)
        affines = local_affines(at_ref, at_guess, candidates, [rings[v] for v in candidates])
        found = reacquire(
            image(ref, ref), image(t, ref), at_ref[candidates], at_guess[candidates], affines,
            params,
        )  # fmt: skip
        ok = np.isfinite(found).all(axis=1)
        lifted = surfaces[t].point_at(from_tracking(found[ok], tracker).astype(np.float64))
        out[candidates[ok]] = lifted
        return out

    return again


def texture_opening_finder(
    model: FaceModel, intrinsics: PinholeIntrinsics, textures: list[np.ndarray | None]
) -> OpeningFinder:
    """The mouth-opening finder of a video with texture images seen by `intrinsics`."""
    pairs = np.asarray(model.coarse_lip_pairs)

    def find(t: int, vertices: np.ndarray, up: np.ndarray, along: np.ndarray) -> LipEdges | None:
        if textures[t] is None:
            return None
        return opening_edges(textures[t], intrinsics, vertices, pairs, up, along)

    return find


def _least_deforming(model: FaceModel, step: int = 3) -> np.ndarray:
    """Dense vertices of the forehead and nose (every `step`-th): the skin expressions move
    least, matched to the measured surface for the head's rigid motion."""
    region = np.concatenate([model.dense_regions["forehead"], model.dense_regions["nose"]])
    return np.sort(region)[::step]


def texture_skin_tracker(
    model: FaceModel,
    surfaces: list[Surface | None],
    intrinsics: PinholeIntrinsics,
    track: Callable[[int, np.ndarray], np.ndarray],
    flow: Callable[[int, np.ndarray], np.ndarray] | None = None,
    slip_mm: float = np.inf,
) -> SkinTracker:
    """The skin tracker of a video with texture images seen by `intrinsics`: `track(ref, p)`
    follows pixels (m, 2) of frame `ref` through the later images (T - ref, m, 2), NaN where
    lost; where it lost mouth skin, or its track lies more than `slip_mm` from the flow's
    (LK's window slid on stretching skin: 12 mm at a laugh's apex where the flow's was within
    1), `flow(ref, p)` (the same, by dense optical flow) takes its place.

    The flow's tracks skip the check against their neighbours' motion: a flow field is smooth
    by construction, and where a laugh stretches the lips neighbours rightly differ by more
    than that check allows (it dropped 18 of the 28 flowed mouth tracks at the apex)."""
    n = len(model.coarse_vertices)
    laplacian = mesh_laplacian(n, model.coarse_faces)
    is_feature = np.isin(np.arange(n), model.coarse_features)
    not_mouth = is_feature | ~np.isin(np.arange(n), model.coarse_regions["mouth"])
    smooth = SkinTrackingParams(neighbour_px=np.inf)

    def skin(reference: np.ndarray, ref: int) -> np.ndarray:
        normals = vertex_normals(reference, model.coarse_faces)
        tracked = track_skin(
            lambda p: track(ref, p), surfaces, intrinsics, reference, normals, ref, laplacian,
            is_feature,
        )  # fmt: skip
        if flow is None:
            return tracked
        flowed = track_skin(
            lambda p: flow(ref, p), surfaces, intrinsics, reference, normals, ref, laplacian,
            not_mouth, smooth,
        )  # fmt: skip
        with np.errstate(invalid="ignore"):
            slid = np.linalg.norm(tracked - flowed, axis=2) > slip_mm
        lost = ~np.isfinite(tracked).all(axis=2) | slid
        tracked[lost] = flowed[lost]
        return tracked

    return skin


def head_pose(model: FaceModel, coarse: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame rigid pose (T, 3, 3), (T, 3) of the generic model's rigid vertices onto the
    fitted coarse meshes (T, V, 3): robust weighted Kabsch, head -> camera."""
    rigid = np.asarray(model.coarse_rigid)
    generic_rigid = model.coarse_vertices[rigid].astype(np.float64)
    rotation = np.zeros((len(coarse), 3, 3))
    translation = np.zeros((len(coarse), 3))
    for t in range(len(coarse)):
        rotation[t], translation[t] = robust_rigid_fit(generic_rigid, coarse[t][rigid])
    return rotation, translation


def video_labels(video, local: np.ndarray, reference: int) -> tuple[np.ndarray, int, str]:
    """The video's intensity (T,), apex frame and label source: annotated where the input
    carries per-frame intensity, else derived from the local deformation (T, V, 3) of the
    feature points: they are tracked and re-acquired on their own, while the skin between
    them drifts over a long video and would read as a slowly growing expression."""
    if video is not None and "labels/intensity" in video:
        intensity = video["labels/intensity"][()].astype(np.float32)
        apex = int(video["labels"].attrs.get("apex_frame", np.argmax(intensity)))
        return intensity, apex, "annotated"
    features = local[:, generic_model().coarse_features]
    intensity, apex = derived_intensity(features, features[reference])
    return intensity, apex, "derived"


def frame_messages(reason: np.ndarray) -> list[str]:
    """One line per flagged frame, for the build's summary."""
    names = current_schema().enums["frame_reason"]
    return [f"frame {t}: {names[c]}" for t, c in enumerate(reason) if c]


def _flowed(
    textures: list[np.ndarray | None], params: FlowParams, ref: int, pixels: np.ndarray
) -> np.ndarray:
    """Pixels (m, 2) of frame `ref` carried by optical flow through frames ref.."""
    return flow_tracks(textures[ref:], pixels, params)


def range_surface(frame: DecodedFrame, intrinsics: PinholeIntrinsics) -> Surface | None:
    """A decoded frame's range points smoothed into a surface (None: no geometry)."""
    if not frame.ok:
        return None
    try:
        return fit_range_surface(frame.points, frame.pixels, intrinsics, boundary=frame.boundary)
    except ValueError:
        return None


def _starting_points(
    f: GemFile,
    video_id: str,
    params: RegistrationParams | None,
    annotations: Annotations | None,
    model: FaceModel,
) -> tuple[np.ndarray, tuple[np.ndarray | None, str], ShapeModel | None]:
    """What a video's fit starts from: its first frame's feature points (L, 2), the subject's
    neutral with its `neutral_source`, and the neutral shape model (None: the default)."""
    annotations = annotations or Annotations()
    annotation = annotations.feature_points.get(video_id)
    if annotation is None:
        annotation = first_frame_annotation(f, video_id, model)
    neutral = annotations.neutral_of(str(f.video(video_id).attrs.get("subject", "")))
    shape = annotations.shape_model((params or RegistrationParams()).shape_modes)
    return annotation, neutral, shape


def register_reference(
    f: GemFile,
    video_id: str,
    params: RegistrationParams | None = None,
    annotations: Annotations | None = None,
) -> np.ndarray | None:
    """The coarse fit (V, 3), camera frame, of a captured video's reference frame alone, as
    `register_video` fits it (the same inputs give the same mesh); None when the video has
    no usable first frame or no reference among its first `REFERENCE_SEARCH` frames. Only
    those frames are decoded: a subject's videos agree on its neutral from these fits
    (`consensus`) before any is registered."""
    model = generic_model()
    video = f.video(video_id)
    intrinsics = session_rig(f, video.attrs.get("session", "")).camera_field(0)
    annotation, (neutral, _), shape = _starting_points(f, video_id, params, annotations, model)
    textures: list[np.ndarray | None] = []
    surfaces: list[Surface | None] = []
    for x in islice(decode_video(f, video_id), REFERENCE_SEARCH):
        textures.append(frame_texture(x))
        surfaces.append(range_surface(x, intrinsics))
        if textures[0] is None:
            return None
        if surfaces[-1] is None:
            continue
        tracked = track_points(textures, annotation, predict=rigid_predictor(surfaces, intrinsics))
        lifted = surfaces[-1].point_at(tracked[0][-1])
        mesh = reference_alone(model, params, surfaces[-1], lifted, neutral, shape)
        if mesh is not None:
            return mesh
    return None


def register_video(
    f: GemFile,
    video_id: str,
    params: RegistrationParams | None = None,
    progress: Callable[[int], None] | None = None,
    annotations: Annotations | None = None,
    track_features: FeatureTracker | None = None,
) -> RegisteredVideo:
    """Register one video of an open captures file; raises GemFileError if it is unusable.
    `progress` is called with the number of frames just fitted; `annotations` may give the
    first frame's feature points (instead of the captures' annotation group), the subject's
    neutral mesh fitted by hand, and a population to learn the neutral shape model from;
    `track_features` replaces the feature tracker (default: Lucas-Kanade through the texture
    images, predicted from the range surfaces), e.g. to measure how much of the fit's error
    is the tracker's."""
    params = params or RegistrationParams()
    model = generic_model()
    video = f.video(video_id)
    intrinsics = session_rig(f, video.attrs.get("session", "")).camera_field(0)
    annotation, (neutral, neutral_source), shape = _starting_points(
        f, video_id, params, annotations, model
    )
    frames = list(decode_video(f, video_id))
    textures = [frame_texture(x) for x in frames]
    if textures[0] is None:
        raise GemFileError(f.path, "unusable video: no valid first frame", f"/videos/{video_id}")
    surfaces = [range_surface(x, intrinsics) for x in frames]
    if track_features is None:
        predict = rigid_predictor(surfaces, intrinsics)
        tracked = track_points(textures, annotation, predict=predict)[0]
    else:
        tracked = track_features(textures, annotation)
    lifted = np.stack(
        [
            s.point_at(p) if s is not None else np.full((len(p), 3), np.nan)
            for s, p in zip(surfaces, tracked, strict=True)
        ]
    )
    reason = np.array([x.reason_code for x in frames], np.uint8)
    flow = None if params.flow is None else partial(_flowed, textures, params.flow)
    skin = texture_skin_tracker(
        model, surfaces, intrinsics, lambda ref, p: track_points(textures[ref:], p)[0], flow,
        params.lk_slip_mm,
    )  # fmt: skip
    again = texture_skin_reacquirer(model, surfaces, intrinsics, textures, params.reacquire)
    opening = texture_opening_finder(model, intrinsics, textures)
    try:
        seq = fit_sequence(
            model, surfaces, lifted, reason, params, progress, skin, neutral, shape, again,
            opening,
        )  # fmt: skip
    except ValueError as exc:
        raise GemFileError(f.path, str(exc), f"/videos/{video_id}") from None
    truth = None
    if "ground_truth" in video:  # copied along for evaluation, never read by any step above
        truth = {k: video[f"ground_truth/{k}"][()] for k in video["ground_truth"]}
    return registered_from_fit(
        video_id,
        video.attrs,
        seq,
        video_labels(video, seq.local, seq.reference),
        neutral_source=neutral_source,
        ground_truth=truth,
        messages=frame_messages(seq.reason),
        texture=np.stack([x.texture for x in frames]),
        range_points=[x.points for x in frames],
        range_pixels=[x.pixels for x in frames],
        feature_points=tracked.astype(np.float32),
    )


def registered_from_fit(
    video_id: str,
    attrs: dict,
    seq: SequenceFit,
    labels: tuple[np.ndarray, int, str],
    *,
    neutral_source: str = "first_frame",
    ground_truth: dict[str, np.ndarray] | None,
    messages: list[str],
    **frames: Any,
) -> RegisteredVideo:
    """A registered video from its fit and labels (intensity, apex, source); `frames` holds
    what the input gives per frame (texture, range points and pixels, tracked points);
    `neutral_source` says whether the fit started from an annotated neutral mesh."""
    intensity, apex, source = labels
    return RegisteredVideo(
        video_id=video_id,
        attrs=attrs,
        coarse=seq.coarse.astype(np.float32),
        dense=seq.dense.astype(np.float32),
        rotation=seq.rotation.astype(np.float32),
        translation=seq.translation.astype(np.float32),
        intensity=intensity,
        intensity_source=source,
        apex_frame=apex,
        neutral_source=neutral_source,
        valid=seq.reason == 0,
        reason=seq.reason,
        ground_truth=ground_truth,
        messages=messages,
        **frames,
    )
