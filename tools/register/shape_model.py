"""A linear model of neutral face shapes (a morphable model of the coarse mesh) and its fit
to one frame: where the generic model is placed when no neutral was fitted by hand.

Why: the 22 feature points and the range surface fix a face's shape across the skin only
near the points; between them (cheeks, jaw, forehead) a vertex's position along the skin is
a guess. The generic model placed by a similarity guesses the generic proportions, and a face
that is narrower, longer or flatter than the generic one keeps its cheeks 3-4 mm off. A
population of neutral faces knows how the whole face's proportions go with the points' and
the surface's: fitting its principal modes (a maximum a posteriori fit, Blanz & Vetter 1999)
carries what the points and the surface show to the vertices between them.

The default population is the synthetic identities' (`identity`), drawn with a seed of its
own, never the subjects being registered; a lab with neutral faces of its own (earlier hand
fits, registered neutrals) learns its model from them (an annotations folder's
``population/``, `learn_shape_model`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.spatial.transform import Rotation
from threadpoolctl import threadpool_limits

from gem3d.tools.face.pose import weighted_kabsch
from gem3d.tools.face.topology import generic_model
from gem3d.tools.synth.identity import neutral_face, sample_identity

from .asap import SurfaceTargets
from .lines_of_sight import sight_pull

POPULATION_SEED = 20_070_101  # the default population's own stream, apart from any preset's
POPULATION_SIZE = 300


@dataclass(frozen=True)
class ShapeModel:
    """Mean coarse mesh (V, 3), principal modes (K, V, 3) of unit norm, and each mode's
    population standard deviation (K,), mm."""

    mean: np.ndarray
    modes: np.ndarray
    sd: np.ndarray

    def shape(self, coefficients: np.ndarray) -> np.ndarray:
        """The mesh (V, 3) of mode coefficients (K,), mm."""
        return self.mean + np.einsum("k,kvd->vd", coefficients, self.modes)

    def fit(
        self,
        features: np.ndarray,
        targets: np.ndarray,
        planes: SurfaceTargets | None = None,
        noise_mm: float = 1.0,
        iterations: int = 10,
        surface_iterations: int = 5,
        depth_share: float = 1.0,
        robust_mm: float | None = None,
        pose_from_planes: bool = True,
        start: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """The most probable face (V, 3) in the targets' frame: its feature vertices
        `features` (L,) on the points `targets` (L, 3, NaN rows unknown) and, after
        `iterations` on the points alone, its vertices on the surface's tangent
        `planes`, each within `noise_mm`, its coefficients within the population's spread;
        with `planes`, a point's offset along its line of sight from the camera (at the
        origin) counts `depth_share` of the rest (`lines_of_sight.sight_pull`), and a plane
        farther than `robust_mm` from the face as it stands weighs less (Huber's weights:
        the range data's nose and mouth are off where the stripes miss them).

        On the points alone, alternates the rigid pose (Kabsch) and the coefficients (linear
        least squares with the prior as a ridge term); with the planes and
        `pose_from_planes`, solves for the coefficients and a small turn and shift of the
        pose together (linearised), so that the planes hold the pose's depth and tilt too
        (else the pose stays the points', Kabsch in every step and at the end). `start`: the
        pose (rotation, translation) the planes' steps start from, instead of the points'."""
        ok = np.isfinite(targets).all(axis=1)
        if ok.sum() < 3:
            raise ValueError("too few feature points to place the shape model")
        on, y = np.asarray(features)[ok], targets[ok]
        k = len(self.sd)
        prior = np.diag((noise_mm / self.sd) ** 2)
        shape = self.mean
        for _ in range(iterations):
            R, t = weighted_kabsch(shape[on], y, np.ones(len(y)))
            modes = np.einsum("kvd,ed->kve", self.modes, R)  # in the targets' frame
            A = modes[:, on].reshape(k, -1).T
            b = (y - (self.mean @ R.T + t)[on]).ravel()
            shape = self.shape(np.linalg.solve(A.T @ A + prior, A.T @ b))
        R, t = weighted_kabsch(shape[on], y, np.ones(len(y))) if start is None else start
        if planes is None:
            return shape @ R.T + t
        across = sight_pull(y, np.sqrt(depth_share))  # P, with P^T P the pull of `depth_share`
        unknowns = k + 6 if pose_from_planes else k
        prior = np.zeros((unknowns, unknowns))
        prior[:k, :k] = np.diag((noise_mm / self.sd) ** 2)
        prior[k:, k:] = 1e-9 * np.eye(unknowns - k)  # the pose's increments: free, but solvable
        for _ in range(surface_iterations):
            placed = shape @ R.T + t
            centre = placed.mean(axis=0)
            modes = np.einsum("kvd,ed->kve", self.modes, R)
            J = _placement_jacobian(modes, placed - centre)[:, :, :unknowns]
            base = self.mean @ R.T + t
            A = [np.einsum("lcd,ldu->lcu", across, J[on]).reshape(-1, unknowns)]
            b = [np.einsum("lcd,ld->lc", across, y - base[on]).ravel()]
            points, normals = planes(placed)  # n . (x - p) = 0 on every tangent plane
            d = np.isfinite(points).all(axis=1)
            rows = np.einsum("vd,vdu->vu", normals[d], J[d])
            off = ((points[d] - base[d]) * normals[d]).sum(axis=1)
            if robust_mm is not None:  # Huber's weights on each plane's distance now
                now = np.abs(((placed[d] - points[d]) * normals[d]).sum(axis=1))
                w = np.sqrt(np.minimum(1.0, robust_mm / np.maximum(now, 1e-12)))
                rows, off = rows * w[:, None], off * w
            A.append(rows)
            b.append(off)
            A, b = np.vstack(A), np.concatenate(b)
            solution = np.linalg.solve(A.T @ A + prior, A.T @ b)
            shape = self.shape(solution[:k])
            if pose_from_planes:
                spin = Rotation.from_rotvec(solution[k : k + 3]).as_matrix()
                R, t = spin @ R, spin @ (t - centre) + centre + solution[k + 3 :]
            else:
                R, t = weighted_kabsch(shape[on], y, np.ones(len(y)))
        return shape @ R.T + t

    def pose_of(
        self, mesh: np.ndarray, noise_mm: float = 1.0, iterations: int = 4
    ) -> tuple[np.ndarray, np.ndarray]:
        """The rigid pose (R, t), model frame -> the mesh's, in which the whole mesh (V, 3)
        is most probable: its coefficients and pose fitted together (Gauss-Newton, each
        vertex within `noise_mm`, the coefficients within the population's spread). What the
        modes explain of a face's own shape (a longer nose, a sloped forehead) no longer turns
        the pose, as it turns a rigid fit of a mean face."""
        mesh = np.asarray(mesh, np.float64)
        k = len(self.sd)
        prior = np.zeros((k + 6, k + 6))
        prior[:k, :k] = np.diag((noise_mm / self.sd) ** 2)
        R, t = weighted_kabsch(self.mean, mesh, np.ones(len(mesh)))
        coefficients = np.zeros(k)
        for _ in range(iterations):
            placed = self.shape(coefficients) @ R.T + t
            centre = placed.mean(axis=0)
            modes = np.einsum("kvd,ed->kve", self.modes, R)
            J = _placement_jacobian(modes, placed - centre).reshape(-1, k + 6)
            b = (mesh - (self.mean @ R.T + t)).ravel()
            solution = np.linalg.solve(J.T @ J + prior, J.T @ b)
            coefficients = solution[:k]
            spin = Rotation.from_rotvec(solution[k : k + 3]).as_matrix()
            R, t = spin @ R, spin @ (t - centre) + centre + solution[k + 3 :]
        return R, t


def _placement_jacobian(modes: np.ndarray, lever: np.ndarray) -> np.ndarray:
    """How each vertex (V, 3, K + 6) moves with the coefficients and a small turn w and shift
    s of the pose: x_v = base_v + modes_v c + w x lever_v + s, `modes` (K, V, 3) in the
    targets' frame, `lever` (V, 3) each vertex from the turn's centre."""
    turn = np.zeros((len(lever), 3, 3))  # w x q = -[q]x w
    turn[:, 0, 1], turn[:, 0, 2], turn[:, 1, 2] = lever[:, 2], -lever[:, 1], lever[:, 0]
    turn -= np.transpose(turn, (0, 2, 1))
    shift = np.broadcast_to(np.eye(3), turn.shape)
    return np.concatenate([np.transpose(modes, (1, 2, 0)), turn, shift], axis=2)


def learn_shape_model(neutrals: np.ndarray, n_modes: int, align: bool = False) -> ShapeModel:
    """Principal component model of neutral coarse meshes (N, V, 3), all in one head frame,
    or with `align` each in its own rigid frame (then aligned onto their mean, Procrustes)."""
    neutrals = np.asarray(neutrals, dtype=np.float64)
    if neutrals.ndim != 3 or neutrals.shape[2] != 3 or len(neutrals) < 2:
        raise ValueError(f"expected neutral meshes of shape (N >= 2, V, 3), got {neutrals.shape}")
    if align:
        neutrals = _aligned(neutrals)
    mean = neutrals.mean(axis=0)
    _, s, Vt = np.linalg.svd((neutrals - mean).reshape(len(neutrals), -1), full_matrices=False)
    k = min(n_modes, int((s > 1e-9 * s[0]).sum()))  # no modes the population does not vary in
    return ShapeModel(mean, Vt[:k].reshape(k, *mean.shape), s[:k] / np.sqrt(len(neutrals) - 1))


def _aligned(meshes: np.ndarray, passes: int = 3) -> np.ndarray:
    """Meshes (N, V, 3) rigidly aligned onto their mean (generalised Procrustes, no scale)."""
    ones = np.ones(meshes.shape[1])
    target = meshes[0]
    for _ in range(passes):
        moved = []
        for mesh in meshes:
            R, t = weighted_kabsch(mesh, target, ones)
            moved.append(mesh @ R.T + t)
        meshes = np.stack(moved)
        target = meshes.mean(axis=0)
    return meshes


@lru_cache(maxsize=4)
def population_shape_model(n_modes: int) -> ShapeModel:
    """The generic model's shape model of the synthetic population, `n_modes` modes, learned
    with one BLAS thread: an SVD split over threads rounds otherwise, and the model is kept
    for the process, so one first learned outside a build (whose arithmetic is pinned to one
    thread) would fit that build's videos differently from its workers, in the last bits."""
    with threadpool_limits(1):
        return learn_shape_model(_population(), n_modes)


@lru_cache(maxsize=1)
def _population() -> np.ndarray:
    """`POPULATION_SIZE` synthetic neutral coarse meshes (N, V, 3), half of either sex
    (about 7 s, once per process)."""
    model = generic_model()
    rng = np.random.default_rng(POPULATION_SEED)
    sexes = ("female", "male") * (POPULATION_SIZE // 2)
    neutrals = [neutral_face(model, sample_identity(rng, s))[model.coarse_to_dense] for s in sexes]
    return np.stack(neutrals)
