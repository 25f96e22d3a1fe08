"""The jaw's opening as a turn of the lower face about the jaw's hinge.

A jaw opens by turning about the axis through its two condyles, in front of the ears; the
chin, the jaw line and the lower lip go with it, the cheeks above the mouth do not. A fit kept
similar to the closed neutral spreads the chin's pull smoothly over the face instead, so the
jaw's vertices between the chin and the cheeks, which the range data hold only along their
normals, lag behind the chin (at a 21 mm opening the jaw followed about 65% of it). Each
frame's prior is therefore the reference with its lower face turned open by the angle its
tracked chin and jaw skin show, and the fit starts from, and is kept similar to, that.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse.linalg import spsolve
from scipy.spatial.transform import Rotation

from gem3d.tools.face.topology import FaceModel

from .frame_fit import mesh_laplacian
from .lip_order import LipColumns

#: the hinge's point in the generic model's head frame (mm; x right, y up, z out of the face,
#: origin midway between the inner eye corners): the condyles sit in front of the ears about
#: 30 mm below the eyes and 75 mm behind them (anatomical averages, not fitted to any data)
HINGE_MM = (0.0, -30.0, -75.0)
#: heights (y, mm, generic model) above which the face is left still and below which the jaw
#: carries it whole; between, and at the mouth's corners, it stretches
CARRIED_MM = (-60.0, -70.0)
HINGE_PRIOR = 1.0  # weight of `HINGE_MM` in a video's hinge (a point at 1 mm from it weighs 1)
MIN_POINTS = 3  # tracked jaw points a frame needs to measure its opening


def carried_share(model: FaceModel) -> np.ndarray:
    """Each coarse vertex's share (V,) of the jaw's turn, 0..1: the upper lip and the face
    above `CARRIED_MM` keep still, the lower lip and the face below go with the jaw, and the
    skin between (beside the mouth and its corners) stretches harmonically over the mesh."""
    y = model.coarse_vertices[:, 1]
    columns = LipColumns.of(model)
    upper, lower = np.asarray(model.coarse_lip_pairs).T  # the lip line's, coincident at rest
    fixed = np.full(len(y), np.nan)
    fixed[y >= CARRIED_MM[0]], fixed[y <= CARRIED_MM[1]] = 0.0, 1.0
    fixed[np.concatenate(columns.upper)], fixed[np.concatenate(columns.lower)] = 0.0, 1.0
    fixed[upper], fixed[lower] = 0.0, 1.0
    return stretched(fixed, model.coarse_faces)


def dense_carried_share(model: FaceModel) -> np.ndarray:
    """Each dense vertex's share (Vd,) of the jaw's turn: at the coarse vertices theirs
    (`carried_share`); the dense lip line's upper lip and the dense face above `CARRIED_MM`
    still, its lower lip and the face below carried, the skin between stretched over the
    dense mesh. The dense lips are parted almost to the mouth's corners, so beside a corner
    the lower lip goes with the jaw and the upper lip stays, where the coarse quads spanning
    the corner blend the two (a surprise's lower lip 3.7 mm from its corner dropped 35 mm,
    the corner 17)."""
    known = _DENSE_SHARES.get(id(model))
    if known is not None and known[0] is model:  # every video's fit asks again: solved once
        return known[1]
    y = model.dense_vertices[:, 1]
    fixed = np.full(len(y), np.nan)
    fixed[y >= CARRIED_MM[0]], fixed[y <= CARRIED_MM[1]] = 0.0, 1.0
    fixed[model.coarse_to_dense] = carried_share(model)
    upper, lower = np.asarray(model.dense_lip_pairs).T
    fixed[upper], fixed[lower] = 0.0, 1.0
    _DENSE_SHARES[id(model)] = model, stretched(fixed, model.dense_faces)
    return _DENSE_SHARES[id(model)][1]


def stretched(fixed: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Shares (n,) 0..1 given at some vertices (`fixed`, NaN elsewhere), harmonic over the
    quad mesh `faces` between them."""
    L = mesh_laplacian(len(fixed), faces).tocsr()
    known = np.isfinite(fixed)
    share = np.where(known, fixed, 0.0)
    free = ~known
    share[free] = spsolve(L[free][:, free].tocsc(), -L[free][:, known] @ share[known])
    if not np.isfinite(share).all():
        raise ValueError("jaw shares: some of the mesh's vertices reach no fixed share")
    return np.clip(share, 0.0, 1.0)


_DENSE_SHARES: dict[int, tuple[FaceModel, np.ndarray]] = {}


@dataclass(frozen=True)
class JawHinge:
    """A subject's jaw hinge at a video's reference frame (camera frame) and the share of the
    turn each coarse vertex takes; `bone` are the vertices (chin and jaw, the jaw carries them
    whole) whose tracked motion measures the opening."""

    point: np.ndarray  # (3,)
    axis: np.ndarray  # (3,) unit, the head's lateral axis
    share: np.ndarray  # (V,)
    bone: np.ndarray  # (B,) vertex indices

    @classmethod
    def at_reference(
        cls, model: FaceModel, rotation: np.ndarray, translation: np.ndarray
    ) -> JawHinge:
        """The hinge of a reference fit whose head frame is `rotation` (3, 3), `translation`
        (3,), head -> camera (`sequence_fit.head_frame`)."""
        share = carried_share(model)
        lower = np.concatenate([model.coarse_regions[k] for k in ("chin", "jaw")])
        bone = np.sort(lower[share[lower] >= 1.0])
        point = rotation @ np.asarray(HINGE_MM) + translation
        return cls(point, rotation[:, 0], share, bone)

    def angle(self, before: np.ndarray, after: np.ndarray) -> float | None:
        """The opening (radians) that turns the points `before` (n, 3) best onto `after`
        (n, 3) about the hinge (least squares in the plane across the axis, the farthest
        outliers dropped once); None with fewer than `MIN_POINTS` points (NaN rows skipped)."""
        ok = np.isfinite(before).all(axis=1) & np.isfinite(after).all(axis=1)
        if ok.sum() < MIN_POINTS:
            return None
        a, b = self._across(before[ok]), self._across(after[ok])
        theta = _best_turn(a, b, self.axis)
        residual = np.linalg.norm(_turned(a, theta, self.axis) - b, axis=1)
        keep = residual <= max(3.0, 3.0 * float(np.median(residual)))
        if MIN_POINTS <= keep.sum() < len(keep):
            theta = _best_turn(a[keep], b[keep], self.axis)
        return theta

    def fitted(self, before: np.ndarray, after: np.ndarray) -> JawHinge:
        """The hinge moved (across its axis) to where turns about it take the jaw points
        `before` (B, 3) best onto their positions `after` (T, B, 3) in every frame (NaN where
        not tracked), each frame by its own best angle, kept near this one by `HINGE_PRIOR`
        (robust least squares over the point, the angles solved in closed form within). A
        face that barely opens leaves it where it was."""
        across = np.linalg.svd(self.axis[None])[2][1:]  # (2, 3): the plane across the axis
        frames = [f for f in after if np.isfinite(f).all(axis=1).sum() >= MIN_POINTS]

        def residuals(uv: np.ndarray) -> np.ndarray:
            hinge = self._with(self.point + uv @ across)
            out = [np.sqrt(HINGE_PRIOR) * uv]
            for frame in frames:
                ok = np.isfinite(frame).all(axis=1)
                theta = _best_turn(hinge._across(before[ok]), hinge._across(frame[ok]), self.axis)
                out.append((hinge._turn(before[ok], theta) - frame[ok]).ravel())
            return np.concatenate(out)

        if not frames:
            return self
        uv = least_squares(residuals, np.zeros(2), loss="huber", f_scale=2.0).x
        return self._with(self.point + uv @ across)

    def _with(self, point: np.ndarray) -> JawHinge:
        return JawHinge(point, self.axis, self.share, self.bone)

    def _turn(self, points: np.ndarray, theta: float) -> np.ndarray:
        """Points (n, 3) turned about the hinge by `theta`."""
        return Rotation.from_rotvec(theta * self.axis).apply(points - self.point) + self.point

    def opened(
        self, vertices: np.ndarray, theta: float, share: np.ndarray | None = None
    ) -> np.ndarray:
        """`vertices` (V, 3), camera frame at the reference, with the lower face turned open
        by `theta` (radians), each vertex by its share (the coarse vertices' unless `share`,
        one per vertex, is given: `dense_carried_share` for the dense mesh)."""
        share = self.share if share is None else share
        turns = Rotation.from_rotvec((share * theta)[:, None] * self.axis)
        return turns.apply(vertices - self.point) + self.point

    def _across(self, points: np.ndarray) -> np.ndarray:
        """Points (n, 3) from the hinge, the part along its axis removed."""
        rel = points - self.point
        return rel - np.outer(rel @ self.axis, self.axis)


def _best_turn(a: np.ndarray, b: np.ndarray, axis: np.ndarray) -> float:
    """The angle of the turn about `axis` taking vectors a (n, 3) best onto b (n, 3), both
    across the axis (2D Procrustes)."""
    return float(np.arctan2((np.cross(a, b) @ axis).sum(), (a * b).sum()))


def _turned(a: np.ndarray, theta: float, axis: np.ndarray) -> np.ndarray:
    """Vectors a (n, 3) across `axis` turned about it by `theta`."""
    return np.cos(theta) * a + np.sin(theta) * np.cross(axis, a)
