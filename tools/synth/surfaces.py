"""Simple synthetic surfaces as quad meshes, and rigid motion: test objects for the scanner.

Every surface is a regular quad grid ``(V, 3) float64`` / ``(F, 4) int32`` in the camera
frame (mm, +z into the scene) with per-vertex texture coordinates ``(V, 2)`` in
``[0, 1]^2`` (v = 0 at the bottom, as in :mod:`gem3d.tools.face.render`).  They stand in for a
face at the scanner's working distance (600-800 mm, about 150 mm across) until the face
generator exists, and let tests know the exact surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = [
    "Surface",
    "RigidMotion",
    "bumpy_sheet",
    "blotchy_texture",
    "checker_albedo",
    "grid_faces",
    "plane",
    "sphere",
]


@dataclass(frozen=True)
class Surface:
    """A quad mesh with texture coordinates.

    Attributes
    ----------
    vertices : ndarray of shape (V, 3), float64
        Camera frame, mm.
    faces : ndarray of shape (F, 4), int32
        Quads.
    uv : ndarray of shape (V, 2), float64
        Texture coordinates in [0, 1]^2.
    """

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray

    def moved(self, vertices: np.ndarray) -> Surface:
        """The same mesh with other vertex positions (V, 3)."""
        return Surface(np.asarray(vertices, dtype=np.float64), self.faces, self.uv)

    def __add__(self, other: Surface) -> Surface:
        """Both meshes as one (faces of ``other`` re-indexed)."""
        return Surface(
            np.concatenate([self.vertices, other.vertices]),
            np.concatenate([self.faces, other.faces + len(self.vertices)]).astype(np.int32),
            np.concatenate([self.uv, other.uv]),
        )


def grid_faces(rows: int, cols: int) -> np.ndarray:
    """Quads of a ``rows x cols`` vertex grid numbered row-major, (F, 4) int32.

    Winding ``(k, k + cols, k + cols + 1, k + 1)`` faces the camera for a grid whose
    columns run along +x and rows along +y (y down), see :mod:`gem3d.tools.face.render`.
    """
    k = np.arange(rows * cols).reshape(rows, cols)
    quads = np.stack([k[:-1, :-1], k[1:, :-1], k[1:, 1:], k[:-1, 1:]], -1)
    return quads.reshape(-1, 4).astype(np.int32)


def _grid_uv(rows: int, cols: int) -> np.ndarray:
    s, t = np.meshgrid(np.linspace(0.0, 1.0, cols), np.linspace(0.0, 1.0, rows))
    return np.stack([s, 1.0 - t], -1).reshape(-1, 2)


def plane(
    width: float = 200.0,
    height: float = 200.0,
    center: tuple[float, float, float] = (0.0, 0.0, 700.0),
    yaw_deg: float = 0.0,
    pitch_deg: float = 0.0,
    n: int = 41,
) -> Surface:
    """A rectangle, fronto-parallel unless turned.

    Parameters
    ----------
    width, height : float
        Size in mm along its own x and y.
    center : (3,) float
        Centre in the camera frame, mm.
    yaw_deg, pitch_deg : float
        Rotation about the camera's y axis, then x axis.
    n : int
        Vertices per side.

    Returns
    -------
    Surface
    """
    s, t = np.meshgrid(np.linspace(-0.5, 0.5, n), np.linspace(-0.5, 0.5, n))
    local = np.stack([s * width, t * height, np.zeros_like(s)], -1).reshape(-1, 3)
    rot = _rotation_y(np.radians(yaw_deg)) @ _rotation_x(np.radians(pitch_deg))
    return Surface(local @ rot.T + np.asarray(center), grid_faces(n, n), _grid_uv(n, n))


def sphere(
    radius: float = 75.0,
    center: tuple[float, float, float] = (0.0, 0.0, 700.0),
    n_lat: int = 49,
    n_lon: int = 97,
) -> Surface:
    """A closed UV sphere (its back half occludes itself, as a head would).

    Parameters
    ----------
    radius : float
        mm.
    center : (3,) float
        Camera frame, mm.
    n_lat, n_lon : int
        Vertex rings from pole to pole (poles included, one vertex ring each) and
        vertices per ring (the seam is duplicated so uv is continuous).

    Returns
    -------
    Surface
        Poles on the camera's y axis; the seam (u = 0) at the back, facing away.
    """
    lat = np.linspace(0.0, np.pi, n_lat)
    lon = np.linspace(0.0, 2.0 * np.pi, n_lon)
    th, ph = np.meshgrid(lat, lon, indexing="ij")
    # lon = 0 at the back (+z), so the front (facing the camera, -z) is lon = pi.
    x = radius * np.sin(th) * np.sin(ph)
    y = -radius * np.cos(th)
    z = radius * np.sin(th) * np.cos(ph)
    vertices = np.stack([x, y, z], -1).reshape(-1, 3) + np.asarray(center)
    faces = grid_faces(n_lat, n_lon)
    uv = np.stack([ph / (2.0 * np.pi), 1.0 - th / np.pi], -1).reshape(-1, 2)
    return Surface(vertices, faces, uv)


def bumpy_sheet(
    width: float = 160.0,
    height: float = 200.0,
    center: tuple[float, float, float] = (0.0, 0.0, 700.0),
    depth: float = 40.0,
    bumps: float = 4.0,
    n: int = 71,
) -> Surface:
    """A face-sized dome with bumps: ``z = center_z - depth * dome + bumps * ripples``.

    Parameters
    ----------
    width, height : float
        Extent in x and y, mm.
    center : (3,) float
        Camera-frame position of the rim's centre, mm.
    depth : float
        Height of the dome towards the camera (its top is ``depth`` mm nearer), mm.
    bumps : float
        Amplitude of the ripples, mm.
    n : int
        Vertices per side (``n * n`` vertices).

    Returns
    -------
    Surface
    """
    s, t = np.meshgrid(np.linspace(-1.0, 1.0, n), np.linspace(-1.0, 1.0, n))
    x, y = 0.5 * width * s, 0.5 * height * t
    dome = np.clip(1.0 - s**2, 0, None) * np.clip(1.0 - t**2, 0, None)
    ripples = np.sin(x / 9.0) * np.cos(y / 13.0) * dome
    z = -depth * dome + bumps * ripples
    vertices = np.stack([x, y, z], -1).reshape(-1, 3) + np.asarray(center)
    return Surface(vertices, grid_faces(n, n), _grid_uv(n, n))


def checker_albedo(
    uv: np.ndarray,
    cells: int = 8,
    light: tuple[float, float, float] = (0.75, 0.55, 0.45),
    dark: tuple[float, float, float] = (0.45, 0.30, 0.25),
) -> np.ndarray:
    """A skin-toned checkerboard as per-vertex albedo.

    Parameters
    ----------
    uv : ndarray of shape (V, 2)
    cells : int
        Cells per side of the uv square.
    light, dark : (3,) float
        Linear RGB albedo of the two cell colours.

    Returns
    -------
    ndarray of shape (V, 3), float64, in [0, 1]
    """
    cell = np.floor(np.asarray(uv) * cells).astype(np.int64)
    odd = (cell[:, 0] + cell[:, 1]) % 2 == 1
    return np.where(odd[:, None], np.asarray(dark), np.asarray(light))


def blotchy_texture(
    size: int = 256,
    n_blotches: int = 12,
    seed: int | np.random.Generator = 0,
    base: tuple[float, float, float] = (0.7, 0.5, 0.4),
    grain: float = 0.2,
) -> np.ndarray:
    """A hard skin-like albedo image: dark blotches (brows, pupils, moles) and grain.

    Parameters
    ----------
    size : int
        Image side, pixels.
    n_blotches : int
        Discs of random dark colour (linear albedo 0.03-0.3 per channel).
    seed : int or numpy.random.Generator
    base : (3,) float
        Linear albedo of the skin.
    grain : float
        Per-texel brightness jitter, uniform in ``1 +- grain``.

    Returns
    -------
    ndarray of shape (size, size, 3), uint8
        sRGB-encoded (as :func:`gem3d.tools.capture.field_sim.simulate_fields` expects).
    """
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    tex = np.empty((size, size, 3))
    tex[:] = base
    yy, xx = np.mgrid[0:size, 0:size]
    for _ in range(n_blotches):
        cx, cy, r = rng.uniform(0, size, 3)
        r = r / 8 + size / 64
        tex[(xx - cx) ** 2 + (yy - cy) ** 2 < r * r] = rng.uniform(0.03, 0.3, 3)
    tex *= rng.uniform(1 - grain, 1 + grain, (size, size, 1))
    lin = np.clip(tex, 0.0, 1.0)
    srgb = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
    return np.floor(255 * srgb + 0.5).astype(np.uint8)


def cluttered_scene() -> Surface:
    """The bumpy dome with two balls in front of it: occlusions and cast shadows.

    Returns
    -------
    Surface
        Dome at 660-700 mm; balls of radius 30 mm at (40, -40, 620) and 12 mm at
        (-30, 20, 640).
    """
    return (
        bumpy_sheet()
        + sphere(30.0, center=(40.0, -40.0, 620.0))
        + sphere(12.0, center=(-30.0, 20.0, 640.0), n_lat=25, n_lon=49)
    )


@dataclass(frozen=True)
class RigidMotion:
    """Constant-velocity rigid motion: translation plus rotation about a fixed point.

    ``X(t) = R(omega t) (X(0) - pivot) + pivot + velocity t``.

    Attributes
    ----------
    velocity : (3,) float
        mm/s, camera frame.
    angular_velocity_deg : (3,) float
        Rotation vector rate, deg/s (axis times speed), camera frame.
    pivot : (3,) float
        Centre of rotation at t = 0, mm.
    """

    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    angular_velocity_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pivot: tuple[float, float, float] = (0.0, 0.0, 700.0)

    def at(self, vertices: np.ndarray, t: float) -> np.ndarray:
        """Vertices (V, 3) moved to time ``t`` seconds (float64, new array)."""
        v = np.asarray(vertices, dtype=np.float64)
        pivot = np.asarray(self.pivot, dtype=np.float64)
        rot = Rotation.from_rotvec(
            np.radians(np.asarray(self.angular_velocity_deg)) * t
        ).as_matrix()
        return (v - pivot) @ rot.T + pivot + np.asarray(self.velocity) * t


def _rotation_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rotation_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
