"""The generic face model: quad topology at two resolutions and the mean neutral face.

One 2D parameterisation ``(u, v)`` of the front of the face carries two quad meshes
that correspond exactly:

* the coarse mesh (268 vertices, 244 quads: the paper's tracking mesh);
* the dense mesh (4856 vertices, 4756 quads: the paper's synthesis mesh), obtained by
  splitting every coarse quad into a regular grid of sub-quads, so every coarse vertex
  is a dense vertex and every dense vertex has bilinear coordinates in one coarse quad.

The coarse layout is `layout`'s, the mean face `mean_face`'s; here the dense mesh is
made from the coarse one and both are put together as the `FaceModel`.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
import scipy.sparse as sp

from .layout import FEATURE_NAMES, REGION_NAMES, RIGID_NAMES, coarse_layout
from .mean_face import mean_face, plane_to_uv

# ---------------------------------------------------------------------------------------
# Dense refinement: every coarse quad becomes an n_u x n_v grid of sub-quads.


@dataclass(frozen=True)
class _Refinement:
    faces: np.ndarray  # (F, 4) dense quads
    parent: np.ndarray  # (V,) coarse quad of every dense vertex
    bilinear: np.ndarray  # (V, 2) coordinates (s, t) in that quad
    edge_points: dict[tuple[int, int], list[int]]  # dense vertices inside edge (a < b), a to b


def _refine(faces: np.ndarray, divisions: dict[tuple[int, int], int], n_coarse: int):
    """Split each quad (v0, v1, v2, v3) into a grid, s along v0->v1 and t along v0->v3.

    Dense vertices 0..n_coarse-1 are the coarse vertices, then the edge interiors, then
    the quad interiors, so each shared edge contributes its points once.
    """
    parent = [-1] * n_coarse
    bilinear = [(0.0, 0.0)] * n_coarse
    for f, quad in enumerate(faces):  # a coarse vertex's parent: its first quad
        for corner, st in zip(quad, ((0, 0), (1, 0), (1, 1), (0, 1)), strict=True):
            if parent[corner] < 0:
                parent[corner], bilinear[corner] = f, st
    edge_points: dict[tuple[int, int], list[int]] = {}
    dense_faces = []
    for f, (v0, v1, v2, v3) in enumerate(faces):
        nu, nv = divisions[tuple(sorted((v0, v1)))], divisions[tuple(sorted((v0, v3)))]
        grid = np.full((nu + 1, nv + 1), -1, dtype=np.int64)
        grid[0, 0], grid[nu, 0], grid[nu, nv], grid[0, nv] = v0, v1, v2, v3
        sides = (
            (v0, v1, lambda k: (k, 0), nu),
            (v3, v2, lambda k, nv=nv: (k, nv), nu),
            (v0, v3, lambda k: (0, k), nv),
            (v1, v2, lambda k, nu=nu: (nu, k), nv),
        )
        for a, c, cell, n in sides:
            key = (min(a, c), max(a, c))
            if key not in edge_points:  # create the points, parented to this quad
                ks = range(1, n) if a < c else range(n - 1, 0, -1)
                edge_points[key] = []
                for k in ks:
                    i, j = cell(k)
                    edge_points[key].append(len(parent))
                    parent.append(f)
                    bilinear.append((i / nu, j / nv))
            pts = edge_points[key] if a < c else edge_points[key][::-1]
            for k, v in enumerate(pts, start=1):
                grid[cell(k)] = v
        for i in range(1, nu):
            for j in range(1, nv):
                grid[i, j] = len(parent)
                parent.append(f)
                bilinear.append((i / nu, j / nv))
        for i in range(nu):
            for j in range(nv):
                dense_faces.append((grid[i, j], grid[i + 1, j], grid[i + 1, j + 1], grid[i, j + 1]))
    return _Refinement(
        np.array(dense_faces, dtype=np.int32),
        np.array(parent, dtype=np.int32),
        np.array(bilinear, dtype=np.float64),
        edge_points,
    )


def _bilinear_weights(st: np.ndarray) -> np.ndarray:
    """Weights of the corners (v0, v1, v2, v3), ndarray (n, 2) -> (n, 4)."""
    s, t = st[:, 0], st[:, 1]
    return np.column_stack([(1 - s) * (1 - t), s * (1 - t), s * t, (1 - s) * t])


# ---------------------------------------------------------------------------------------
# Public model


@dataclass(frozen=True, eq=False)
class FaceModel:
    """The generic face model: both meshes, their correspondence and their annotations.

    All arrays are read-only. Vertex indices below 268 are the same vertex in both
    meshes (``coarse_to_dense`` is the identity on them), but use ``coarse_to_dense``
    rather than relying on it.

    Attributes
    ----------
    coarse_vertices : ndarray of shape (268, 3), float32
        Mean neutral face at the coarse vertices, head frame, mm.
    coarse_faces : ndarray of shape (244, 4), int32
        Quads, counter-clockwise seen from the front (normals toward +z).
    coarse_uv : ndarray of shape (268, 2), float64
        Parameter coordinates (see `uv_to_plane`).
    dense_vertices : ndarray of shape (4856, 3), float32
    dense_faces : ndarray of shape (4756, 4), int32
    dense_uv : ndarray of shape (4856, 2), float64
    coarse_texcoords, dense_texcoords : ndarray of shape (n_vertices, 2), float32
        Texture coordinates in [0, 1]^2, v up (image row ``(1 - v) * height``). They are
        the parameter coordinates, so upper- and lower-lip vertices share texels.
    coarse_to_dense : ndarray of shape (268,), int32
        Dense index of every coarse vertex.
    dense_parent : ndarray of shape (4856,), int32
        Coarse quad containing every dense vertex.
    dense_bilinear : ndarray of shape (4856, 2), float64
        Coordinates (s, t) in [0, 1]^2 of every dense vertex in its parent quad
        ``(v0, v1, v2, v3)``: ``(1-s)(1-t) v0 + s(1-t) v1 + s t v2 + (1-s) t v3``.
    feature_names : tuple of str
        The 22 tracked feature points, "right" being the subject's right.
    coarse_features, dense_features : ndarray of shape (22,), int32
        Vertex of each feature point, in the order of ``feature_names``.
    rigid_names : tuple of str
        Vertices that expressions barely move (inner eye corners, nose bridge, upper
        forehead), for head pose and for fixing deformation transfer.
    coarse_rigid, dense_rigid : ndarray of shape (len(rigid_names),), int32
    coarse_regions, dense_regions : mapping of str to ndarray of int32
        A partition of the vertices into ``REGION_NAMES`` (sorted indices).
    coarse_lip_pairs, dense_lip_pairs : ndarray of shape (n_pairs, 2), int32
        (upper-lip, lower-lip) vertices along the lip line, which coincide at rest.
    """

    coarse_vertices: np.ndarray
    coarse_faces: np.ndarray
    coarse_uv: np.ndarray
    dense_vertices: np.ndarray
    dense_faces: np.ndarray
    dense_uv: np.ndarray
    coarse_texcoords: np.ndarray
    dense_texcoords: np.ndarray
    coarse_to_dense: np.ndarray
    dense_parent: np.ndarray
    dense_bilinear: np.ndarray
    feature_names: tuple[str, ...]
    coarse_features: np.ndarray
    dense_features: np.ndarray
    rigid_names: tuple[str, ...]
    coarse_rigid: np.ndarray
    dense_rigid: np.ndarray
    coarse_regions: Mapping[str, np.ndarray]
    dense_regions: Mapping[str, np.ndarray]
    coarse_lip_pairs: np.ndarray
    dense_lip_pairs: np.ndarray

    def feature(self, name: str, dense: bool = False) -> int:
        """Vertex index of the feature point `name` in the coarse (or dense) mesh."""
        try:
            k = self.feature_names.index(name)
        except ValueError:
            raise KeyError(
                f"unknown feature point {name!r}; expected one of {', '.join(self.feature_names)}"
            ) from None
        return int((self.dense_features if dense else self.coarse_features)[k])

    def upsample_matrix(self) -> sp.csr_matrix:
        """Sparse map from coarse to dense vertices (bilinear in each coarse quad).

        Returns
        -------
        scipy.sparse.csr_matrix of shape (4856, 268)
            Rows sum to 1; ``M @ coarse_vertices`` gives dense vertices, exactly equal
            to the coarse ones at ``coarse_to_dense``.
        """
        weights = _bilinear_weights(self.dense_bilinear)
        cols = self.coarse_faces[self.dense_parent]
        rows = np.repeat(np.arange(len(weights)), 4)
        keep = weights.ravel() > 0
        shape = (len(weights), len(self.coarse_vertices))
        m = sp.csr_matrix((weights.ravel()[keep], (rows[keep], cols.ravel()[keep])), shape)
        m.sum_duplicates()
        return m

    def upsample(self, coarse_vertices: np.ndarray) -> np.ndarray:
        """Dense vertices from coarse ones.

        Parameters
        ----------
        coarse_vertices : ndarray of shape (..., 268, 3)

        Returns
        -------
        ndarray of shape (..., 4856, 3), float64
        """
        v = np.asarray(coarse_vertices, dtype=np.float64)
        if v.shape[-2:] != self.coarse_vertices.shape:
            raise ValueError(f"expected coarse vertices of shape (..., 268, 3), got {v.shape}")
        m = self.upsample_matrix()
        flat = np.moveaxis(v, -2, 0).reshape(v.shape[-2], -1)
        out = (m @ flat).reshape((m.shape[0],) + v.shape[:-2] + (3,))
        return np.moveaxis(out, 0, -2)


def triangulate(quads: np.ndarray) -> np.ndarray:
    """Split quads into triangles along the v0-v2 diagonal, keeping their orientation.

    Parameters
    ----------
    quads : ndarray of shape (n_faces, 4)

    Returns
    -------
    ndarray of shape (2 * n_faces, 3), int32
        Triangles ``(v0, v1, v2)`` and ``(v0, v2, v3)`` of quad ``i`` at rows 2i, 2i+1.
    """
    q = np.asarray(quads)
    if q.ndim != 2 or q.shape[1] != 4:
        raise ValueError(f"expected quads of shape (n_faces, 4), got {q.shape}")
    return np.stack([q[:, [0, 1, 2]], q[:, [0, 2, 3]]], axis=1).reshape(-1, 3).astype(np.int32)


def boundary_loops(faces: np.ndarray) -> list[np.ndarray]:
    """Closed loops of boundary edges of a consistently oriented, edge-manifold mesh.

    Parameters
    ----------
    faces : ndarray of shape (n_faces, k)
        Polygons (k = 3 or 4).

    Returns
    -------
    list of ndarray of int
        Each loop's vertices in the faces' winding order, starting at its smallest
        index; loops sorted by decreasing length, then by first vertex.
    """
    f = np.asarray(faces)
    edges = np.stack([f, np.roll(f, -1, axis=1)], axis=-1).reshape(-1, 2)
    directed = set(map(tuple, edges.tolist()))
    following = {a: b for a, b in directed if (b, a) not in directed}
    loops = []
    while following:
        start = min(following)
        loop = [start]
        while (nxt := following.pop(loop[-1])) != start:
            loop.append(nxt)
        loops.append(np.array(loop))
    return sorted(loops, key=lambda lp: (-len(lp), lp[0]))


def _frozen(a: np.ndarray, dtype) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=dtype)
    a.setflags(write=False)
    return a


def _regions(labels: np.ndarray) -> Mapping[str, np.ndarray]:
    return MappingProxyType(
        {
            name: _frozen(np.flatnonzero(labels == k), np.int32)
            for k, name in enumerate(REGION_NAMES)
        }
    )


@functools.cache
def generic_model() -> FaceModel:
    """Build (once) the generic face model with the default mean face.

    Returns
    -------
    FaceModel
        268-vertex / 244-quad coarse and 4856-vertex / 4756-quad dense meshes.
    """
    layout = coarse_layout()
    refinement = _refine(layout.faces, layout.divisions, len(layout.xy))
    coarse_uv = plane_to_uv(layout.xy)
    weights = _bilinear_weights(refinement.bilinear)
    corners = layout.faces[refinement.parent]
    dense_uv = np.einsum("vk,vkd->vd", weights, coarse_uv[corners])
    coarse_to_dense = np.arange(len(coarse_uv))
    dense_uv[coarse_to_dense] = coarse_uv  # exact, not merely to rounding
    dense_labels = layout.labels[corners[np.arange(len(corners)), np.argmax(weights, axis=1)]]

    # Lip line: the dense points of corresponding upper and lower coarse edges pair up;
    # they coincide in the parameter plane (made bit-exact here), hence in 3D.
    def along(a: int, b: int) -> list[int]:
        pts = refinement.edge_points[(min(a, b), max(a, b))]
        return pts if a < b else pts[::-1]

    dense_lips = []
    for k in range(layout.lips.shape[1] - 1):
        (ua, ub), (la, lb) = layout.lips[:, k : k + 2]
        if k > 0:  # the coarse vertices between the corners
            dense_lips.append((ua, la))
        dense_lips += zip(along(ua, ub), along(la, lb), strict=True)
    dense_lips = np.array(dense_lips)
    dense_uv[dense_lips[:, 1]] = dense_uv[dense_lips[:, 0]]

    features = np.array([layout.named[n] for n in FEATURE_NAMES])
    rigid = np.array([layout.named[n] for n in RIGID_NAMES])
    coarse_xyz = mean_face(coarse_uv)
    return FaceModel(
        coarse_vertices=_frozen(coarse_xyz, np.float32),
        coarse_faces=_frozen(layout.faces, np.int32),
        coarse_uv=_frozen(coarse_uv, np.float64),
        dense_vertices=_frozen(mean_face(dense_uv), np.float32),
        dense_faces=_frozen(refinement.faces, np.int32),
        dense_uv=_frozen(dense_uv, np.float64),
        coarse_texcoords=_frozen(coarse_uv, np.float32),
        dense_texcoords=_frozen(dense_uv, np.float32),
        coarse_to_dense=_frozen(coarse_to_dense, np.int32),
        dense_parent=_frozen(refinement.parent, np.int32),
        dense_bilinear=_frozen(refinement.bilinear, np.float64),
        feature_names=FEATURE_NAMES,
        coarse_features=_frozen(features, np.int32),
        dense_features=_frozen(coarse_to_dense[features], np.int32),
        rigid_names=RIGID_NAMES,
        coarse_rigid=_frozen(rigid, np.int32),
        dense_rigid=_frozen(coarse_to_dense[rigid], np.int32),
        coarse_regions=_regions(layout.labels),
        dense_regions=_regions(dense_labels),
        coarse_lip_pairs=_frozen(layout.lips[:, 1:-1].T, np.int32),
        dense_lip_pairs=_frozen(dense_lips, np.int32),
    )


def upsample_matrix() -> sp.csr_matrix:
    """`FaceModel.upsample_matrix` of the generic model: csr_matrix of shape (4856, 268)."""
    return generic_model().upsample_matrix()
