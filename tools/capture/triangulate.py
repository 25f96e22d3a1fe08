"""Depth by ray-plane intersection: camera rays against projector stripe-boundary planes.

A stripe boundary at projector column ``x_p`` is the plane through the
projector centre that contains every projector ray of that column.  In the
projector frame, without distortion, it is ``X - u Z = 0`` with
``u = (x_p - cx) / fx``; in the camera frame (``X_cam = R X_proj + t``) its
normal is ``n = R (1, 0, -u)`` and it passes through ``t``.

Projector distortion: when the projector has none (the default rig) the plane
is exact.  Otherwise the back-projected column is a slightly curved surface;
:func:`boundary_planes` then returns the least-squares plane through the
projector centre and the undistorted rays of points sampled along the whole
column (exact at zero distortion, a first-order approximation otherwise; no
per-point refinement is done).  Camera distortion is handled exactly: pixels
are undistorted to rays before intersection.

Planes are ``(a, b, c, d)`` with unit normal, ``a X + b Y + c Z + d = 0``.
"""

from __future__ import annotations

import numpy as np

from .rig import PinholeIntrinsics, Rig

__all__ = ["boundary_planes", "camera_rays", "intersect", "triangulate"]


def boundary_planes(rig: Rig, columns: np.ndarray, n_samples: int = 17) -> np.ndarray:
    """Camera-frame planes of projector columns.

    Parameters
    ----------
    rig : Rig
        Calibrated rig.
    columns : array_like, (n,)
        Projector x coordinates (pixels, integer values at pixel centres; a
        boundary lies at :meth:`Rig.boundary_column`).
    n_samples : int
        Points sampled along the column to fit the plane when the projector
        has distortion (ignored otherwise).

    Returns
    -------
    ndarray, (n, 4)
        Plane coefficients ``(a, b, c, d)``, ``|(a, b, c)| = 1``.
    """
    x = np.asarray(columns, dtype=np.float64).reshape(-1)
    proj = rig.projector
    if not proj.has_distortion:
        u = (x - proj.cx) / proj.fx
        normals = np.stack([np.ones_like(u), np.zeros_like(u), -u], axis=-1)
    else:
        rows = np.linspace(-0.5, proj.height - 0.5, n_samples)
        pixels = np.stack(np.broadcast_arrays(x[:, None], rows[None, :]), axis=-1)  # (n, m, 2)
        rays = proj.pixel_directions(pixels)
        # normal = right singular vector of the smallest singular value of each (m, 3) stack
        normals = np.linalg.svd(rays)[2][:, -1, :]
        normals *= np.sign(normals[:, :1])  # same orientation as the exact case (+x)
    normals = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    normals_cam = normals @ rig.R.T
    d = -normals_cam @ rig.t
    return np.concatenate([normals_cam, d[:, None]], axis=-1)


def camera_rays(intrinsics: PinholeIntrinsics, pixels: np.ndarray) -> np.ndarray:
    """Undistorted camera rays ``(x, y, 1)`` through pixels.

    Parameters
    ----------
    intrinsics : PinholeIntrinsics
        Frame or field intrinsics matching the pixel coordinates.
    pixels : array_like, (..., 2)

    Returns
    -------
    ndarray, (..., 3)
    """
    return intrinsics.pixel_rays(pixels)


def intersect(rays: np.ndarray, planes: np.ndarray, min_sin: float = 1e-3) -> np.ndarray:
    """Intersect rays from the camera centre with planes.

    Parameters
    ----------
    rays : array_like, (..., 3)
        Ray directions from the camera centre (any length).
    planes : array_like, (..., 4)
        Planes ``(a, b, c, d)`` (broadcast against ``rays``).
    min_sin : float
        Rays whose angle to the plane has ``sin < min_sin`` count as parallel.

    Returns
    -------
    ndarray, (..., 3)
        Points in mm, camera frame; NaN where the ray is (nearly) parallel to
        the plane or the point lies behind the camera (``Z <= 0``).
    """
    r = np.asarray(rays, dtype=np.float64)
    p = np.asarray(planes, dtype=np.float64)
    normal, d = p[..., :3], p[..., 3]
    denom = np.sum(normal * r, axis=-1)
    scale = np.linalg.norm(normal, axis=-1) * np.linalg.norm(r, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = -d / denom
        points = lam[..., None] * r
        bad = ~(np.abs(denom) >= min_sin * scale) | ~(lam > 0) | ~(points[..., 2] > 0)
    return np.where(bad[..., None], np.nan, points)


def triangulate(
    rig: Rig,
    pixels: np.ndarray,
    columns: np.ndarray,
    parity: int | None = None,
    min_sin: float = 1e-3,
) -> np.ndarray:
    """Points from camera pixels and the projector columns seen there.

    Parameters
    ----------
    rig : Rig
    pixels : array_like, (n, 2)
        Camera pixel coordinates: of the full frame if ``parity`` is None, else
        of field ``parity`` (see :meth:`PinholeIntrinsics.field`).
    columns : array_like, (n,)
        Projector x coordinate at each pixel (e.g. ``rig.boundary_column(index)``).
    parity : int or None
        Field parity of the pixel coordinates, None for frame coordinates.
    min_sin : float
        See :func:`intersect`.

    Returns
    -------
    ndarray, (n, 3)
        Camera-frame points in mm, NaN where not defined.
    """
    intrinsics = rig.camera if parity is None else rig.camera_field(parity)
    rays = camera_rays(intrinsics, np.asarray(pixels, dtype=np.float64).reshape(-1, 2))
    return intersect(rays, boundary_planes(rig, columns), min_sin)
