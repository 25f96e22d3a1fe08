"""Camera/projector rig of the structured-light scanner: intrinsics, extrinsics, stripe code.

Conventions
-----------
- Millimetres; camera frame right-handed, OpenCV style (x right, y down, +z
  into the scene); the projector frame likewise.
- Pixel coordinates have integer values at pixel centres (OpenCV).
- Extrinsics map projector to camera: ``X_cam = R @ X_proj + t``; the
  projector centre in the camera frame is ``t``.
- Lens distortion is OpenCV's 5-coefficient model ``(k1, k2, p1, p2, k3)``.
- NTSC fields: the camera delivers 640x480 interlaced frames; each 640x240
  field holds every other frame row.  Field ``parity`` p (0 or 1) row ``r``
  is frame row ``2 r + p``: field 0 holds frame rows 0, 2, 4, ..., field 1
  rows 1, 3, 5, ....  The relation is applied to continuous coordinates, so
  ``y_frame = 2 y_field + p``, ``fy_field = fy / 2`` and
  ``cy_field = (cy - p) / 2``; x, fx, cx and the distortion are unchanged.
  Which field is exposed first in time is a property of the capture, not of
  this module.

Default rig (:func:`default_rig`)
---------------------------------
Camera 640x480, fx = fy = 1500 px (horizontal field of view 24 deg): at
700 mm a frame covers 299 x 224 mm (256 x 192 mm at 600 mm, enough for a face
of about 150 x 190 mm), a field row is 0.93 mm (10.7 rows/cm; the paper
reports 12).  Projector 1024x768, fx = fy = 1792 px, 250 mm to the right of
the camera (+x), both aimed at the point (0, 0, 700) mm of the camera frame
(projector yaw 19.65 deg, range 743 mm).  Stripes are 12 projector px wide
(4.98 mm across the beam at 743 mm, about 5.3 mm on a fronto-parallel face),
so a 150 mm wide face at 700 mm receives 28.4 stripes (31.9 at 600 mm,
25.6 at 800 mm).  The (6,2) code's window is stripes 408..492: 85 full
stripes fill projector columns 0..1019 (the last 4 columns are black), so the
window's boundaries 408..491 lie at projector x = 11.5 .. 1007.5.  No lens
distortion in the default.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gem3d.tools.face.render import Camera

from .bcsl import BCSLCode, CodeWindow, bcsl_code

__all__ = [
    "PinholeIntrinsics",
    "Rig",
    "default_rig",
    "look_at_rotation",
]


@dataclass(frozen=True)
class PinholeIntrinsics:
    """Pinhole intrinsics with OpenCV's 5-coefficient distortion.

    Attributes
    ----------
    fx, fy, cx, cy : float
        Focal lengths and principal point, pixels.
    width, height : int
        Image size, pixels.
    k1, k2, p1, p2, k3 : float
        Radial (k1, k2, k3) and tangential (p1, p2) distortion.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    k3: float = 0.0

    @property
    def matrix(self) -> np.ndarray:
        """ndarray, (3, 3): the camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def dist_coeffs(self) -> np.ndarray:
        """ndarray, (5,): ``(k1, k2, p1, p2, k3)``."""
        return np.array([self.k1, self.k2, self.p1, self.p2, self.k3])

    @property
    def has_distortion(self) -> bool:
        """True if any distortion coefficient is non-zero."""
        return bool(np.any(self.dist_coeffs != 0.0))

    @classmethod
    def from_matrix(
        cls, matrix: np.ndarray, width: int, height: int, dist_coeffs: np.ndarray | None = None
    ) -> PinholeIntrinsics:
        """Build from K (3, 3) and up to 5 distortion coefficients (missing ones are 0)."""
        k = np.asarray(matrix, dtype=np.float64)
        if k.shape != (3, 3):
            raise ValueError(f"camera matrix must be 3x3, got shape {k.shape}")
        if abs(k[0, 1]) > 1e-9 * abs(k[0, 0]) or np.any(k[2] != [0.0, 0.0, 1.0]) or k[1, 0] != 0:
            raise ValueError(f"camera matrix must be [[fx,0,cx],[0,fy,cy],[0,0,1]], got {k}")
        d = np.zeros(5)
        if dist_coeffs is not None:
            given = np.asarray(dist_coeffs, dtype=np.float64).ravel()
            if len(given) > 5 and np.any(given[5:] != 0.0):
                raise ValueError(
                    f"only the 5-coefficient distortion model is supported, got {len(given)} "
                    "coefficients with non-zero rational/prism/tilt terms"
                )
            d[: min(5, len(given))] = given[:5]
        return cls(
            float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]),
            int(width), int(height), *map(float, d),
        )  # fmt: skip

    def field(self, parity: int) -> PinholeIntrinsics:
        """Intrinsics of one interlaced field (row ``r`` is frame row ``2 r + parity``).

        Parameters
        ----------
        parity : int
            0 for the field of even frame rows, 1 for odd rows.

        Returns
        -------
        PinholeIntrinsics
            ``height // 2`` rows, ``fy / 2``, ``cy' = (cy - parity) / 2``.
        """
        if parity not in (0, 1):
            raise ValueError(f"field parity must be 0 or 1, got {parity}")
        return PinholeIntrinsics(
            self.fx, self.fy / 2.0, self.cx, (self.cy - parity) / 2.0,
            self.width, self.height // 2, self.k1, self.k2, self.p1, self.p2, self.k3,
        )  # fmt: skip

    def distort(self, xy: np.ndarray) -> np.ndarray:
        """Apply the distortion to normalised coordinates.

        Parameters
        ----------
        xy : ndarray, (..., 2)
            Ideal normalised coordinates ``(X/Z, Y/Z)``.

        Returns
        -------
        ndarray, (..., 2)
            Distorted normalised coordinates.
        """
        xy = np.asarray(xy, dtype=np.float64)
        x, y = xy[..., 0], xy[..., 1]
        r2 = x * x + y * y
        radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3))
        xd = x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x)
        yd = y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y
        return np.stack([xd, yd], axis=-1)

    def project(self, points: np.ndarray) -> np.ndarray:
        """Project points of this device's frame to pixels, with distortion.

        Parameters
        ----------
        points : ndarray, (..., 3)
            Points in mm in the device frame.

        Returns
        -------
        ndarray, (..., 2)
            Pixel coordinates; NaN for points with ``Z <= 0``.
        """
        p = np.asarray(points, dtype=np.float64)
        z = p[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = p[..., :2] / np.where(z > 0, z, np.nan)[..., None]
        xd = self.distort(xy)
        return np.stack([self.fx * xd[..., 0] + self.cx, self.fy * xd[..., 1] + self.cy], axis=-1)

    def undistort_points(
        self, pixels: np.ndarray, max_iter: int = 100, eps: float = 1e-14
    ) -> np.ndarray:
        """Normalised ideal coordinates of pixels (inverse of :meth:`project` up to depth).

        OpenCV's ``undistortPoints`` fixed-point iteration
        ``x <- (x_d - tangential(x)) / radial(x)``, run until the update is below
        ``eps`` (normalised units) or ``max_iter`` iterations.

        Parameters
        ----------
        pixels : ndarray, (..., 2)
            Distorted pixel coordinates.
        max_iter : int
            Iteration cap.
        eps : float
            Convergence threshold on the largest update.

        Returns
        -------
        ndarray, (..., 2)
            ``(X/Z, Y/Z)`` of the rays through the pixels.
        """
        px = np.asarray(pixels, dtype=np.float64)
        xd = np.stack([(px[..., 0] - self.cx) / self.fx, (px[..., 1] - self.cy) / self.fy], -1)
        if not self.has_distortion:
            return xd
        x, y = xd[..., 0].copy(), xd[..., 1].copy()
        for _ in range(max_iter):
            r2 = x * x + y * y
            icdist = 1.0 / (1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3)))
            dx = 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x)
            dy = self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y
            x_new = (xd[..., 0] - dx) * icdist
            y_new = (xd[..., 1] - dy) * icdist
            step = np.nanmax(np.abs(np.stack([x_new - x, y_new - y])), initial=0.0)
            x, y = x_new, y_new
            if step < eps:
                break
        return np.stack([x, y], axis=-1)

    def pixel_rays(self, pixels: np.ndarray) -> np.ndarray:
        """Rays ``(x, y, 1)`` through pixels (undistorted), device frame.

        Parameters
        ----------
        pixels : ndarray, (..., 2)

        Returns
        -------
        ndarray, (..., 3)
        """
        xy = self.undistort_points(pixels)
        return np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], axis=-1)

    def pixel_directions(self, pixels: np.ndarray) -> np.ndarray:
        """Unit directions (..., 3) of the rays through pixels (..., 2), device frame."""
        rays = self.pixel_rays(pixels)
        return rays / np.linalg.norm(rays, axis=-1, keepdims=True)


def look_at_rotation(center: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Rotation whose z axis points from ``center`` to ``target``, y axis as close to +y.

    Parameters
    ----------
    center, target : ndarray, (3,)
        Device centre and aim point in the reference frame.

    Returns
    -------
    ndarray, (3, 3)
        Columns are the device's x, y, z axes in the reference frame (device to
        reference rotation, ``X_ref = R X_dev + center``).
    """
    z = np.asarray(target, dtype=np.float64) - np.asarray(center, dtype=np.float64)
    z /= np.linalg.norm(z)
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


@dataclass
class Rig:
    """Camera/projector rig and stripe-code parameters.

    Attributes
    ----------
    camera : PinholeIntrinsics
        Full NTSC frame intrinsics (640x480); see :meth:`camera_field`.
    projector : PinholeIntrinsics
        Projector intrinsics (e.g. 1024x768).
    R : ndarray, (3, 3)
        Projector-to-camera rotation, ``X_cam = R X_proj + t``.
    t : ndarray, (3,)
        Projector centre in the camera frame, mm.
    n_colors, n_patterns : int
        (b, s) of the BCSL code.
    window_start, window_count : int
        Projected window of the code: stripes ``window_start ..
        window_start + window_count - 1``, the first at projector column 0.
    stripe_width_px : float
        Stripe width in projector pixels.
    """

    camera: PinholeIntrinsics
    projector: PinholeIntrinsics
    R: np.ndarray
    t: np.ndarray
    n_colors: int = 6
    n_patterns: int = 2
    window_start: int = 408
    window_count: int = 85
    stripe_width_px: float = 12.0

    def __post_init__(self) -> None:
        self.R = np.asarray(self.R, dtype=np.float64).reshape(3, 3)
        self.t = np.asarray(self.t, dtype=np.float64).reshape(3)
        if not np.allclose(self.R @ self.R.T, np.eye(3), atol=1e-6) or np.linalg.det(self.R) < 0:
            raise ValueError(f"R must be a rotation matrix (orthonormal, det +1), got {self.R}")
        if self.stripe_width_px <= 0:
            raise ValueError(f"stripe_width_px must be > 0, got {self.stripe_width_px}")
        self.window()  # raises ValueError if the window does not fit in the code
        if self.window_count * self.stripe_width_px > self.projector.width + 1e-9:
            raise ValueError(
                f"{self.window_count} stripes of {self.stripe_width_px} px do not fit in the "
                f"projector's {self.projector.width} px width"
            )

    def camera_field(self, parity: int = 0) -> PinholeIntrinsics:
        """Intrinsics of one 640x240 camera field (see module docstring)."""
        return self.camera.field(parity)

    def code(self) -> BCSLCode:
        """The (n_colors, n_patterns) BCSL code (shared, cached)."""
        return bcsl_code(self.n_colors, self.n_patterns)

    def window(self) -> CodeWindow:
        """The projected window of the code."""
        return self.code().window(self.window_start, self.window_count)

    def boundary_column(self, index: np.ndarray) -> np.ndarray:
        """Projector x coordinate (float64, same shape) of absolute boundary ``index``."""
        return self.code().boundary_column(index, self.stripe_width_px, self.window_start)

    def to_projector(self, points: np.ndarray) -> np.ndarray:
        """Camera-frame points (..., 3) to the projector frame (..., 3)."""
        return (np.asarray(points, dtype=np.float64) - self.t) @ self.R

    def project_to_projector(self, points: np.ndarray) -> np.ndarray:
        """Projector pixels (..., 2) of camera-frame points (..., 3), with distortion."""
        return self.projector.project(self.to_projector(points))

    def to_dict(self) -> dict[str, Any]:
        """Plain numpy arrays and Python scalars, e.g. for HDF5 attributes/datasets.

        Keys: ``camera_matrix`` (3,3), ``camera_dist_coeffs`` (5,),
        ``camera_size`` (2,) int64 (width, height), the same three for
        ``projector_*``, ``R`` (3,3), ``t`` (3,), ``n_colors``, ``n_patterns``,
        ``window_start``, ``window_count`` (int), ``stripe_width_px`` (float).
        """
        out: dict[str, Any] = {}
        for name, intr in (("camera", self.camera), ("projector", self.projector)):
            out[f"{name}_matrix"] = intr.matrix
            out[f"{name}_dist_coeffs"] = intr.dist_coeffs
            out[f"{name}_size"] = np.array([intr.width, intr.height], dtype=np.int64)
        out["R"] = self.R.copy()
        out["t"] = self.t.copy()
        out["n_colors"] = int(self.n_colors)
        out["n_patterns"] = int(self.n_patterns)
        out["window_start"] = int(self.window_start)
        out["window_count"] = int(self.window_count)
        out["stripe_width_px"] = float(self.stripe_width_px)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Rig:
        """Inverse of :meth:`to_dict` (accepts numpy scalars / 0-d arrays too)."""
        missing = [k for k in _DICT_KEYS if k not in data]
        if missing:
            raise ValueError(f"rig dictionary is missing key(s) {missing}")
        devices = {}
        for name in ("camera", "projector"):
            size = np.asarray(data[f"{name}_size"]).ravel()
            if size.shape != (2,):
                raise ValueError(f"{name}_size must be (width, height), got {size}")
            devices[name] = PinholeIntrinsics.from_matrix(
                data[f"{name}_matrix"], int(size[0]), int(size[1]), data[f"{name}_dist_coeffs"]
            )
        return cls(
            camera=devices["camera"],
            projector=devices["projector"],
            R=np.asarray(data["R"], dtype=np.float64),
            t=np.asarray(data["t"], dtype=np.float64),
            n_colors=int(np.asarray(data["n_colors"])),
            n_patterns=int(np.asarray(data["n_patterns"])),
            window_start=int(np.asarray(data["window_start"])),
            window_count=int(np.asarray(data["window_count"])),
            stripe_width_px=float(np.asarray(data["stripe_width_px"])),
        )


_DICT_KEYS = (
    "camera_matrix", "camera_dist_coeffs", "camera_size",
    "projector_matrix", "projector_dist_coeffs", "projector_size",
    "R", "t", "n_colors", "n_patterns", "window_start", "window_count", "stripe_width_px",
)  # fmt: skip


def default_rig() -> Rig:
    """A realistic face-capture rig (numbers in the module docstring).

    Returns
    -------
    Rig
        Projector 250 mm to the right of the camera, both aimed at (0, 0, 700) mm.
    """
    center = np.array([250.0, 0.0, 0.0])
    camera = PinholeIntrinsics(1500.0, 1500.0, 319.5, 239.5, 640, 480)
    projector = PinholeIntrinsics(1792.0, 1792.0, 511.5, 383.5, 1024, 768)
    rotation = look_at_rotation(center, np.array([0.0, 0.0, 700.0]))
    return Rig(camera, projector, rotation, center)


def field_camera(rig: Rig, parity: int = 0) -> Camera:
    """The renderer's camera for one field of the rig's camera (distortion ignored)."""
    k = rig.camera_field(parity)
    return Camera(fx=k.fx, fy=k.fy, cx=k.cx, cy=k.cy, width=k.width, height=k.height)
