"""A smooth surface through one frame's range points, queried along camera rays.

The paper (Sec. 3.2): "The range points are first smoothed by radial basis functions
(RBF)".  The decoded points of a frame (:class:`gem3d.tools.capture.decode.DecodedFrame`) are
dense along the ~27 stripe boundaries (one per field row, ~1 mm apart) and sparse across
them (~5 mm apart).  This module fits depth as a function of the viewing direction,

    ``z(q)``,  ``q = (X / Z, Y / Z) * z_ref``  (mm at the frame's median depth ``z_ref``),

the camera-frame ``Z`` of the surface on the (undistorted) ray through ``q``, so a
surface point is ``z(q) * (X / Z, Y / Z, 1)``.  ``q`` is metric and isotropic at the
face's depth whatever the field's pixel aspect (a field row is two frame rows) or lens
distortion, so one smoothing length serves both directions.

Fitting (:func:`fit_range_surface`):

1. outliers: every point's depth is compared with a robust local line through its
   neighbours along its stripe (:func:`along_stripe_residuals`, the median of the lines
   through 10 pairs of neighbours); points beyond
   ``max(outlier_k * 1.4826 * MAD, min_outlier_mm)`` are dropped, as are fragments of
   fewer than 4 points (which cannot be checked);
2. the inliers are binned along their stripe boundary into *nodes*, one per
   ``node_spacing_mm`` of stripe (default 5 mm, about the stripe spacing; longer if
   needed to keep ``max_nodes``): mean ``q``, **median** ``z``, so the RBF solves an
   ~800-node system rather than a ~5000-point one; a node's smoothing is divided by its
   number of points;
3. a smoothing thin-plate-spline RBF (:class:`scipy.interpolate.RBFInterpolator`, linear
   polynomial) through the nodes;
4. validity: a query is valid between inliers to its left and right (within half a
   spacing of its row) at most ``max_gap`` stripe spacings apart (default 1.5: one
   missing stripe is bridged, two are not), and within ``max_extrapolation`` spacings
   (default 0.5) of an inlier elsewhere: beyond the outer stripes and the stripe ends,
   where the surface turns away and extrapolation is poor; the stripe spacing is the
   median distance between neighbouring points of a row.

Queries return NaN where the surface is not valid.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.interpolate import RBFInterpolator
from scipy.spatial import cKDTree

from gem3d.tools.capture.rig import PinholeIntrinsics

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
    max_nodes : int
        The node spacing grows as needed to keep at most this many nodes (the global
        RBF's cost grows with the cube of their number: ~25 ms for 800).
    outlier_k : float
        Points whose residual exceeds ``outlier_k`` robust standard deviations
        (``1.4826 * MAD``) are outliers.
    min_outlier_mm : float
        Floor of the outlier threshold, mm (noiseless data has a MAD near 0).
    reject_outliers : bool
        Reject points far from the local line along their stripe (else keep all).
    max_gap : float
        Largest hole bridged, in stripe spacings: a query with inliers to its left and
        right (within half a spacing of its row) at most this far apart is valid.
    max_extrapolation : float
        Otherwise a query is valid only this close to an inlier, in stripe spacings
        (beyond the outer stripes and the stripe ends, where the surface often turns
        away and extrapolation is poor).
    """

    smoothing: float = 2.0
    kernel: str = "thin_plate_spline"
    neighbors: int | None = None
    node_spacing_mm: float = 5.0
    max_nodes: int = 800
    outlier_k: float = 4.0
    min_outlier_mm: float = 1.0
    reject_outliers: bool = True
    max_gap: float = 1.5
    max_extrapolation: float = 0.5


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
        Depth of every input point minus the robust local line along its stripe
        (:func:`along_stripe_residuals`), mm; NaN where it could not be checked.
    nodes : ndarray of shape (k, 2), float64
        RBF centres, ray coordinates ``q`` (mm at ``z_ref``).
    node_counts : ndarray of shape (k,), float64
        Each node's number of points.
    params : RangeSurfaceParams
        The settings it was fitted with.
    max_gap_mm, max_extrapolation_mm : float
        :class:`RangeSurfaceParams`' ``max_gap`` and ``max_extrapolation`` in mm at
        ``z_ref``.
    """

    intrinsics: PinholeIntrinsics
    z_ref: float
    stripe_spacing_mm: float
    inliers: np.ndarray
    residuals: np.ndarray
    nodes: np.ndarray
    node_counts: np.ndarray
    params: RangeSurfaceParams
    max_gap_mm: float
    max_extrapolation_mm: float
    _rbf: RBFInterpolator
    _tree: cKDTree
    along_rays: ClassVar[bool] = True  # queried along camera rays (see `register.Surface`)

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
        return met_on_rays(points, self.depth_on_rays)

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
            near = self._near(q[finite])
            near[~near] = self._between(q[finite][~near])
            ok[finite] = near
        return ok

    def _near(self, q: np.ndarray) -> np.ndarray:
        """Within ``max_extrapolation_mm`` of an inlier, (m,) bool."""
        d, _ = self._tree.query(q, distance_upper_bound=self.max_extrapolation_mm)
        return np.isfinite(d)

    def _between(self, q: np.ndarray, k: int = 32) -> np.ndarray:
        """Inliers on both sides along the row (within half a spacing of it), at most
        ``max_gap_mm`` apart, (m,) bool."""
        d, idx = self._tree.query(q, k=k, distance_upper_bound=self.max_gap_mm)
        found = np.isfinite(d)
        data = self._tree.data[np.minimum(idx, self._tree.n - 1)]
        dx = data[..., 0] - q[:, None, 0]
        in_row = found & (np.abs(data[..., 1] - q[:, None, 1]) <= 0.5 * self.stripe_spacing_mm)
        left = np.min(np.where(in_row & (dx <= 0), -dx, np.inf), axis=1)
        right = np.min(np.where(in_row & (dx >= 0), dx, np.inf), axis=1)
        return left + right <= self.max_gap_mm

    def depth_image(self, row_offset: float = 0.25, step: int = 1) -> np.ndarray:
        """The surface's depth at every pixel centre of the field.

        Parameters
        ----------
        row_offset : float
            Field-0 ``y`` of row ``r`` is ``r + row_offset`` (0.25: the decoder's and the
            simulator's reference geometry).
        step : int
            1: the RBF at every valid pixel (exact, ~1 s for a face on this machine);
            ``step > 1``: the RBF every ``step`` columns and ``ceil(step / 2)`` rows (a
            field row is two frame rows), bilinear in between, and exact where a grid
            corner is invalid.

        Returns
        -------
        ndarray of shape (H, W), float64
            Depth, mm; NaN where the surface is not valid.
        """
        h, w = self.intrinsics.height, self.intrinsics.width
        y, x = np.mgrid[0:h, 0:w]
        pixels = np.stack([x.ravel(), y.ravel() + row_offset], axis=1).astype(np.float64)
        uv = self.intrinsics.undistort_points(pixels)
        ok = self.valid(uv * self.z_ref)
        z = np.full(len(pixels), np.nan)
        if step > 1 and np.any(ok):
            z[ok] = self._coarse_depth(pixels[ok], row_offset, step, -(-step // 2))
        unfilled = ok & np.isnan(z)
        if np.any(unfilled):
            z[unfilled] = self._rbf(uv[unfilled] * self.z_ref)
        return z.reshape(h, w)

    def _coarse_depth(self, pixels: np.ndarray, row_offset: float, sx: int, sy: int):
        """Bilinear depth from the RBF on a grid of ``sx`` by ``sy`` pixels (NaN near gaps)."""
        h, w = self.intrinsics.height, self.intrinsics.width
        gx, gy = np.arange(0, w + sx, sx), np.arange(0, h + sy, sy)
        xx, yy = np.meshgrid(gx, gy + row_offset)
        grid = np.stack([xx.ravel(), yy.ravel()], axis=1).astype(np.float64)
        q = self.intrinsics.undistort_points(grid) * self.z_ref
        reach = max(self.max_gap_mm, self.max_extrapolation_mm) + 2.0 * sx
        near, _ = self._tree.query(q, distance_upper_bound=reach)
        zg = np.full(len(q), np.nan)
        zg[np.isfinite(near)] = self._rbf(q[np.isfinite(near)])
        zg = zg.reshape(len(gy), len(gx))
        fx, fy = pixels[:, 0] / sx, (pixels[:, 1] - row_offset) / sy
        i, j = np.floor(fy).astype(np.int64), np.floor(fx).astype(np.int64)
        a, b = fx - j, fy - i
        top = (1 - a) * zg[i, j] + a * zg[i, j + 1]
        bottom = (1 - a) * zg[i + 1, j] + a * zg[i + 1, j + 1]
        return (1 - b) * top + b * bottom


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
        Stripe boundary index of each point (``DecodedFrame.boundary``): outliers are
        checked and nodes binned along each boundary.  Without it, columns a third of a
        stripe spacing wide stand in for the stripes (cruder: slanted stripes break up
        into short fragments, which are dropped).

    Returns
    -------
    RangeSurface

    Raises
    ------
    ValueError
        If the shapes disagree, fewer than 10 finite points are given or fewer than 3
        nodes remain after outlier rejection.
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
    stripe = _stripe_ids(q, boundary, spacing)
    residuals = along_stripe_residuals(q[:, 1], z, stripe, inliers)
    if params.reject_outliers:
        inliers = _robust_inliers(residuals, inliers, params)
    keys = _node_keys(q[:, 1], stripe, inliers, params)
    rbf, nodes, count = _fit_nodes(q, z, keys, inliers, params)
    return RangeSurface(
        intrinsics=intrinsics,
        z_ref=z_ref,
        stripe_spacing_mm=spacing,
        inliers=inliers,
        residuals=residuals,
        nodes=nodes,
        node_counts=count,
        params=params,
        max_gap_mm=params.max_gap * spacing,
        max_extrapolation_mm=params.max_extrapolation * spacing,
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


def _stripe_ids(q: np.ndarray, boundary: np.ndarray | None, spacing: float) -> np.ndarray:
    """Stripe of every point: its boundary index, else a column cell of a third of a spacing."""
    if boundary is not None:
        return np.asarray(boundary, dtype=np.int64)
    with np.errstate(invalid="ignore"):
        return np.nan_to_num(np.floor(q[:, 0] / (spacing / 3.0))).astype(np.int64)


def _node_keys(
    y: np.ndarray, stripe: np.ndarray, inliers: np.ndarray, params: RangeSurfaceParams
) -> np.ndarray:
    """Node of every point: its stripe and a length of it, at most ``max_nodes`` nodes."""
    spacing = params.node_spacing_mm
    for _ in range(8):
        with np.errstate(invalid="ignore"):
            along = np.nan_to_num(np.floor(y / spacing)).astype(np.int64)
        keys = stripe * 1_000_003 + along
        n = len(np.unique(keys[inliers]))
        if n <= params.max_nodes:
            break
        spacing *= 1.05 * n / params.max_nodes
    return keys


#: Pairs of neighbours (offsets along the stripe) whose line predicts a point's depth.
_PAIRS = ((-2, -1), (-3, -1), (-3, -2), (1, 2), (1, 3), (2, 3), (-1, 1), (-2, 2), (-1, 2),
          (-2, 1))  # fmt: skip


def along_stripe_residuals(
    y: np.ndarray, z: np.ndarray, stripe: np.ndarray, usable: np.ndarray, max_span: float = 8.0
) -> np.ndarray:
    """Each point's depth minus a robust local line through its stripe neighbours.

    The prediction is the median over pairs of neighbours (up to 3 on either side along
    the stripe, within ``max_span`` of the point) of the line through the pair, at the
    point: a linear stripe is predicted exactly, and one bad neighbour spoils only 4 of
    the 10 pairs.

    Parameters
    ----------
    y : ndarray of shape (n,)
        Position along the stripe (ray coordinate ``q_y``), mm.
    z : ndarray of shape (n,)
        Depth, mm.
    stripe : ndarray of shape (n,), int
        Stripe (boundary) of every point.
    usable : ndarray of shape (n,), bool
        Points that may be used (others get NaN and predict nothing).
    max_span : float
        Farthest neighbour used, mm along the stripe.

    Returns
    -------
    ndarray of shape (n,), float64
        Residual, mm; NaN for unusable points and points with fewer than 3 pairs (a
        stripe fragment of fewer than 4 points).
    """
    idx = np.flatnonzero(usable)
    order = idx[np.lexsort((y[idx], stripe[idx]))]
    ys, zs, ss = y[order], z[order], stripe[order]
    n = len(order)
    i = np.arange(n)
    predictions = np.full((n, len(_PAIRS)), np.nan)
    for k, (a, b) in enumerate(_PAIRS):
        ia, ib = np.clip(i + a, 0, n - 1), np.clip(i + b, 0, n - 1)
        ok = (i + a >= 0) & (i + b < n) & (i + a < n) & (i + b >= 0)
        ok &= (ss[ia] == ss) & (ss[ib] == ss)
        ok &= (np.abs(ys[ia] - ys) <= max_span) & (np.abs(ys[ib] - ys) <= max_span)
        dy = ys[ib] - ys[ia]
        ok &= np.abs(dy) > 1e-9
        with np.errstate(divide="ignore", invalid="ignore"):
            line = zs[ia] + (zs[ib] - zs[ia]) * (ys - ys[ia]) / dy
        predictions[ok, k] = line[ok]
    enough = np.count_nonzero(np.isfinite(predictions), axis=1) >= 3
    out = np.full(len(z), np.nan)
    with np.errstate(all="ignore"):
        predicted = np.nanmedian(predictions[enough], axis=1)
    out[order[enough]] = zs[enough] - predicted
    return out


def _fit_nodes(
    q: np.ndarray, z: np.ndarray, keys: np.ndarray, inliers: np.ndarray, params: RangeSurfaceParams
) -> tuple[RBFInterpolator, np.ndarray, np.ndarray]:
    """Bin the inliers into nodes and fit the RBF through them (and the nodes' point counts)."""
    nodes, depth, count = _nodes(q[inliers], z[inliers], keys[inliers])
    if len(nodes) < 3:
        raise ValueError(f"too few range points left to fit a surface ({len(nodes)} nodes)")
    return node_rbf(nodes, depth, count, params), nodes, count


def node_rbf(
    nodes: np.ndarray, depth: np.ndarray, count: np.ndarray, params: RangeSurfaceParams
) -> RBFInterpolator:
    """The smoothing RBF through nodes (k, 2) at depths (k,), each made of `count` points."""
    neighbors = params.neighbors if params.neighbors and params.neighbors < len(nodes) else None
    return RBFInterpolator(
        nodes,
        depth,
        neighbors=neighbors,
        smoothing=params.smoothing / count,
        kernel=params.kernel,
        degree=1,
    )


def _nodes(q: np.ndarray, z: np.ndarray, keys: np.ndarray):
    """Mean position, median depth and point count of every bin.

    Returns
    -------
    nodes : ndarray of shape (k, 2)
    depth : ndarray of shape (k,)
    count : ndarray of shape (k,)
    """
    ids, inverse, count = np.unique(keys, return_inverse=True, return_counts=True)
    nodes = np.stack([np.bincount(inverse, q[:, d], len(ids)) / count for d in range(2)], axis=1)
    order = np.lexsort((z, inverse))
    start = np.concatenate([[0], np.cumsum(count)[:-1]])
    lo, hi = start + (count - 1) // 2, start + count // 2
    depth = 0.5 * (z[order[lo]] + z[order[hi]])
    return nodes, depth, count.astype(np.float64)


def _robust_inliers(
    residuals: np.ndarray, inliers: np.ndarray, params: RangeSurfaceParams
) -> np.ndarray:
    """Points whose residual is within the robust threshold (of the current inliers)."""
    r = np.abs(residuals)
    judged = inliers & np.isfinite(r)
    scale = _MAD_TO_SIGMA * float(np.median(r[judged])) if np.any(judged) else 0.0
    threshold = max(params.outlier_k * scale, params.min_outlier_mm)
    with np.errstate(invalid="ignore"):
        return inliers & np.isfinite(r) & (r <= threshold)


def met_on_rays(
    points: np.ndarray, depth_on_rays: Callable[[np.ndarray], np.ndarray]
) -> np.ndarray:
    """The point (m, 3) on each point's camera ray (points (m, 3), camera frame) at the depth
    `depth_on_rays` gives that ray ((X / Z, Y / Z) (m, 2) -> Z (m,)); NaN rows where it gives
    none or ``Z <= 0``."""
    p = _as_2d(points, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = p[:, :2] / np.where(p[:, 2:] > 0, p[:, 2:], np.nan)
    return _on_rays(uv, depth_on_rays(uv))


def _on_rays(uv: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Points ``z * (u, v, 1)``, (m, 3)."""
    return np.concatenate([uv * z[:, None], z[:, None]], axis=1)


def _as_2d(a: np.ndarray, width: int) -> np.ndarray:
    """``a`` as a float64 array of shape (m, width)."""
    return np.asarray(a, dtype=np.float64).reshape(-1, width)
