"""One frame's fit: a reference mesh, moved with the head, laid onto the frame's data.

`FrameFit` pulls the coarse mesh toward the tracked feature points and skin points, draws
its lips onto the mouth's edges and its vertices facing the camera onto the range surface's
tangent planes, and keeps each vertex's neighbourhood as similar as possible to the
reference (`asap`). The dense mesh follows through the fixed correspondence and is refined
on the range data along the camera's rays.

The paper warps the mesh's 2D projection by the 22 points and recovers depth; a 2D warp does
not follow the mesh's topology (it closes the parted lips, drags the jaw), so the pull is done
in 3D over the mesh instead, and keeping each vertex's neighbourhood similar to the model's
puts the vertices between the points where the model's proportions along the skin put them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import SuperLU, splu

from gem3d.tools.capture.rig import PinholeIntrinsics
from gem3d.tools.face.pose import robust_rigid_fit, umeyama
from gem3d.tools.face.topology import FaceModel

from .asap import AsapFit, AsapParams, SurfaceTargets
from .lines_of_sight import across_lines, nearest_on_sights, sight_pull
from .occlusion import hidden, near_vertices
from .params import RegistrationParams, Surface
from .shape_model import ShapeModel


def mesh_laplacian(n: int, faces: np.ndarray) -> sp.csr_matrix:
    """Uniform graph Laplacian (n, n) of a quad mesh's edges."""
    edges = np.concatenate([faces[:, [k, (k + 1) % 4]] for k in range(4)])
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    A = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    A = (A + A.T).tocsr()
    degree = np.asarray(A.sum(axis=1)).ravel()
    return (sp.diags(degree) - A).tocsr()


def dense_interpolation(model: FaceModel, biharmonic: tuple[str, ...] = ()) -> sp.csr_matrix:
    """Each dense vertex's weights (Vd, V) on the coarse vertices, to carry the coarse mesh
    onto the dense one: the model's bilinear patches, but in the `biharmonic` dense regions
    the biharmonic interpolation between the vertices around them (min |L x|^2 over the
    dense mesh, the coarse vertices and the other regions fixed). The patches crease at the
    coarse quads' edges, where the lips bend smoothly: from the simulator's true coarse
    displacement its dense mouth follows with a 95th percentile of 2.08-2.28 mm off by the
    patches, 1.60-1.87 by the biharmonic interpolation (three development seeds)."""
    upsample = model.upsample_matrix().tocsr()
    if not biharmonic:
        return upsample
    known = _INTERPOLATIONS.get((id(model), biharmonic))
    if known is not None and known[0] is model:  # every video's fit asks again: solved once
        return known[1]
    n = len(model.dense_vertices)
    region = np.concatenate([model.dense_regions[k] for k in biharmonic])
    free = np.setdiff1d(region, model.coarse_to_dense)
    rest = np.setdiff1d(np.arange(n), free)
    L = mesh_laplacian(n, model.dense_faces)
    A = (L.T @ L).tocsr()
    pull = (A[free][:, rest] @ upsample[rest]).toarray()  # (free, V)
    used = np.flatnonzero(np.abs(pull).sum(axis=0))
    weights = upsample.toarray()
    weights[free] = 0.0
    weights[np.ix_(free, used)] = -splu(A[free][:, free].tocsc()).solve(pull[:, used])
    _INTERPOLATIONS[id(model), biharmonic] = model, sp.csr_matrix(weights)
    return _INTERPOLATIONS[id(model), biharmonic][1]


_INTERPOLATIONS: dict[tuple[int, tuple[str, ...]], tuple[FaceModel, sp.csr_matrix]] = {}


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


def tangent_planes(
    surface: Surface, faces: np.ndarray, min_facing: float, hidden_mm: float | None = None
) -> SurfaceTargets:
    """The surface's tangent planes a mesh's vertices are drawn onto: through each vertex's
    matched surface point, normal to the mesh there (to first order the same plane as at the
    foot along the normal); for a surface matched along camera rays only where the vertex
    faces the camera (the underside of the chin would meet the front of the face) and, with
    `hidden_mm`, is not hidden behind another part of the mesh (`occlusion.hidden`)."""
    near: list[np.ndarray] = []  # the mesh's two-ring neighbourhoods, on the first call

    def planes(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        normals = vertex_normals(vertices, faces)
        foot = surface.project_onto(vertices)
        if surface.along_rays:
            foot[turned_away(vertices, normals, min_facing)] = np.nan
            if hidden_mm is not None:
                if not near:
                    near.append(near_vertices(mesh_laplacian(len(vertices), faces)))
                foot[hidden(vertices, foot, near[0], hidden_mm)] = np.nan
        return foot, normals

    return planes


def place_model(
    model: FaceModel,
    targets: np.ndarray,
    neutral: np.ndarray | None = None,
    shape: ShapeModel | None = None,
    planes: SurfaceTargets | None = None,
    noise_mm: float = 1.0,
    depth_share: float = 1.0,
    robust_mm: float | None = None,
    pose_from_planes: bool = True,
) -> np.ndarray:
    """The subject's coarse mesh (V, 3) placed on one frame's 3D feature points (L, 3), NaN
    rows where unknown (the paper fits the first frame by hand): its hand-fitted neutral
    (V, 3) rigidly when annotated (with `pose_from_planes`, the points' pose then moved to
    hold the planes too), else the most probable face of the `shape` model on the
    points and the surface's tangent `planes` (the points' depths counting `depth_share`,
    planes beyond `robust_mm` down-weighted, the pose held by the planes too with
    `pose_from_planes`: `ShapeModel.fit`), else the generic model by a similarity."""
    ok = np.isfinite(targets).all(axis=1)
    if ok.sum() < 6:
        raise ValueError("no valid first frame: too few feature points on the range data")
    features = np.asarray(model.coarse_features)
    if neutral is not None:
        R, t = robust_rigid_fit(neutral[features], targets)
        if planes is None or not pose_from_planes:
            return neutral @ R.T + t
        held = ShapeModel(neutral, np.zeros((0, *neutral.shape)), np.zeros(0))  # no modes
        return held.fit(
            features, targets, planes, noise_mm, iterations=0, depth_share=depth_share,
            robust_mm=robust_mm, start=(R, t),
        )  # fmt: skip
    if shape is not None:
        return shape.fit(
            features, targets, planes, noise_mm, depth_share=depth_share, robust_mm=robust_mm,
            pose_from_planes=pose_from_planes,
        )  # fmt: skip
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
    `exits` adds to the surface's tangent planes those drawing mouth skin out of the hole.
    `skin_first` (V,) marks the vertices whose skin track wins over an opening's edge that
    disagrees with it (the vermilion's borders: an edge looked for around a lip that moved
    far finds another)."""

    along: np.ndarray
    rim: np.ndarray | None = None
    opening: tuple[np.ndarray, np.ndarray] | None = None
    ends: tuple[np.ndarray, np.ndarray] | None = None
    exits: Callable[[SurfaceTargets], SurfaceTargets] | None = None
    skin_first: np.ndarray | None = None


def pull_lips(
    handles: np.ndarray, weights: np.ndarray, lips: LipPulls, params: RegistrationParams
) -> None:
    """Add the lips' pulls to the fit's `handles` (V, 3) and their weight matrices (V, 3, 3),
    in place. Where the opening is seen, a vertex's other pull (a hole's edge, a skin track)
    farther than `opening_agreement_mm` across it is dropped (skin above the lip turned from
    the projector merges with the lip's hole, whose edge is then far above the lip's), but at
    the `skin_first` vertices a skin track that disagrees keeps its pull and the opening's is
    dropped; where both agree the two pulls are summed. A mouth corner is drawn onto the line
    of sight through its end of the opening (where its feature point is tracked, that point
    wins)."""
    u = lips.along / np.linalg.norm(lips.along)
    if lips.rim is not None:
        on_rim = np.isfinite(lips.rim).all(axis=1)
        handles[on_rim] = lips.rim[on_rim]
        weights[on_rim] = params.rim_weight * (np.eye(3) - np.outer(u, u))
    if lips.ends is not None:
        points, directions = lips.ends
        seen = np.isfinite(points).all(axis=1)
        handles[seen] = points[seen]
        weights[seen] = params.opening_weight * across_lines(directions[seen])
    if lips.opening is None:
        return
    points, normals = lips.opening
    seen = np.isfinite(points).all(axis=1)
    across = np.abs(((handles - points) * normals).sum(axis=1))
    both = across <= params.opening_agreement_mm  # False where the vertex has no pull (NaN)
    if lips.skin_first is not None:  # there a disagreeing opening is dropped instead
        seen &= both | ~(lips.skin_first & np.isfinite(handles).all(axis=1))
    both = both[seen]
    W = params.opening_weight * normals[seen, :, None] * normals[seen, None, :]
    total = W + np.where(both[:, None, None], weights[seen], 0.0)
    pulled = W @ points[seen, :, None] + np.where(
        both[:, None, None], weights[seen] @ np.nan_to_num(handles[seen])[:, :, None], 0.0
    )
    handles[seen] = (np.linalg.pinv(total) @ pulled)[:, :, 0]  # the summed pulls' minimum
    weights[seen] = total


@dataclass
class FrameFit:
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
    coarse_in_dense: np.ndarray  # (V,) the dense vertices that are coarse ones

    def __call__(
        self,
        prior: np.ndarray,
        feature_targets: np.ndarray,
        surface: Surface,
        skin_targets: np.ndarray | None = None,
        lips: LipPulls | None = None,
        feature_weight: float | np.ndarray | None = None,
        detail: np.ndarray | None = None,
        depth_share: float = 1.0,
        skin_sights: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The coarse and dense fit of one frame; `skin_targets` (n, 3), NaN rows where
        none, are vertices' skin points tracked in the texture, `lips` the pulls on the lip
        vertices; `feature_weight` None: `params.feature_weight` (one weight, or one per
        feature point (L,)); `detail` as in `dense`; `depth_share` and `skin_sights` as in
        `coarse`."""
        coarse = self.coarse(
            prior, feature_targets, surface, skin_targets, self.params.frame, lips,
            feature_weight, depth_share, skin_sights,
        )  # fmt: skip
        return coarse, self.dense(coarse, surface, detail)

    def dense(
        self, coarse: np.ndarray, surface: Surface, detail: np.ndarray | None = None
    ) -> np.ndarray:
        """The dense mesh (Vd, 3): the coarse fit upsampled plus `detail` (Vd, 3), the dense
        shape's offsets from its upsampled coarse mesh (the lips' and nostrils' shape, which
        the coarse quads cannot hold and the range data do not show), its vertices drawn onto
        the surface along their normals; for a surface matched along camera rays only those
        that face the camera, as in the coarse fit (a vertex at a grazing angle would meet the
        surface anywhere along its ray). `params.dense_steps` such draws, each from the last;
        with `params.dense_pinned` the coarse vertices stay where the coarse fit put them."""
        x = self.upsample @ coarse
        if detail is not None:
            x = x + detail
        for _ in range(self.params.dense_steps):
            normals = vertex_normals(x, self.dense_faces)
            onto = normal_foot(surface, x, normals)
            if surface.along_rays:
                onto[turned_away(x, normals, self.params.min_facing)] = np.nan
            x = x + self._dense_move(np.nan_to_num(onto - x))
        return x

    def _dense_move(self, pull: np.ndarray) -> np.ndarray:
        """One draw's move (Vd, 3) of the dense mesh toward its surface points, `pull` (Vd, 3)
        from each vertex to its point (0 where none); none at pinned vertices."""
        if not self.params.dense_pinned:
            return self._dense_solver.solve(pull)
        free = self._dense_free
        move = np.zeros_like(pull)
        move[free] = self._dense_solver.solve(pull[free])
        return move

    def coarse(
        self,
        prior: np.ndarray,
        feature_targets: np.ndarray,
        surface: Surface,
        skin_targets: np.ndarray | None,
        asap: AsapParams,
        lips: LipPulls | None = None,
        feature_weight: float | np.ndarray | None = None,
        depth_share: float = 1.0,
        skin_sights: np.ndarray | None = None,
    ) -> np.ndarray:
        """The coarse mesh (V, 3) fitted from `prior`, as similar to it as possible; where
        that fit moved far from `prior` (`params.refit_mm`), fitted again from it. A feature
        point pulls its vertex across its line of sight, and `depth_share` of that along it
        where the surface is matched along camera rays (`sight_pull`). `skin_sights` (V, 3),
        NaN rows where none, are the lines of sight (unit, through the camera at the origin)
        of skin tracked in the texture where the surface has no point to lift it onto: such a
        vertex, if it has no skin point, is pulled across its line only."""
        p = self.params
        handles = np.full(prior.shape, np.nan) if skin_targets is None else skin_targets.copy()
        weights = np.tile(p.skin_weight * np.eye(3), (len(prior), 1, 1))
        if skin_sights is not None:
            seen = np.isfinite(skin_sights).all(axis=1) & ~np.isfinite(handles).all(axis=1)
            d = skin_sights[seen]
            handles[seen] = nearest_on_sights(d, prior[seen])
            weights[seen] = p.skin_weight * across_lines(d)
        if lips is not None:
            pull_lips(handles, weights, lips, p)
        found = np.isfinite(feature_targets).all(axis=1)  # a lost one keeps the lips' pull
        handles[self.features[found]] = feature_targets[found]
        w = p.feature_weight if feature_weight is None else feature_weight
        w = np.broadcast_to(w, found.shape)  # one per feature point
        depth = depth_share if surface.along_rays else 1.0
        weights[self.features[found]] = w[found, None, None] * sight_pull(
            feature_targets[found], depth
        )
        planes = tangent_planes(surface, self.coarse_faces, p.min_facing, p.hidden_mm)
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
        (min |x - onto|^2 + smooth |L (x - D0)|^2 + prior |x - D0|^2, D0 the mesh before the
        draw); pinned, over the free vertices only (the pinned ones do not move)."""
        p = self.params
        n = self.Ld.shape[0]
        A = sp.identity(n) * (1.0 + p.dense_prior) + p.dense_smoothness * (self.Ld.T @ self.Ld)
        if p.dense_pinned:
            free = self._dense_free
            A = A.tocsr()[free][:, free]
        return splu(A.tocsc())

    @cached_property
    def _dense_free(self) -> np.ndarray:
        """The dense vertices a pinned refinement moves: all but the coarse ones."""
        return np.setdiff1d(np.arange(self.Ld.shape[0]), self.coarse_in_dense)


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
