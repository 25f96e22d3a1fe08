"""Vertices hidden behind the face itself, whose camera rays meet another part of it first.

A range surface matched along camera rays draws each vertex facing the camera onto the
surface point its ray meets first. Behind a part of the face that stands in front of it (a
disgust's upper lip raised and pushed forward over the lower lip's rim) that point is the
other part's skin, and the pull drags the hidden vertex onto it: development quick seed
202's S02_disgust had the lower lip's rim 6.6 mm in front of the lip, on the upper lip. Such
a point lies in front of the vertex, and the mesh's vertex nearest to it lies beyond the
vertex's two rings of neighbours and nearer to it than the vertex itself, by a margin: the
point is that other part's, and the vertex gets no pull there.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree


def near_vertices(laplacian: sp.spmatrix) -> np.ndarray:
    """Each vertex's neighbours up to two edges away, itself included: (n, n) bool, from
    the mesh's graph Laplacian (n, n)."""
    one = ((abs(laplacian) + sp.identity(laplacian.shape[0])) != 0).astype(np.int32)
    return (one @ one).toarray() != 0


def hidden(
    vertices: np.ndarray, feet: np.ndarray, near: np.ndarray, margin_mm: float
) -> np.ndarray:
    """The vertices (V,) bool whose surface points `feet` (V, 3), met along their camera
    rays from the origin (NaN rows: none), lie in front of them and whose nearest vertex is
    outside their `near` neighbours (`near_vertices`, (V, V)) and more than `margin_mm`
    nearer to them than they are themselves."""
    out = np.zeros(len(vertices), bool)
    found = np.flatnonzero(np.isfinite(feet).all(axis=1))
    if not len(found):
        return out
    x, foot = vertices[found], feet[found]
    nearest_mm, nearest = cKDTree(vertices).query(foot)
    own_mm = np.linalg.norm(foot - x, axis=1)
    in_front = np.linalg.norm(foot, axis=1) < np.linalg.norm(x, axis=1)
    elsewhere = ~near[found, nearest]
    out[found] = in_front & elsewhere & (nearest_mm < own_mm - margin_mm)
    return out
