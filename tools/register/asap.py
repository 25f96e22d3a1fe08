"""As-similar-as-possible surface fitting of a quad mesh (Sorkine & Alexa 2007, with a scale
per vertex): the mesh keeps the shape of a rest mesh up to a local rotation and scale at every
vertex while handles pull vertices to points and a surface draws the vertices that face it
onto its tangent planes.

Why: a smooth displacement (a Laplacian of the change from the rest mesh) moves a vertex along
the surface only by the handles' pull, so a face curved more or less than the generic model
keeps the generic model's angles, not its proportions along the skin. Keeping each vertex's
neighbourhood similar to the rest mesh's lets the vertices slide along the surface to where
the rest mesh's proportions put them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator, cg, factorized

#: `surface(x) -> (points, normals)`: for vertices x (n, 3), their matched surface points
#: (n, 3) and unit normals (n, 3) of the tangent planes they are drawn onto; NaN rows where
#: a vertex has none.
SurfaceTargets = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class AsapParams:
    """Weights of the fit (an edge of the rest mesh weighs 1)."""

    iterations: int = 15  # alternations of the local step (rotations) and the global solve
    surface_weight: float = 1.0  # a vertex drawn onto a tangent plane of the surface


class AsapFit:
    """The fit on one quad mesh's connectivity: its edges and both diagonals of every quad
    (so a quad keeps its shape, not only its sides)."""

    def __init__(self, faces: np.ndarray, n_vertices: int):
        sides = [faces[:, [k, (k + 1) % 4]] for k in range(4)]
        pairs = np.concatenate([*sides, faces[:, [0, 2]], faces[:, [1, 3]]])
        edges = np.unique(np.sort(pairs, axis=1), axis=0)
        self.n = n_vertices
        self.i = np.concatenate([edges[:, 0], edges[:, 1]])  # directed edges i -> j
        self.j = np.concatenate([edges[:, 1], edges[:, 0]])
        ones = np.ones(len(self.i))
        A = sp.coo_matrix((ones, (self.i, self.j)), shape=(self.n,) * 2).tocsr()
        self.laplacian = (sp.diags(np.asarray(A.sum(axis=1)).ravel()) - A).tocsr()
        # sums over each vertex's outgoing edges
        self.outgoing = sp.coo_matrix(
            (ones, (self.i, np.arange(len(self.i)))), shape=(self.n, len(self.i))
        ).tocsr()

    def rotations(self, rest: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The local step: each vertex's best rotation times scale (n, 3, 3) taking its rest
        edges to its current ones."""
        e_rest, e_now = rest[self.i] - rest[self.j], x[self.i] - x[self.j]
        S = (self.outgoing @ (e_rest[:, :, None] * e_now[:, None, :]).reshape(-1, 9)).reshape(
            -1, 3, 3
        )
        U, sigma, Vt = np.linalg.svd(S)
        flip = np.sign(np.linalg.det(np.transpose(Vt, (0, 2, 1)) @ np.transpose(U, (0, 2, 1))))
        D = np.ones((self.n, 3))
        D[:, 2] = flip
        R = np.transpose(Vt, (0, 2, 1)) @ (D[:, :, None] * np.transpose(U, (0, 2, 1)))
        length = self.outgoing @ (e_rest**2).sum(axis=1)
        scale = (sigma * D).sum(axis=1) / np.maximum(length, 1e-12)
        return R * scale[:, None, None]

    def __call__(
        self,
        rest: np.ndarray,
        handles: np.ndarray,
        handle_weights: np.ndarray,
        surface: SurfaceTargets,
        params: AsapParams | None = None,
    ) -> np.ndarray:
        """The fitted vertices (n, 3), starting from `rest` (n, 3); `handles` (n, 3) are
        points vertices are pulled to with `handle_weights`, NaN rows where none: a weight
        per vertex (n,), or a symmetric matrix per vertex (n, 3, 3) for a pull along some
        directions only (w (x - h)^T W (x - h))."""
        p = params or AsapParams()
        n = self.n
        has = np.isfinite(handles).all(axis=1)
        W = np.asarray(handle_weights, np.float64)
        if W.ndim == 1:
            W = W[:, None, None] * np.eye(3)
        W = np.where(has[:, None, None], W, 0.0)
        base = sp.kron(self.laplacian, sp.identity(3), format="csr") + _block_diagonal(W)
        pulled = np.einsum("vab,vb->va", W, np.where(has[:, None], handles, 0.0))
        # preconditioner: the system without the tangent planes, each coordinate apart, each
        # handle's pull taken as its mean over the three directions
        A = self.laplacian + sp.diags(np.trace(W, axis1=1, axis2=2) / 3)
        solve = factorized((A + (p.surface_weight / 3) * sp.identity(n)).tocsc())
        precondition = LinearOperator(
            (3 * n, 3 * n),
            matvec=lambda r: np.column_stack([solve(c) for c in r.reshape(n, 3).T]).ravel(),
        )
        x = rest.copy()
        for _ in range(p.iterations):
            R = self.rotations(rest, x)
            half = 0.5 * np.einsum("eab,eb->ea", R[self.i] + R[self.j], rest[self.i] - rest[self.j])
            points, normals = surface(x)
            drawn = np.flatnonzero(np.isfinite(points).all(axis=1))
            nn = np.zeros((n, 3, 3))
            nn[drawn] = p.surface_weight * normals[drawn, :, None] * normals[drawn, None, :]
            planes = _block_diagonal(nn)
            rhs = self.outgoing @ half + pulled
            rhs[drawn] += (nn[drawn] @ points[drawn, :, None])[:, :, 0]  # n n^T (x_v - p_v) = 0
            x, _ = cg(
                base + planes, rhs.ravel(), x0=x.ravel(), rtol=1e-7, maxiter=200, M=precondition
            )
            x = x.reshape(n, 3)
        return x


def _block_diagonal(blocks: np.ndarray) -> sp.csr_matrix:
    """The (3n, 3n) matrix with the (n, 3, 3) blocks on its diagonal."""
    n = len(blocks)
    rows = (3 * np.arange(n)[:, None, None] + np.arange(3)[None, :, None]).repeat(3, axis=2)
    cols = np.transpose(rows, (0, 2, 1))
    return sp.csr_matrix((blocks.ravel(), (rows.ravel(), cols.ravel())), shape=(3 * n,) * 2)
