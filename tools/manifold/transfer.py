"""Deformation transfer with a temporal constraint (paper Sec. 4.1, Eqs. 1-4).

Sumner & Popović's transfer between meshes of one topology, so triangle ``j`` of the source
corresponds to triangle ``j`` of the target (quads are split along their v0-v2 diagonal).
Each source triangle's deformation gradient ``S_j = V'_j V_j^-1`` is taken with its fourth,
normal vertex (``v1 + n / sqrt(|n|)``), so a rotation and uniform scale of the source is a
gradient of exactly that similarity. The target's gradient is linear in its unknown vertices:
``T_j = E_j W_j^+``, with ``E_j`` the deformed edges and ``W_j^+`` the pseudo-inverse of the
undeformed target's two edges, so ``|c - A x|^2`` (Eq. 1) sums ``|T_j - S_j|_F^2`` and ``A``
depends on the undeformed target alone. One vertex is pinned at its undeformed position (the
global position, Eq. 2 leaves it free); every other vertex is free.

Along a video each frame is solved from the one before (Eqs. 3-4):
``(Am'Am + sigma I) xm_t = Am' d_t + sigma xm_{t-1}``, ``xm_0`` the undeformed target, with
one sparse factorisation per target mesh, computed once and reused for every frame. `sigma`
is given relative to the mean of ``diag(Am'Am)``, so one value smooths a coarse and a dense
mesh alike. CHOLMOD (scikit-sparse, the optional extra ``cholmod``) factorises where it is
installed; scipy's sparse LU with a fill-reducing ordering (COLAMD) otherwise.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from gem3d.tools.face.topology import triangulate

SOLVERS = ("auto", "cholmod", "splu")


def cholmod_available() -> bool:
    """Whether scikit-sparse's CHOLMOD can be imported here."""
    try:
        import sksparse.cholmod  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass(frozen=True)
class Factor:
    """A factorised symmetric positive definite matrix and the solver that made it."""

    solver: str
    solve: Callable[[np.ndarray], np.ndarray]


def factorise(matrix: sp.spmatrix, solver: str = "auto") -> Factor:
    """Factorise `matrix` (n, n), SPD, once; ``Factor.solve(b)`` solves for b (n, k)."""
    if solver not in SOLVERS:
        raise ValueError(f"unknown solver {solver!r} (one of {', '.join(SOLVERS)})")
    if solver == "cholmod" or (solver == "auto" and cholmod_available()):
        from sksparse.cholmod import cholesky

        factor = cholesky(sp.csc_matrix(matrix), mode="simplicial")  # measured 3x faster here
        return Factor("cholmod", factor)
    # COLAMD measured fastest here on the dense standard model's system (4855 unknowns): solve
    # 1.8 ms against 3.6 (MMD_AT_PLUS_A) and 2.2 (MMD_ATA), factorisation 29 ms against 107
    lu = splu(sp.csc_matrix(matrix), permc_spec="COLAMD")
    return Factor("splu", lu.solve)


def _frames(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Each triangle's edges and scaled normal as columns, (..., F, 3, 3): Sumner's V_j."""
    v1, v2, v3 = (vertices[..., triangles[:, k], :] for k in range(3))
    e1, e2 = v2 - v1, v3 - v1
    n = np.cross(e1, e2)
    n = n / np.sqrt(np.linalg.norm(n, axis=-1, keepdims=True))
    return np.stack([e1, e2, n], axis=-1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (m, 3) arrays (np.cross is slower at this size)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _edge_operator(triangles: np.ndarray, n_vertices: int) -> sp.csr_matrix:
    """Sparse (2F, n): rows j and F + j give triangle j's edges v2 - v1 and v3 - v1."""
    n_tri = len(triangles)
    v1, v2, v3 = triangles.T
    rows = np.concatenate([np.arange(n_tri)] * 2 + [np.arange(n_tri, 2 * n_tri)] * 2)
    cols = np.concatenate([v2, v1, v3, v1])
    vals = np.concatenate([np.ones(n_tri), -np.ones(n_tri)] * 2)
    return sp.csr_matrix((vals, (rows, cols)), shape=(2 * n_tri, n_vertices))


def _frame_operators(
    source_inverse: np.ndarray, triangles: np.ndarray, n_vertices: int
) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """The source gradients' entries ``c`` (3F, 3) as ``E X + Q N``: sparse E (3F, n) from the
    deformed vertices X (n, 3) and Q (3F, F) from the scaled normals N (F, 3).

    Row 3j + r of ``c`` holds column r of ``S_j = V'_j V_j^-1``, i.e. ``sum_m V_j^-1[m, r]``
    times V'_j's column m: the edges v2 - v1, v3 - v1 (m = 0, 1) and the normal (m = 2).
    """
    n_tri = len(triangles)
    inv = source_inverse  # (F, 3, 3): [j, m, r]
    rows = 3 * np.arange(n_tri)[:, None] + np.arange(3)  # (F, 3): row of (j, r)
    v1, v2, v3 = triangles.T
    # edge m = 0: v2 - v1, m = 1: v3 - v1, each weighted by inv[j, m, r] in row (j, r)
    r_idx = np.concatenate([rows, rows, rows, rows], axis=1).ravel()
    c_idx = np.stack([v2, v3, v1, v1], axis=1).repeat(3, axis=1).ravel()
    w = np.concatenate([inv[:, 0], inv[:, 1], -inv[:, 0], -inv[:, 1]], axis=1).ravel()
    edges = sp.csr_matrix((w, (r_idx, c_idx)), shape=(3 * n_tri, n_vertices))
    normals = sp.csr_matrix(
        (inv[:, 2].ravel(), (rows.ravel(), np.repeat(np.arange(n_tri), 3))),
        shape=(3 * n_tri, n_tri),
    )
    return edges, normals


def _gradient_matrix(target: np.ndarray, triangles: np.ndarray) -> sp.csr_matrix:
    """``A`` (3F, n) of Eq. 1: row 3j + r is column r of target triangle j's gradient."""
    w1, w2, w3 = (target[triangles[:, k]] for k in range(3))
    W = np.stack([w2 - w1, w3 - w1], axis=-1)  # (F, 3, 2)
    P = np.linalg.pinv(W)  # (F, 2, 3): T_j = E_j P_j
    n_tri = len(triangles)
    rows = np.repeat(np.arange(3 * n_tri), 3)
    cols = np.stack(
        [np.repeat(triangles[:, [0]], 3, 1), np.repeat(triangles[:, [1]], 3, 1),
         np.repeat(triangles[:, [2]], 3, 1)], axis=-1
    ).reshape(-1)  # fmt: skip
    vals = np.stack([-(P[:, 0] + P[:, 1]), P[:, 0], P[:, 1]], axis=-1).reshape(-1)
    return sp.csr_matrix((vals, (rows, cols)), shape=(3 * n_tri, len(target)))


class DeformationTransfer:
    """Transfer the deformation of a source mesh onto a target of the same topology.

    Parameters
    ----------
    pinned : int
        The vertex held at the target's undeformed position (one that barely moves).
    sigma : float, default 0
        Temporal weight of Eq. 3, relative to the mean of ``diag(Am'Am)``; 0 solves each
        frame on its own.
    solver : {"auto", "cholmod", "splu"}
        The sparse factorisation; "auto" takes CHOLMOD where installed.

    Attributes
    ----------
    triangles_ : ndarray of shape (n_triangles, 3)
    source_inverse_ : ndarray of shape (n_triangles, 3, 3)
        ``V_j^-1`` of the undeformed source.
    target_ : ndarray of shape (n_vertices, 3)
        The undeformed target.
    sigma_ : float
        The absolute temporal weight.
    solver_ : str
        The solver that factorised.
    """

    def __init__(self, *, pinned: int, sigma: float = 0.0, solver: str = "auto") -> None:
        self.pinned = pinned
        self.sigma = sigma
        self.solver = solver

    def fit(self, source: np.ndarray, target: np.ndarray, faces: np.ndarray) -> DeformationTransfer:
        """Learn the transfer from undeformed `source` to undeformed `target`.

        Parameters
        ----------
        source, target : ndarray of shape (n_vertices, 3)
        faces : ndarray of shape (n_faces, 4) quads or (n_faces, 3) triangles
        """
        source, target = (np.asarray(m, np.float64) for m in (source, target))
        faces = np.asarray(faces)
        if source.shape != target.shape or source.ndim != 2 or source.shape[1] != 3:
            raise ValueError(
                f"source and target must be meshes of one shape (n, 3), got {source.shape}"
                f" and {target.shape}"
            )
        if not (np.isfinite(source).all() and np.isfinite(target).all()):
            raise ValueError("source and target meshes must be finite")
        if not 0 <= self.pinned < len(target):
            raise ValueError(f"pinned vertex {self.pinned} is not a vertex of the mesh")
        if self.sigma < 0:
            raise ValueError(f"sigma must be at least 0, not {self.sigma}")
        self.triangles_ = faces if faces.shape[1] == 3 else triangulate(faces)
        self.source_inverse_ = np.linalg.inv(_frames(source, self.triangles_))
        self.target_ = target
        A = _gradient_matrix(target, self.triangles_).tocsc()
        free = np.ones(len(target), bool)
        free[self.pinned] = False
        self.free_ = np.flatnonzero(free)
        Am = A[:, self.free_]
        AmT = Am.T.tocsr()
        # Am' c, with c the source gradients of a frame (Eq. 2), is linear in the frame's
        # edges and scaled normals: K X + Hn N, both sparse, folded together once here
        edges, normals = _frame_operators(self.source_inverse_, self.triangles_, len(target))
        self.edges_ = _edge_operator(self.triangles_, len(target))
        self.edge_operator_ = (AmT @ edges).tocsr()
        self.normal_operator_ = (AmT @ normals).tocsr()
        self.pinned_rhs_ = np.asarray(AmT @ A[:, [self.pinned]].toarray()) * target[self.pinned]
        normal = (AmT @ Am).tocsc()
        self.sigma_ = float(self.sigma * normal.diagonal().mean())
        system = normal + self.sigma_ * sp.identity(normal.shape[0], format="csc")
        self.factor_ = factorise(system, self.solver)
        self.solver_ = self.factor_.solver
        return self

    def _rhs(self, deformed: np.ndarray) -> np.ndarray:
        """``Am' d`` of Eq. 3 for one deformed source frame, (n_free, 3)."""
        e = self.edges_ @ deformed  # every triangle's two edges, (2F, 3)
        n = _cross(e[: len(self.triangles_)], e[len(self.triangles_) :])
        n /= np.sqrt(np.sqrt((n * n).sum(axis=1)))[:, None]
        return self.edge_operator_ @ deformed + self.normal_operator_ @ n - self.pinned_rhs_

    def transfer(self, deformed: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
        """The target deformed as `deformed` deforms the source, (n_vertices, 3).

        `previous` is the target's previous frame for the temporal term (default: the
        undeformed target)."""
        deformed = np.asarray(deformed, np.float64)
        if deformed.shape != self.target_.shape:
            raise ValueError(
                f"expected a frame of shape {self.target_.shape}, got {deformed.shape}"
            )
        prev = self.target_ if previous is None else previous
        rhs = self._rhs(deformed) + self.sigma_ * prev[self.free_]
        out = self.target_.copy()
        out[self.free_] = self.factor_.solve(rhs)
        return out

    def iter_transfer(self, frames: np.ndarray) -> Iterator[np.ndarray]:
        """Each frame of a video transferred in order, each from the one before (Eq. 4)."""
        previous = self.target_
        for frame in frames:
            previous = self.transfer(frame, previous)
            yield previous

    def transform(self, frames: np.ndarray) -> np.ndarray:
        """A video's deformed source frames (T, n, 3) onto the target, progressively."""
        frames = np.asarray(frames, np.float64)
        if frames.ndim != 3:
            raise ValueError(f"expected frames of shape (T, n, 3), got {frames.shape}")
        return np.stack(list(self.iter_transfer(frames))) if len(frames) else frames.copy()
