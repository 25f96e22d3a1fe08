"""A smooth surface through one frame's range points, queried along camera rays.

The paper (Sec. 3.2): "The range points are first smoothed by radial basis functions
(RBF)".  The decoded points of a frame (:class:`gem3d.tools.decode.DecodedFrame`) are
dense along the ~27 stripe boundaries (one per field row, ~1 mm apart) and sparse across
them (~5 mm apart).  This module fits depth as a function of the viewing direction,

    ``z(q)``,  ``q = (X / Z, Y / Z) * z_ref``  (mm at the frame's median depth ``z_ref``),

the camera-frame ``Z`` of the surface on the (undistorted) ray through ``q``, so a
surface point is ``z(q) * (X / Z, Y / Z, 1)``.  ``q`` is metric and isotropic at the
face's depth whatever the field's pixel aspect (a field row is two frame rows) or lens
distortion, so one smoothing length serves both directions.

Fitting (:func:`fit_range_surface`):

1. the points are binned along their stripe boundary into *nodes*, one per
   ``node_spacing_mm`` of stripe (default 3 mm, ~3 rows): mean ``q``, **median** ``z``
   (robust to a stray point), so the RBF solves a ~1000-node system rather than a
   ~5000-point one; a node's smoothing is divided by its number of points;
2. a smoothing thin-plate-spline RBF (:class:`scipy.interpolate.RBFInterpolator`) through
   the nodes;
3. outliers: every point's residual ``z - z(q)``; points beyond
   ``max(outlier_k * 1.4826 * MAD, min_outlier_mm)`` are dropped, the nodes rebuilt from
   the inliers and the RBF refitted (``iterations`` times);
4. validity: a query is valid only within ``max_gap / 2`` stripe spacings of an inlier
   (default ``max_gap = 1.5``: a hole of up to 1.5 spacings is bridged, the surface is
   extrapolated at most 0.75 spacing beyond the outer stripes and stripe ends); the
   stripe spacing is the median distance between neighbouring points of a row.

Queries return NaN where the surface is not valid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import RBFInterpolator
from scipy.spatial import cKDTree

from .rig import PinholeIntrinsics

__all__ = ["RangeSurface", "RangeSurfaceParams", "fit_range_surface"]

_MAD_TO_SIGMA = 1.4826


@dataclass(frozen=True)
class RangeSurfaceParams:
    """Settings of the range surface fit.

    Attributes
    ----------
    smoothing : float
        RBF smoothing of a node made of one point (``RBFInterpolator``'s ``smoothing``,
        divided by the node's number of points); 0 interpolates the nodes.
    kernel : str
        RBF kernel (``RBFInterpolator``'s ``kernel``).
    neighbors : int or None
        None: one global RBF through all nodes (fast for ~1000 nodes and few queries);
        an int: local RBFs over that many nearest nodes (scales to more nodes).
    node_spacing_mm : float
        Length of stripe binned into one node, mm at the frame's median depth.
    outlier_k : float
        Points whose residual exceeds ``outlier_k`` robust standard deviations
        (``1.4826 * MAD``) are outliers.
    min_outlier_mm : float
        Floor of the outlier threshold, mm (noiseless data has a MAD near 0).
    iterations : int
        Reject-and-refit rounds (0: no outlier rejection).
    max_gap : float
        Largest hole bridged, in stripe spacings: queries farther than half of it from
        every inlier are invalid (NaN).
    """

    smoothing: float = 2.0
    kernel: str = "thin_plate_spline"
    neighbors: int | None = None
    node_spacing_mm: float = 3.0
    outlier_k: float = 4.0
    min_outlier_mm: float = 1.0
    iterations: int = 2
    max_gap: float = 1.5


@dataclass
class RangeSurface:
    """A frame's smoothed range surface, queried along camera rays.

    Attributes
    ----------
    intrinsics : PinholeIntrinsics
        The camera (field-0) intrinsics the pixel coordinates refer to.
    z_ref : float
        Reference depth scaling the ray coordinates to mm, mm.
    stripe_spacing_mm : float
        Median distance between neighbouring points of a row, mm at ``z_ref``.
    inliers : ndarray of shape (n,), bool
        The input points kept (False: outliers and non-finite points).
    residuals : ndarray of shape (n,), float64
        ``z - z(q)`` of every input point after the last fit, mm (NaN if non-finite).
    nodes : ndarray of shape (k, 2), float64
        RBF centres, ray coordinates ``q`` (mm at ``z_ref``).
    max_distance_mm : float
        Largest distance of a valid query from an inlier, mm at ``z_ref``.
    """

    intrinsics: PinholeIntrinsics
    z_ref: float
    stripe_spacing_mm: float
    inliers: np.ndarray
    residuals: np.ndarray
    nodes: np.ndarray
    max_distance_mm: float
    _rbf: RBFInterpolator
    _tree: cKDTree

    def depth_at(self, pixels: np.ndarray) -> np.ndarray:
        """Depth of the surface on the rays through pixels.

        Parameters
        ----------
        pixels : ndarray of shape (m, 2)
            Field-0 pixel coordinates ``(x, y)`` (distorted, as decoded).

        Returns
        -------
        ndarray of shape (m,), float64
            Camera-frame ``Z`` of the surface, mm; NaN where the surface is not valid.
        """
        return self.depth_on_rays(self.intrinsics.undistort_points(_as_2d(pixels, 2)))

    def point_at(self, pixels: np.ndarray) -> np.ndarray:
        """Surface points on the rays through pixels.

        Parameters
        ----------
        pixels : ndarray of shape (m, 2)
            Field-0 pixel coordinates ``(x, y)``.

        Returns
        -------
        ndarray of shape (m, 3), float64
            Camera-frame points, mm; NaN rows where the surface is not valid.
        """
        uv = self.intrinsics.undistort_points(_as_2d(pixels, 2))
        return _on_rays(uv, self.depth_on_rays(uv))

    def project_onto(self, points: np.ndarray) -> np.ndarray:
        """The surface point on each point's camera ray (e.g. mesh vertices).

        Parameters
        ----------
        points : ndarray of shape (m, 3)
            Camera-frame points, mm (``Z > 0``).

        Returns
        -------
        ndarray of shape (m, 3), float64
            The surface point seen through the same pixel, mm; NaN rows where the surface
            is not valid or ``Z <= 0``.
        """
        p = _as_2d(points, 3)
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = p[:, :2] / np.where(p[:, 2:] > 0, p[:, 2:], np.nan)
        return _on_rays(uv, self.depth_on_rays(uv))

    def depth_on_rays(self, uv: np.ndarray) -> np.ndarray:
        """Depth of the surface on rays given by their undistorted direction.

        Parameters
        ----------
        uv : ndarray of shape (m, 2)
            ``(X / Z, Y / Z)`` of the rays.

        Returns
        -------
        ndarray of shape (m,), float64
            Camera-frame ``Z``, mm; NaN where not valid.
        """
        q = _as_2d(uv, 2) * self.z_ref
        z = np.full(len(q), np.nan)
        ok = self.valid(q)
        if np.any(ok):
            z[ok] = self._rbf(q[ok])
        return z

    def valid(self, q: np.ndarray) -> np.ndarray:
        """Which ray coordinates are near enough to the data.

        Parameters
        ----------
        q : ndarray of shape (m, 2)
            Ray coordinates, mm at ``z_ref``.

        Returns
        -------
        ndarray of shape (m,), bool
        """
        q = _as_2d(q, 2)
        finite = np.all(np.isfinite(q), axis=1)
        ok = np.zeros(len(q), bool)
        if np.any(finite):
            d, _ = self._tree.query(q[finite], distance_upper_bound=self.max_distance_mm)
            ok[finite] = np.isfinite(d)
        return ok

    def depth_image(self, row_offset: float = 0.25) -> np.ndarray:
        """The surface's depth at every pixel centre of the field.

        Parameters
        ----------
        row_offset : float
            Field-0 ``y`` of row ``r`` is ``r + row_offset`` (0.25: the decoder's and the
            simulator's reference geometry).

        Returns
        -------
        ndarray of shape (H, W), float64
            Depth, mm; NaN where the surface is not valid.
        """
        h, w = self.intrinsics.height, self.intrinsics.width
        y, x = np.mgrid[0:h, 0:w]
        pixels = np.stack([x.ravel(), y.ravel() + row_offset], axis=1).astype(np.float64)
        return self.depth_at(pixels).reshape(h, w)


def fit_range_surface(
    points: np.ndarray,
    pixels: np.ndarray,
    intrinsics: PinholeIntrinsics,
    params: RangeSurfaceParams | None = None,
    boundary: np.ndarray | None = None,
) -> RangeSurface:
    """Fit a smooth, outlier-free surface to one frame's range points.

    Parameters
    ----------
    points : ndarray of shape (n, 3)
        Camera-frame range points, mm (``DecodedFrame.points``).
    pixels : ndarray of shape (n, 2)
        Their field-0 pixel coordinates ``(x, y)`` (``DecodedFrame.pixels``).
    intrinsics : PinholeIntrinsics
        Field-0 intrinsics (``rig.camera_field(0)``).
    params : RangeSurfaceParams, optional
    boundary : ndarray of shape (n,), int, optional
        Stripe boundary index of each point (``DecodedFrame.boundary``): nodes are then
        binned along each boundary; without it, in cells of a third of a stripe spacing.

    Returns
    -------
    RangeSurface

    Raises
    ------
    ValueError
        If the shapes disagree or fewer than 10 finite points are given.
    """
    params = params or RangeSurfaceParams()
    pts, px = _as_2d(points, 3), _as_2d(pixels, 2)
    if len(pts) != len(px) or (boundary is not None and len(boundary) != len(pts)):
        raise ValueError(f"points {pts.shape}, pixels {px.shape} and boundary disagree")
    inliers = np.all(np.isfinite(pts), axis=1) & np.all(np.isfinite(px), axis=1)
    inliers &= pts[:, 2] > 0
    if np.count_nonzero(inliers) < 10:
        raise ValueError(f"need at least 10 finite range points, got {np.count_nonzero(inliers)}")
    z = pts[:, 2]
    z_ref = float(np.median(z[inliers]))
    with np.errstate(divide="ignore", invalid="ignore"):
        q = pts[:, :2] / z[:, None] * z_ref  # the ray through the point, as decoded
    spacing = stripe_spacing(q[inliers], px[inliers, 1])
    keys = _bin_keys(q, boundary, params.node_spacing_mm, spacing)
    rbf, nodes = _fit_nodes(q, z, keys, inliers, params)
    residuals = _residuals(rbf, q, z)
    for _ in range(params.iterations):
        inliers = _robust_inliers(residuals, inliers, params)
        rbf, nodes = _fit_nodes(q, z, keys, inliers, params)
        residuals = _residuals(rbf, q, z)
    return RangeSurface(
        intrinsics=intrinsics,
        z_ref=z_ref,
        stripe_spacing_mm=spacing,
        inliers=inliers,
        residuals=residuals,
        nodes=nodes,
        max_distance_mm=0.5 * params.max_gap * spacing,
        _rbf=rbf,
        _tree=cKDTree(q[inliers]),
    )


def stripe_spacing(q: np.ndarray, rows: np.ndarray) -> float:
    """Median distance between neighbouring points of an image row.

    Parameters
    ----------
    q : ndarray of shape (n, 2)
        Ray coordinates, mm.
    rows : ndarray of shape (n,)
        Field-0 ``y`` of each point (points of one row share it up to rounding).

    Returns
    -------
    float
        mm; NaN-free (falls back to 5 mm, the paper's spacing, without row neighbours).
    """
    r = np.rint(rows).astype(np.int64)
    order = np.lexsort((q[:, 0], r))
    same_row = r[order][1:] == r[order][:-1]
    gaps = np.diff(q[order, 0])[same_row]
    gaps = gaps[gaps > 1e-6]
    return float(np.median(gaps)) if len(gaps) else 5.0


def _bin_keys(
    q: np.ndarray, boundary: np.ndarray | None, node_spacing: float, spacing: float
) -> np.ndarray:
    """Node id of every point: its boundary (or a column cell) and a length of stripe."""
    with np.errstate(invalid="ignore"):
        along = np.nan_to_num(np.floor(q[:, 1] / node_spacing)).astype(np.int64)
        if boundary is None:
            across = np.nan_to_num(np.floor(q[:, 0] / (spacing / 3.0))).astype(np.int64)
        else:
            across = np.asarray(boundary, dtype=np.int64)
    return across * 1_000_003 + along


def _fit_nodes(
    q: np.ndarray, z: np.ndarray, keys: np.ndarray, inliers: np.ndarray, params: RangeSurfaceParams
) -> tuple[RBFInterpolator, np.ndarray]:
    """Bin the inliers into nodes and fit the RBF through them."""
    nodes, depth, count = _nodes(q[inliers], z[inliers], keys[inliers])
    if len(nodes) < 3:
        raise ValueError(f"too few range points left to fit a surface ({len(nodes)} nodes)")
    neighbors = params.neighbors if params.neighbors and params.neighbors < len(nodes) else None
    rbf = RBFInterpolator(
        nodes,
        depth,
        neighbors=neighbors,
        smoothing=params.smoothing / count,
        kernel=params.kernel,
        degree=1,
    )
    return rbf, nodes


def _nodes(q: np.ndarray, z: np.ndarray, keys: np.ndarray):
    """Mean position, median depth and point count of every bin.

    Returns
    -------
    nodes : ndarray of shape (k, 2)
    depth : ndarray of shape (k,)
    count : ndarray of shape (k,)
    """
    ids, inverse, count = np.unique(keys, return_inverse=True, return_counts=True)
    nodes = np.stack(
        [np.bincount(inverse, q[:, d], len(ids)) / count for d in range(2)], axis=1
    )
    order = np.lexsort((z, inverse))
    start = np.concatenate([[0], np.cumsum(count)[:-1]])
    lo, hi = start + (count - 1) // 2, start + count // 2
    depth = 0.5 * (z[order[lo]] + z[order[hi]])
    return nodes, depth, count.astype(np.float64)


def _residuals(rbf: RBFInterpolator, q: np.ndarray, z: np.ndarray) -> np.ndarray:
    """``z - z(q)`` of the points that can be evaluated (finite), NaN elsewhere."""
    finite = np.all(np.isfinite(q), axis=1) & np.isfinite(z) & (z > 0)
    out = np.full(len(z), np.nan)
    out[finite] = z[finite] - rbf(q[finite])
    return out


def _robust_inliers(
    residuals: np.ndarray, inliers: np.ndarray, params: RangeSurfaceParams
) -> np.ndarray:
    """Points whose residual is within the robust threshold (of the current inliers)."""
    r = np.abs(residuals)
    scale = _MAD_TO_SIGMA * float(np.median(r[inliers]))
    threshold = max(params.outlier_k * scale, params.min_outlier_mm)
    with np.errstate(invalid="ignore"):
        return np.isfinite(r) & (r <= threshold)


def _on_rays(uv: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Points ``z * (u, v, 1)``, (m, 3)."""
    return np.concatenate([uv * z[:, None], z[:, None]], axis=1)


def _as_2d(a: np.ndarray, width: int) -> np.ndarray:
    """``a`` as a float64 array of shape (m, width)."""
    return np.asarray(a, dtype=np.float64).reshape(-1, width)
