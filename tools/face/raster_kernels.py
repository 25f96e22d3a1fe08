"""The rasteriser's per-pixel kernels, compiled with numba: edge functions, the z-buffered
scan of each triangle, resolving the buffers into depth and barycentrics, vertex normals and
texture shading.
"""

from __future__ import annotations

import numpy as np
from numba import njit

MAX_COORD = 1e9  # |screen coordinate| limit in pixels; triangles beyond are skipped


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
def raster_kernel(v, tris, fx, fy, cx, cy, near, cull, zbuf, tri, coef):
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
            if abs(sx[k]) < MAX_COORD and abs(sy[k]) < MAX_COORD:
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
def resolve_kernel(coef, tri, depth, bary, mask):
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
def vertex_normals_kernel(v, tris, out):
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
def shade_kernel(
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
