"""How far a scanned frame's fit lies from its own scan and landmarks: fit quality without
ground truth, kept per frame in the database (``/videos/{video}/residuals``).

Distances go from the fitted mesh's vertices to the scan's surface (exact point-to-triangle
distance over the triangles around each vertex's nearest scan vertices), not from the scan
to the mesh: a scan reaches beyond the face the model covers (hair, ears, neck), so
scan-to-mesh would count that coverage unless cut at some distance, and scan-to-coarse-surface
mostly measures the coarse quads' 19 mm flat spans rather than where the fit put its
vertices. A vertex whose nearest scan vertex is on the scan's border (over a hole, past the
scan's edge) has no scan under it and is not measured; the share measured (``*_on_scan``)
says how much of the mesh the figures cover (a fit slid off its scan measures little).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from scipy.spatial import cKDTree

from gem3d.tools.face.point_triangle import point_triangle_distance

#: Nearest scan vertices whose triangles are searched for each mesh vertex (the scans'
#: spacing is ~1 mm, far finer than a face's curvature: the closest triangle is among them).
NEAREST = 8

#: The per-frame residuals, in the order of the database's ``residuals`` group.
MESH_NAMES = ("median", "p95", "on_scan")
LANDMARK_NAMES = ("landmarks_median", "landmarks_max")


def border_vertices(n: int, triangles: np.ndarray) -> np.ndarray:
    """(n,) bool: vertices on an edge that only one triangle uses."""
    t = np.asarray(triangles, np.int64)
    edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    keys, count = np.unique(edges[:, 0] * n + edges[:, 1], return_counts=True)
    once = keys[count == 1]
    out = np.zeros(n, bool)
    out[once // n] = True
    out[once % n] = True
    return out


def scan_border(n: int, triangles: np.ndarray) -> np.ndarray:
    """(n,) bool: vertices with no scan on one side, on the border or used by no triangle."""
    t = np.asarray(triangles, np.int64)
    return border_vertices(n, t) | (np.bincount(t.ravel(), minlength=n) == 0)


class ScanSurface:
    """One frame's scan as a triangle mesh to measure distances to.

    Parameters
    ----------
    vertices : (n, 3), mm, in the frame of the fitted meshes
    triangles : (m, 3) int
    """

    def __init__(self, vertices: np.ndarray, triangles: np.ndarray) -> None:
        self.vertices = np.asarray(vertices, np.float64)
        self.triangles = np.asarray(triangles, np.int64).reshape(-1, 3)
        self.border = scan_border(len(self.vertices), self.triangles)
        self.tree = cKDTree(self.vertices)
        # incident triangles of each vertex as a CSR table: indptr[v]:indptr[v+1] into faces
        corner = self.triangles.ravel()
        order = np.argsort(corner, kind="stable")
        self.faces = order // 3
        count = np.bincount(corner, minlength=len(self.vertices))
        self.indptr = np.concatenate([[0], np.cumsum(count)])

    def distances(self, points: np.ndarray) -> np.ndarray:
        """Distance (m,) of each point (m, 3) to the scan's surface; NaN where the nearest
        scan vertex is on the border (no scan under the point) or the point is not finite."""
        p = np.asarray(points, np.float64).reshape(-1, 3)
        out = np.full(len(p), np.nan)
        finite = np.flatnonzero(np.isfinite(p).all(axis=1))
        if not len(finite) or not len(self.triangles):
            return out
        k = min(NEAREST, len(self.vertices))
        _, near = self.tree.query(p[finite], k=k)
        near = near.reshape(len(finite), k)
        keep = ~self.border[near[:, 0]]
        rows, near = finite[keep], near[keep]
        owner, faces = self._candidates(near)
        tri = self.vertices[self.triangles[faces]]
        d = point_triangle_distance(p[rows][owner], tri)
        best = np.full(len(rows), np.inf)
        np.minimum.at(best, owner, d)
        out[rows] = best
        return out

    def _candidates(self, near: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(owner row, triangle) pairs: the triangles incident to each row's nearest vertices."""
        start, stop = self.indptr[near], self.indptr[near + 1]
        counts = (stop - start).ravel()
        owner = np.repeat(np.repeat(np.arange(len(near)), near.shape[1]), counts)
        offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        faces = self.faces[np.repeat(start.ravel(), counts) + offsets]
        return owner, faces


def mesh_residuals(distances: np.ndarray) -> tuple[float, float, float]:
    """(median, 95th percentile, share measured) of one mesh's vertex distances (NaN: not
    measured); NaN figures when no vertex is."""
    measured = distances[np.isfinite(distances)]
    if not len(measured):
        return np.nan, np.nan, 0.0
    share = len(measured) / len(distances)
    return float(np.median(measured)), float(np.percentile(measured, 95)), float(share)


def frame_residuals(
    surfaces: Iterable[ScanSurface | None],
    coarse: np.ndarray,
    dense: np.ndarray,
    landmarks: np.ndarray | None = None,
    features: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Per-frame residuals of a fit against its scans (and landmarks), for the database.

    Parameters
    ----------
    surfaces : per frame its scan (None: the frame has none), consumed one at a time (a
        generator keeps one frame's search tree in memory)
    coarse, dense : (T, V, 3), (T, Vd, 3) fitted meshes, in the scans' frame
    landmarks : (T, L, 3) the landmarks given with the scans (NaN where missing), or None
    features : (L,) the dense vertices of the feature points (with `landmarks`)

    Returns
    -------
    dict of (T,) float32: ``{coarse,dense}_to_scan_{median,p95,on_scan}`` (mm, mm, share) and,
    with landmarks, ``landmarks_{median,max}`` (mm, landmark to its feature vertex); NaN
    where a frame has no scan or no landmark
    """
    n = len(dense)
    out = {f"{m}_to_scan_{s}": np.full(n, np.nan) for m in ("coarse", "dense") for s in MESH_NAMES}
    for t, surface in enumerate(surfaces):
        if surface is None:
            continue
        for name, mesh in (("coarse", coarse[t]), ("dense", dense[t])):
            figures = mesh_residuals(surface.distances(mesh))
            for stat, value in zip(MESH_NAMES, figures, strict=True):
                out[f"{name}_to_scan_{stat}"][t] = value
    if landmarks is not None and features is not None:
        d = np.linalg.norm(np.asarray(dense, np.float64)[:, features] - landmarks, axis=2)
        some = np.isfinite(d).any(axis=1)
        out["landmarks_median"] = np.full(n, np.nan)
        out["landmarks_max"] = np.full(n, np.nan)
        out["landmarks_median"][some] = np.nanmedian(d[some], axis=1)
        out["landmarks_max"][some] = np.nanmax(d[some], axis=1)
    return {k: v.astype(np.float32) for k, v in out.items()}
