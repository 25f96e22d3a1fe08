"""Z-buffered software rasteriser for triangle and quad meshes.

One pinhole camera, one mesh, one frame: depth, triangle-id and barycentric buffers,
and an albedo x Lambert image, all from a numba kernel on one core.

Conventions
-----------
- Millimetres. Camera frame right-handed, OpenCV style: x right, y down, +z into the
  scene. Vertices are given in the camera frame.
- Pixels (OpenCV): image coordinates ``(x, y)`` have integer values at pixel *centres*;
  pixel ``(row i, column j)`` is centred at ``(x, y) = (j, i)`` and spans
  ``[j - 0.5, j + 0.5) x [i - 0.5, i + 0.5)``. A point projects to
  ``x = fx X / Z + cx``, ``y = fy Y / Z + cy``.
- Coverage: a pixel belongs to a triangle when its centre lies inside it. A centre exactly
  on an edge goes to the triangle for which that edge is a top or left edge (the
  Direct3D rule), so meshes are watertight: every centre inside a mesh is drawn exactly
  once (edge functions are evaluated in float64 in a canonical vertex order, so the two
  triangles sharing an edge see exactly opposite values). No snapping: depth is the
  exact ray / triangle-plane intersection at the pixel centre.
- Quads ``(a, b, c, d)`` are split along the ``a-c`` diagonal into ``(a, b, c)`` and
  ``(a, c, d)``: triangle ``2k`` and ``2k + 1`` come from quad ``k``.
- Front faces: a triangle ``(a, b, c)`` faces the camera when its normal
  ``(b - a) x (c - a)`` points towards the camera centre.
- Texture coordinates: ``uv`` in ``[0, 1]^2``, ``u`` along columns, ``v = 0`` at the
  *bottom* row of the texture and ``v = 1`` at the top (OBJ / VRML / OpenGL convention).
  Texel ``(r, c)`` has its centre at ``u = (c + 0.5) / Wt``, ``v = 1 - (r + 0.5) / Ht``;
  lookups are bilinear, clamped at the borders.
- Triangles with a vertex at ``z <= near`` are skipped, not clipped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .raster_kernels import raster_kernel, resolve_kernel, shade_kernel, vertex_normals_kernel

__all__ = [
    "Camera",
    "Rendering",
    "interpolate",
    "rasterize",
    "render",
    "render_attributes",
    "triangulate",
    "vertex_normals",
]


@dataclass(frozen=True)
class Camera:
    """Pinhole camera with the OpenCV pixel convention (integer coordinates at centres).

    Parameters
    ----------
    fx, fy : float
        Focal lengths in pixels along x (columns) and y (rows); ``fx != fy`` for
        non-square pixels (one NTSC field: 640 x 240 with ``fy = fx / 2``).
    cx, cy : float
        Principal point in pixel coordinates.
    width, height : int
        Image size in pixels.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        if not (self.fx > 0 and self.fy > 0 and self.width > 0 and self.height > 0):
            raise ValueError(
                f"Camera: fx, fy, width, height must be positive, got fx={self.fx}, "
                f"fy={self.fy}, width={self.width}, height={self.height}"
            )

    @property
    def K(self) -> np.ndarray:
        """Intrinsic matrix, (3, 3) float64."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def project(self, points: np.ndarray) -> np.ndarray:
        """Project camera-frame points to pixel coordinates.

        Parameters
        ----------
        points : (n, 3) array_like
            Points in the camera frame, mm, ``z > 0``.

        Returns
        -------
        (n, 2) float64
            Pixel coordinates ``(x, y)`` = (column, row).
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return np.stack(
            [self.fx * p[:, 0] / p[:, 2] + self.cx, self.fy * p[:, 1] / p[:, 2] + self.cy], 1
        )

    def rays(self, pixels: np.ndarray) -> np.ndarray:
        """Ray directions through pixel coordinates, scaled so that ``z = 1``.

        The point at depth ``z`` on the ray through a pixel is ``z * rays(pixel)``.

        Parameters
        ----------
        pixels : (n, 2) array_like
            Pixel coordinates ``(x, y)`` = (column, row).

        Returns
        -------
        (n, 3) float64
            Directions ``((x - cx) / fx, (y - cy) / fy, 1)``.
        """
        q = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        return np.stack(
            [(q[:, 0] - self.cx) / self.fx, (q[:, 1] - self.cy) / self.fy, np.ones(len(q))], 1
        )

    def pixel_centres(self) -> np.ndarray:
        """Coordinates of all pixel centres, (height, width, 2) float64, ``[i, j] = (j, i)``."""
        jj, ii = np.meshgrid(np.arange(self.width), np.arange(self.height))
        return np.stack([jj, ii], -1).astype(np.float64)


@dataclass(frozen=True)
class Rendering:
    """Per-pixel buffers of one rendered frame.

    Attributes
    ----------
    image : (H, W, 3) float32 or None
        Linear albedo x shading in [0, 1]; None when only rasterised.
    depth : (H, W) float32
        Camera-frame z of the visible surface, mm; ``np.inf`` where empty.
    triangle : (H, W) int32
        Index into ``triangles`` of the visible triangle; -1 where empty.
    barycentric : (H, W, 3) float32
        Perspective-correct (3D) barycentric weights of the visible point with respect to
        the triangle's vertices ``triangles[triangle]``; they sum to 1; zero where empty.
    mask : (H, W) bool
        True where some triangle is visible.
    triangles : (T, 3) int32
        The triangulated face list (vertex indices).
    triangle_face : (T,) int32
        The input face each triangle comes from.
    """

    image: np.ndarray | None
    depth: np.ndarray
    triangle: np.ndarray
    barycentric: np.ndarray
    mask: np.ndarray
    triangles: np.ndarray
    triangle_face: np.ndarray

    @property
    def face(self) -> np.ndarray:
        """Index of the visible *input* face (quad or triangle), (H, W) int32, -1 empty."""
        out = np.full(self.triangle.shape, -1, np.int32)
        out[self.mask] = self.triangle_face[self.triangle[self.mask]]
        return out


def triangulate(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split quads along their 0-2 diagonal; pass triangles through.

    Parameters
    ----------
    faces : (F, 3) or (F, 4) array_like of int
        Triangles or quads.

    Returns
    -------
    triangles : (T, 3) int32
        ``T = F`` for triangles; ``T = 2F`` for quads, with quad ``k`` giving triangles
        ``2k = (0, 1, 2)`` and ``2k + 1 = (0, 2, 3)``.
    triangle_face : (T,) int32
        The face each triangle comes from.
    """
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] not in (3, 4):
        raise ValueError(f"faces: expected shape (F, 3) or (F, 4), got {f.shape}")
    f = f.astype(np.int32, copy=False)
    if f.shape[1] == 3:
        return np.ascontiguousarray(f), np.arange(len(f), dtype=np.int32)
    tris = np.empty((2 * len(f), 3), np.int32)
    tris[0::2] = f[:, [0, 1, 2]]
    tris[1::2] = f[:, [0, 2, 3]]
    return tris, np.repeat(np.arange(len(f), dtype=np.int32), 2)


def vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (right-hand rule over each triangle's order).

    Parameters
    ----------
    vertices : (V, 3) array_like
    triangles : (T, 3) array_like of int

    Returns
    -------
    (V, 3) float64
        Unit normals; zero for vertices used by no (non-degenerate) triangle.
    """
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    t = np.ascontiguousarray(triangles, dtype=np.int32)
    out = np.empty_like(v)
    vertex_normals_kernel(v, t, out)
    return out


def rasterize(
    vertices: np.ndarray,
    faces: np.ndarray,
    camera: Camera,
    *,
    cull_backfaces: bool = False,
    near: float = 1.0,
) -> Rendering:
    """Rasterise a mesh into depth, triangle and barycentric buffers (no image).

    Parameters
    ----------
    vertices : (V, 3) array_like
        Camera-frame positions, mm.
    faces : (F, 3) or (F, 4) array_like of int
        Triangles or quads (see :func:`triangulate`).
    camera : Camera
    cull_backfaces : bool
        Drop triangles whose front (see module docstring) faces away from the camera.
        Off by default: the depth test decides.
    near : float
        Triangles with any vertex at ``z <= near`` (mm) are skipped.

    Returns
    -------
    Rendering
        With ``image = None``.
    """
    v, tris, tri_face = _check_mesh(vertices, faces)
    h, w = camera.height, camera.width
    depth = np.empty((h, w), np.float32)  # holds 1/z during the z-buffer pass
    tri = np.empty((h, w), np.int32)
    bary = np.empty((h, w, 3), np.float32)
    mask = np.empty((h, w), np.bool_)
    coef = np.empty((len(tris), 9), np.float64)
    fx, fy, cx, cy = (float(x) for x in (camera.fx, camera.fy, camera.cx, camera.cy))
    raster_kernel(v, tris, fx, fy, cx, cy, float(near), bool(cull_backfaces), depth, tri, coef)
    resolve_kernel(coef, tri, depth, bary, mask)
    return Rendering(None, depth, tri, bary, mask, tris, tri_face)


def render(
    vertices: np.ndarray,
    faces: np.ndarray,
    camera: Camera,
    *,
    uv: np.ndarray | None = None,
    texture: np.ndarray | None = None,
    vertex_colors: np.ndarray | None = None,
    light_dir: tuple[float, float, float] | np.ndarray = (-0.3, -0.4, -1.0),
    ambient: float = 0.25,
    shading: bool = True,
    background: float | tuple[float, float, float] = 0.0,
    cull_backfaces: bool = False,
    near: float = 1.0,
) -> Rendering:
    """Render a mesh: buffers plus an albedo x Lambert image.

    Albedo comes from ``texture`` sampled at perspective-correct ``uv`` if both are
    given, else from perspective-correct ``vertex_colors``, else white. Shading is
    ``ambient + (1 - ambient) * max(0, n . l)`` with ``n`` the interpolated smooth vertex
    normal turned towards the camera (two-sided) and ``l`` the unit ``light_dir``.

    Parameters
    ----------
    vertices : (V, 3) array_like
        Camera-frame positions, mm.
    faces : (F, 3) or (F, 4) array_like of int
        Triangles or quads (see :func:`triangulate`).
    camera : Camera
    uv : (V, 2) array_like, optional
        Texture coordinates in [0, 1]^2, ``v = 0`` at the texture's bottom row.
    texture : (Ht, Wt, 3) uint8, optional
        Albedo image.
    vertex_colors : (V, 3) array_like, optional
        Albedo per vertex: float in [0, 1], or uint8 (divided by 255).
    light_dir : (3,) array_like
        Direction *towards* the light, camera frame (default: from above-left of the
        camera; y is down, so "above" is -y).
    ambient : float
        Ambient term in [0, 1].
    shading : bool
        If False the image is the albedo alone.
    background : float or (3,) array_like
        Image value where nothing is drawn, in [0, 1].
    cull_backfaces, near
        As in :func:`rasterize`.

    Returns
    -------
    Rendering
    """
    r = rasterize(vertices, faces, camera, cull_backfaces=cull_backfaces, near=near)
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    n_vert = len(v)
    mode = 0
    uv_a = np.zeros((0, 2), np.float64)
    tex = np.zeros((1, 1, 3), np.uint8)
    col = np.zeros((0, 3), np.float64)
    if texture is not None or uv is not None:
        if texture is None or uv is None:
            raise ValueError("render: texture and uv must be given together")
        uv_a = np.ascontiguousarray(uv, dtype=np.float64)
        tex = np.ascontiguousarray(texture)
        if uv_a.shape != (n_vert, 2):
            raise ValueError(f"uv: expected shape ({n_vert}, 2), got {uv_a.shape}")
        if tex.dtype != np.uint8 or tex.ndim != 3 or tex.shape[2] != 3:
            raise ValueError(f"texture: expected (Ht, Wt, 3) uint8, got {tex.shape} {tex.dtype}")
        mode = 1
    elif vertex_colors is not None:
        c = np.asarray(vertex_colors)
        if c.shape != (n_vert, 3):
            raise ValueError(f"vertex_colors: expected shape ({n_vert}, 3), got {c.shape}")
        col = c.astype(np.float64) / 255.0 if c.dtype == np.uint8 else c.astype(np.float64)
        col = np.ascontiguousarray(col)
        mode = 2
    light = np.asarray(light_dir, dtype=np.float64).reshape(3)
    light = light / np.linalg.norm(light)
    bg = np.broadcast_to(np.asarray(background, dtype=np.float64), (3,)).copy()
    normals = np.empty((n_vert, 3), np.float64)
    if shading:
        vertex_normals_kernel(v, r.triangles, normals)
    image = np.empty((camera.height, camera.width, 3), np.float32)
    shade_kernel(
        v,
        r.triangles,
        r.triangle,
        r.barycentric,
        normals,
        mode,
        uv_a,
        tex,
        col,
        light,
        float(ambient),
        shading,
        bg,
        image,
    )
    return Rendering(
        image, r.depth, r.triangle, r.barycentric, r.mask, r.triangles, r.triangle_face
    )


def interpolate(rendering: Rendering, attributes: np.ndarray, *, fill: float = 0.0) -> np.ndarray:
    """Interpolate per-vertex attributes at every pixel (perspective-correct).

    Parameters
    ----------
    rendering : Rendering
        From :func:`rasterize` or :func:`render` of the same mesh.
    attributes : (V,) or (V, k) array_like
        One value or vector per vertex.
    fill : float
        Value where nothing is drawn.

    Returns
    -------
    (H, W) or (H, W, k) ndarray
        Float (float32 unless ``attributes`` is float64).
    """
    a = np.asarray(attributes)
    scalar = a.ndim == 1
    a2 = a.reshape(len(a), -1)
    dtype = np.result_type(a2.dtype, np.float32)
    h, w = rendering.mask.shape
    out = np.full((h, w, a2.shape[1]), fill, dtype)
    m = rendering.mask
    corners = rendering.triangles[rendering.triangle[m]]  # (n, 3)
    b = rendering.barycentric[m].astype(dtype)  # (n, 3)
    out[m] = (
        b[:, 0:1] * a2[corners[:, 0]]
        + b[:, 1:2] * a2[corners[:, 1]]
        + b[:, 2:3] * a2[corners[:, 2]]
    )
    return out[..., 0] if scalar else out


def render_attributes(
    vertices: np.ndarray,
    faces: np.ndarray,
    camera: Camera,
    attributes: np.ndarray,
    *,
    fill: float = np.nan,
    cull_backfaces: bool = False,
    near: float = 1.0,
) -> np.ndarray:
    """Render per-vertex attributes (e.g. projector coordinates) instead of colours.

    Parameters
    ----------
    vertices : (V, 3) array_like
        Camera-frame positions, mm.
    faces : (F, 3) or (F, 4) array_like of int
    camera : Camera
    attributes : (V,) or (V, k) array_like
    fill : float
        Value where nothing is drawn (NaN by default, so emptiness shows).
    cull_backfaces, near
        As in :func:`rasterize`.

    Returns
    -------
    (H, W) or (H, W, k) ndarray
        Perspective-correct interpolation of the visible surface's attributes.
    """
    r = rasterize(vertices, faces, camera, cull_backfaces=cull_backfaces, near=near)
    return interpolate(r, attributes, fill=fill)


def _check_mesh(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, ...]:
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices: expected shape (V, 3), got {v.shape}")
    tris, tri_face = triangulate(faces)
    if len(tris) and (tris.min() < 0 or tris.max() >= len(v)):
        raise ValueError(
            f"faces: vertex indices must be in [0, {len(v) - 1}], got [{tris.min()}, {tris.max()}]"
        )
    return v, tris, tri_face
