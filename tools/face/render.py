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
from numba import njit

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

_MAX_COORD = 1e9  # |screen coordinate| limit in pixels; triangles beyond are skipped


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
    _vertex_normals_kernel(v, t, out)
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
    _raster_kernel(v, tris, fx, fy, cx, cy, float(near), bool(cull_backfaces), depth, tri, coef)
    _resolve_kernel(coef, tri, depth, bary, mask)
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
        _vertex_normals_kernel(v, r.triangles, normals)
    image = np.empty((camera.height, camera.width, 3), np.float32)
    _shade_kernel(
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


# --------------------------------------------------------------------------- kernels


@njit(cache=True, inline="always")
def _edge(vp, vq, xp, yp, xq, yq, sgn):
    """Edge p->q as ``e(x, y) = m (A x + B y + C)``, positive inside, and its tie rule.

    ``A, B, C`` are computed from the endpoints in a canonical order (lower vertex id
    first), so the triangles on both sides of an edge get bit-identical values of
    ``A x + B y + C``, of opposite sign: no centre is missed or drawn twice. A centre
    exactly on the edge (e = 0) is inside only for a top or left edge of the triangle
    traversed with positive area (``sgn`` = sign of its area).
    """
    if vp < vq:
        a, b, c, m = -(yq - yp), xq - xp, (yq - yp) * xp - (xq - xp) * yp, sgn
    else:
        a, b, c, m = -(yp - yq), xp - xq, (yp - yq) * xq - (xp - xq) * yq, -sgn
    dx, dy = sgn * (xq - xp), sgn * (yq - yp)
    top_left = dy < 0.0 or (dy == 0.0 and dx > 0.0)
    return a, b, c, m, top_left


@njit(cache=True)
def _raster_kernel(v, tris, fx, fy, cx, cy, near, cull, zbuf, tri, coef):
    """Z-buffer pass.

    Writes ``zbuf`` = 1/z of the nearest surface (0 where empty), ``tri`` its triangle
    (-1 where empty) and, per triangle, ``coef[t] = (ax, ay, a0, bx, by, b0, cx, cy, c0)``:
    the perspective weights ``w_k(x, y) = l_k(x, y) / z_k`` (screen barycentric over
    vertex depth) are affine in pixel coordinates, ``w_a = ax x + ay y + a0`` etc., and
    ``w_a + w_b + w_c = 1/z``.
    """
    h, w = zbuf.shape
    n_vert = v.shape[0]
    sx = np.empty(n_vert)
    sy = np.empty(n_vert)
    iz = np.empty(n_vert)
    for k in range(n_vert):
        z = v[k, 2]
        iz[k] = -1.0
        if z > near:
            sx[k] = fx * v[k, 0] / z + cx
            sy[k] = fy * v[k, 1] / z + cy
            if abs(sx[k]) < _MAX_COORD and abs(sy[k]) < _MAX_COORD:
                iz[k] = 1.0 / z
    for i in range(h):
        for j in range(w):
            zbuf[i, j] = 0.0
            tri[i, j] = -1
    for t in range(tris.shape[0]):
        a = tris[t, 0]
        b = tris[t, 1]
        c = tris[t, 2]
        if iz[a] <= 0.0 or iz[b] <= 0.0 or iz[c] <= 0.0:
            continue
        xa, ya, xb, yb, xc, yc = sx[a], sy[a], sx[b], sy[b], sx[c], sy[c]
        area = (xb - xa) * (yc - ya) - (yb - ya) * (xc - xa)
        if area == 0.0 or (cull and area > 0.0):  # area > 0: back-facing
            continue
        j0 = max(0, int(np.ceil(min(xa, xb, xc))))
        j1 = min(w - 1, int(np.floor(max(xa, xb, xc))))
        i0 = max(0, int(np.ceil(min(ya, yb, yc))))
        i1 = min(h - 1, int(np.floor(max(ya, yb, yc))))
        if j0 > j1 or i0 > i1:
            continue
        ka, kb, kc = iz[a] / area, iz[b] / area, iz[c] / area
        coef[t, 0] = -(yc - yb) * ka
        coef[t, 1] = (xc - xb) * ka
        coef[t, 2] = ((yc - yb) * xb - (xc - xb) * yb) * ka
        coef[t, 3] = -(ya - yc) * kb
        coef[t, 4] = (xa - xc) * kb
        coef[t, 5] = ((ya - yc) * xc - (xa - xc) * yc) * kb
        coef[t, 6] = -(yb - ya) * kc
        coef[t, 7] = (xb - xa) * kc
        coef[t, 8] = ((yb - ya) * xa - (xb - xa) * ya) * kc
        s_x = coef[t, 0] + coef[t, 3] + coef[t, 6]
        s_y = coef[t, 1] + coef[t, 4] + coef[t, 7]
        s_0 = coef[t, 2] + coef[t, 5] + coef[t, 8]
        sgn = 1.0 if area > 0.0 else -1.0
        a0, b0, c0, m0, tl0 = _edge(b, c, xb, yb, xc, yc, sgn)
        a1, b1, c1, m1, tl1 = _edge(c, a, xc, yc, xa, ya, sgn)
        a2, b2, c2, m2, tl2 = _edge(a, b, xa, ya, xb, yb, sgn)
        for i in range(i0, i1 + 1):
            row0, row1, row2 = b0 * i + c0, b1 * i + c1, b2 * i + c2
            s_row = s_y * i + s_0
            for j in range(j0, j1 + 1):
                e0 = m0 * (a0 * j + row0)
                if e0 < 0.0 or (e0 == 0.0 and not tl0):
                    continue
                e1 = m1 * (a1 * j + row1)
                if e1 < 0.0 or (e1 == 0.0 and not tl1):
                    continue
                e2 = m2 * (a2 * j + row2)
                if e2 < 0.0 or (e2 == 0.0 and not tl2):
                    continue
                s = s_x * j + s_row
                if s > zbuf[i, j]:
                    zbuf[i, j] = s
                    tri[i, j] = t


@njit(cache=True)
def _resolve_kernel(coef, tri, depth, bary, mask):
    """Depth and perspective-correct barycentrics of each pixel's winning triangle.

    Depth is the exact intersection of the pixel ray with the triangle's plane. The
    barycentrics are clamped at 0 (and renormalised) against rounding.
    """
    h, w = tri.shape
    for i in range(h):
        for j in range(w):
            t = tri[i, j]
            if t < 0:
                depth[i, j] = np.inf
                bary[i, j, 0] = 0.0
                bary[i, j, 1] = 0.0
                bary[i, j, 2] = 0.0
                mask[i, j] = False
                continue
            wa = coef[t, 0] * j + coef[t, 1] * i + coef[t, 2]
            wb = coef[t, 3] * j + coef[t, 4] * i + coef[t, 5]
            wc = coef[t, 6] * j + coef[t, 7] * i + coef[t, 8]
            s = wa + wb + wc
            # s = 1/z at the centre; it equals the z-buffer pass's value, stored there in
            # float32 (which is only the fallback, should rounding make s non-positive).
            depth[i, j] = 1.0 / s if s > 0.0 else 1.0 / depth[i, j]
            if wa < 0.0 or wb < 0.0 or wc < 0.0:
                wa, wb, wc = max(wa, 0.0), max(wb, 0.0), max(wc, 0.0)
                s = wa + wb + wc
                if s <= 0.0:
                    wa, wb, wc, s = 1.0, 1.0, 1.0, 3.0
            r = 1.0 / s
            bary[i, j, 0] = wa * r
            bary[i, j, 1] = wb * r
            bary[i, j, 2] = wc * r
            mask[i, j] = True


@njit(cache=True)
def _vertex_normals_kernel(v, tris, out):
    out[:] = 0.0
    for t in range(tris.shape[0]):
        a, b, c = tris[t, 0], tris[t, 1], tris[t, 2]
        ux, uy, uz = v[b, 0] - v[a, 0], v[b, 1] - v[a, 1], v[b, 2] - v[a, 2]
        wx, wy, wz = v[c, 0] - v[a, 0], v[c, 1] - v[a, 1], v[c, 2] - v[a, 2]
        nx, ny, nz = uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx
        for k in (a, b, c):
            out[k, 0] += nx
            out[k, 1] += ny
            out[k, 2] += nz
    for k in range(v.shape[0]):
        n = np.sqrt(out[k, 0] ** 2 + out[k, 1] ** 2 + out[k, 2] ** 2)
        if n > 0.0:
            out[k, 0] /= n
            out[k, 1] /= n
            out[k, 2] /= n


@njit(cache=True, inline="always")
def _bilinear(tex, u, v):
    """Bilinear, border-clamped texture lookup at (u, v), v = 0 at the bottom row; [0, 1]."""
    ht, wt = tex.shape[0], tex.shape[1]
    x = u * wt - 0.5
    y = (1.0 - v) * ht - 0.5
    x0 = np.floor(x)
    y0 = np.floor(y)
    ax = x - x0
    ay = y - y0
    j0 = min(max(int(x0), 0), wt - 1)
    j1 = min(max(int(x0) + 1, 0), wt - 1)
    i0 = min(max(int(y0), 0), ht - 1)
    i1 = min(max(int(y0) + 1, 0), ht - 1)
    w00 = (1.0 - ax) * (1.0 - ay) / 255.0
    w01 = ax * (1.0 - ay) / 255.0
    w10 = (1.0 - ax) * ay / 255.0
    w11 = ax * ay / 255.0
    r = w00 * tex[i0, j0, 0] + w01 * tex[i0, j1, 0] + w10 * tex[i1, j0, 0] + w11 * tex[i1, j1, 0]
    g = w00 * tex[i0, j0, 1] + w01 * tex[i0, j1, 1] + w10 * tex[i1, j0, 1] + w11 * tex[i1, j1, 1]
    b = w00 * tex[i0, j0, 2] + w01 * tex[i0, j1, 2] + w10 * tex[i1, j0, 2] + w11 * tex[i1, j1, 2]
    return r, g, b


@njit(cache=True)
def _shade_kernel(
    v, tris, tri, bary, normals, mode, uv, tex, col, light, ambient, shading, bg, image
):
    h, w = tri.shape
    for i in range(h):
        for j in range(w):
            t = tri[i, j]
            if t < 0:
                for ch in range(3):
                    image[i, j, ch] = bg[ch]
                continue
            a, b, c = tris[t, 0], tris[t, 1], tris[t, 2]
            ba, bb, bc = bary[i, j, 0], bary[i, j, 1], bary[i, j, 2]
            shade = 1.0
            if shading:
                nx = ba * normals[a, 0] + bb * normals[b, 0] + bc * normals[c, 0]
                ny = ba * normals[a, 1] + bb * normals[b, 1] + bc * normals[c, 1]
                nz = ba * normals[a, 2] + bb * normals[b, 2] + bc * normals[c, 2]
                px = ba * v[a, 0] + bb * v[b, 0] + bc * v[c, 0]
                py = ba * v[a, 1] + bb * v[b, 1] + bc * v[c, 1]
                pz = ba * v[a, 2] + bb * v[b, 2] + bc * v[c, 2]
                if nx * px + ny * py + nz * pz > 0.0:  # two-sided: face the camera
                    nx, ny, nz = -nx, -ny, -nz
                n = np.sqrt(nx * nx + ny * ny + nz * nz)
                d = 0.0
                if n > 0.0:
                    d = max(0.0, (nx * light[0] + ny * light[1] + nz * light[2]) / n)
                shade = ambient + (1.0 - ambient) * d
            if mode == 1:
                u_ = ba * uv[a, 0] + bb * uv[b, 0] + bc * uv[c, 0]
                v_ = ba * uv[a, 1] + bb * uv[b, 1] + bc * uv[c, 1]
                r, g, b_ = _bilinear(tex, u_, v_)
                image[i, j, 0] = shade * r
                image[i, j, 1] = shade * g
                image[i, j, 2] = shade * b_
            elif mode == 2:
                for ch in range(3):
                    image[i, j, ch] = shade * (ba * col[a, ch] + bb * col[b, ch] + bc * col[c, ch])
            else:
                for ch in range(3):
                    image[i, j, ch] = shade
