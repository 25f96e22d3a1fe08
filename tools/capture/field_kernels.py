"""The raw-field simulator's per-pixel kernels, compiled with numba.

`shade_kernel` is steps 2-4 of `field_sim` at every rasterised pixel: projector
visibility through the shadow map, the projected light (a blurred stripe pattern in closed
form, or a blurred projector image), and the reflected signal. `encode_kernel` is the
camera's step 5 after the blur: shot and read noise, gamma and 8-bit quantisation.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _phi(z):
    return 0.5 * (1.0 + math.erf(z * 0.7071067811865476))


@njit(cache=True, inline="always")
def _stripe_light(u, bits, width, sigma):
    """Blurred stripe pattern of the three primaries at projector column ``u`` (0 outside)."""
    count = bits.shape[0]
    k0 = int(math.floor((u + 0.5) / width))
    if sigma <= 0.0:
        if 0 <= k0 < count:
            return bits[k0, 0], bits[k0, 1], bits[k0, 2]
        return 0.0, 0.0, 0.0
    reach = int(math.ceil(5.0 * sigma / width)) + 1
    l0, l1, l2 = 0.0, 0.0, 0.0
    lo_k = max(0, k0 - reach)
    phi_lo = _phi((lo_k * width - 0.5 - u) / sigma)
    for k in range(lo_k, min(count, k0 + reach + 1)):
        phi_hi = _phi(((k + 1) * width - 0.5 - u) / sigma)
        share = phi_hi - phi_lo
        l0 += bits[k, 0] * share
        l1 += bits[k, 1] * share
        l2 += bits[k, 2] * share
        phi_lo = phi_hi
    return l0, l1, l2


@njit(cache=True, inline="always")
def _box_weights(x, n, sigma, out):
    """Shares of a unit Gaussian at ``x`` falling on pixels ``lo .. lo + m - 1`` of ``n``.

    Pixel ``k`` covers ``[k - 0.5, k + 0.5)``; writes ``out[:m]``, returns ``(lo, m)``.
    """
    reach = (out.shape[0] - 1) // 2
    k0 = int(math.floor(x + 0.5))
    lo, hi = max(0, k0 - reach), min(n, k0 + reach + 1)
    phi_lo = _phi((lo - 0.5 - x) / sigma)
    for k in range(lo, hi):
        phi_hi = _phi((k + 0.5 - x) / sigma)
        out[k - lo] = phi_hi - phi_lo
        phi_lo = phi_hi
    return lo, max(0, hi - lo)


@njit(cache=True, inline="always")
def _image_light(u, v, image, sigma, wx, wy):
    """Blurred projector image of the three primaries at projector point ``(u, v)``.

    Each pixel a uniformly lit square, blurred by a Gaussian of ``sigma`` px (0 outside the
    image); ``wx``, ``wy`` are scratch arrays of ``2 (ceil(5 sigma) + 1) + 1`` values.
    """
    h, w = image.shape[0], image.shape[1]
    if sigma <= 0.0:
        i, j = int(math.floor(v + 0.5)), int(math.floor(u + 0.5))
        if 0 <= i < h and 0 <= j < w:
            return image[i, j, 0], image[i, j, 1], image[i, j, 2]
        return 0.0, 0.0, 0.0
    j0, nj = _box_weights(u, w, sigma, wx)
    i0, ni = _box_weights(v, h, sigma, wy)
    l0, l1, l2 = 0.0, 0.0, 0.0
    for a in range(ni):
        r0, r1, r2 = 0.0, 0.0, 0.0
        for b in range(nj):
            r0 += wx[b] * image[i0 + a, j0 + b, 0]
            r1 += wx[b] * image[i0 + a, j0 + b, 1]
            r2 += wx[b] * image[i0 + a, j0 + b, 2]
        l0 += wy[a] * r0
        l1 += wy[a] * r1
        l2 += wy[a] * r2
    return l0, l1, l2


@njit(cache=True)
def shade_kernel(
    tri, bary, tris, verts, normals, mode, vcol, uv, tex, rt, t, proj, smap, ssx, ssy,
    bias, bits, width, image, sigma, black, ambient, mix, exposure, ref_dist, signal, column,
    lit,
):  # fmt: skip
    h, w = tri.shape
    use_image = image.shape[0] > 0
    taps = 2 * (int(math.ceil(5.0 * sigma)) + 1) + 1  # scratch for the image's blur weights
    wx, wy = np.empty(taps), np.empty(taps)
    fx, fy, cx, cy, pw, ph = proj[0], proj[1], proj[2], proj[3], proj[4], proj[5]
    k1, k2, p1, p2, k3 = proj[6], proj[7], proj[8], proj[9], proj[10]
    sh, sw = smap.shape
    for i in range(h):
        for j in range(w):
            tr = tri[i, j]
            column[i, j] = np.nan
            lit[i, j] = False
            if tr < 0:
                signal[i, j, 0] = 0.0
                signal[i, j, 1] = 0.0
                signal[i, j, 2] = 0.0
                continue
            a, b, c = tris[tr, 0], tris[tr, 1], tris[tr, 2]
            wa, wb, wc = bary[i, j, 0], bary[i, j, 1], bary[i, j, 2]
            px = wa * verts[a, 0] + wb * verts[b, 0] + wc * verts[c, 0]
            py = wa * verts[a, 1] + wb * verts[b, 1] + wc * verts[c, 1]
            pz = wa * verts[a, 2] + wb * verts[b, 2] + wc * verts[c, 2]
            # albedo
            if mode == 1:
                uu = wa * uv[a, 0] + wb * uv[b, 0] + wc * uv[c, 0]
                vv = wa * uv[a, 1] + wb * uv[b, 1] + wc * uv[c, 1]
                al0, al1, al2 = _bilinear(tex, uu, vv)
            else:
                al0 = wa * vcol[a, 0] + wb * vcol[b, 0] + wc * vcol[c, 0]
                al1 = wa * vcol[a, 1] + wb * vcol[b, 1] + wc * vcol[c, 1]
                al2 = wa * vcol[a, 2] + wb * vcol[b, 2] + wc * vcol[c, 2]
            # projector light: (light of each primary) x cos x inverse square
            e0, e1, e2 = 0.0, 0.0, 0.0
            nx = wa * normals[a, 0] + wb * normals[b, 0] + wc * normals[c, 0]
            ny = wa * normals[a, 1] + wb * normals[b, 1] + wc * normals[c, 1]
            nz = wa * normals[a, 2] + wb * normals[b, 2] + wc * normals[c, 2]
            if nx * px + ny * py + nz * pz > 0.0:  # the side the camera sees
                nx, ny, nz = -nx, -ny, -nz
            lx, ly, lz = t[0] - px, t[1] - py, t[2] - pz
            dist = math.sqrt(lx * lx + ly * ly + lz * lz)
            nn = math.sqrt(nx * nx + ny * ny + nz * nz)
            cos = (nx * lx + ny * ly + nz * lz) / (dist * nn) if nn > 0.0 else 0.0
            qx = rt[0, 0] * -lx + rt[0, 1] * -ly + rt[0, 2] * -lz
            qy = rt[1, 0] * -lx + rt[1, 1] * -ly + rt[1, 2] * -lz
            qz = rt[2, 0] * -lx + rt[2, 1] * -ly + rt[2, 2] * -lz
            if cos > 0.0 and qz > 0.0:
                x, y = qx / qz, qy / qz
                r2 = x * x + y * y
                rad = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
                xd = x * rad + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
                yd = y * rad + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
                u = fx * xd + cx
                v = fy * yd + cy
                if -0.5 <= u < pw - 0.5 and -0.5 <= v < ph - 0.5:
                    # shadow test: nearest 2x2 texels of the projector depth map
                    su = (u + 0.5) * ssx - 0.5
                    sv = (v + 0.5) * ssy - 0.5
                    j0 = min(max(int(math.floor(su)), 0), sw - 1)
                    i0 = min(max(int(math.floor(sv)), 0), sh - 1)
                    j1 = min(j0 + 1, sw - 1)
                    i1 = min(i0 + 1, sh - 1)
                    far = max(max(smap[i0, j0], smap[i0, j1]), max(smap[i1, j0], smap[i1, j1]))
                    if qz <= far + bias or not math.isfinite(far):
                        lit[i, j] = True
                        column[i, j] = u
                        fall = cos * (ref_dist / dist) ** 2
                        if use_image:
                            s0, s1, s2 = _image_light(u, v, image, sigma, wx, wy)
                        else:
                            s0, s1, s2 = _stripe_light(u, bits, width, sigma)
                        e0 = fall * (black + (1.0 - black) * s0)
                        e1 = fall * (black + (1.0 - black) * s1)
                        e2 = fall * (black + (1.0 - black) * s2)
            e0 += ambient
            e1 += ambient
            e2 += ambient
            signal[i, j, 0] = exposure * al0 * (mix[0, 0] * e0 + mix[0, 1] * e1 + mix[0, 2] * e2)
            signal[i, j, 1] = exposure * al1 * (mix[1, 0] * e0 + mix[1, 1] * e1 + mix[1, 2] * e2)
            signal[i, j, 2] = exposure * al2 * (mix[2, 0] * e0 + mix[2, 1] * e1 + mix[2, 2] * e2)


@njit(cache=True, inline="always")
def _bilinear(tex, u, v):
    """Bilinear, border-clamped lookup of a linear float texture, v = 0 at the bottom."""
    ht, wt = tex.shape[0], tex.shape[1]
    x = u * wt - 0.5
    y = (1.0 - v) * ht - 0.5
    x0 = math.floor(x)
    y0 = math.floor(y)
    ax, ay = x - x0, y - y0
    j0 = min(max(int(x0), 0), wt - 1)
    j1 = min(max(int(x0) + 1, 0), wt - 1)
    i0 = min(max(int(y0), 0), ht - 1)
    i1 = min(max(int(y0) + 1, 0), ht - 1)
    w00, w01 = (1.0 - ax) * (1.0 - ay), ax * (1.0 - ay)
    w10, w11 = (1.0 - ax) * ay, ax * ay
    out0 = w00 * tex[i0, j0, 0] + w01 * tex[i0, j1, 0] + w10 * tex[i1, j0, 0] + w11 * tex[i1, j1, 0]
    out1 = w00 * tex[i0, j0, 1] + w01 * tex[i0, j1, 1] + w10 * tex[i1, j0, 1] + w11 * tex[i1, j1, 1]
    out2 = w00 * tex[i0, j0, 2] + w01 * tex[i0, j1, 2] + w10 * tex[i1, j0, 2] + w11 * tex[i1, j1, 2]
    return out0, out1, out2


@njit(cache=True)
def encode_kernel(img, noise, shot, read2, lut, out):
    """Noise (Gaussian approximation of Poisson shot + read), clip, gamma, 8 bits (by LUT)."""
    h, w, nc = img.shape
    noisy = noise.shape[0] == h
    top = lut.shape[0] - 1
    for i in range(h):
        for j in range(w):
            for c in range(nc):
                s = img[i, j, c]
                if noisy:
                    s += math.sqrt(max(s, 0.0) * shot + read2) * noise[i, j, c]
                s = min(max(s, 0.0), 1.0)
                out[i, j, c] = lut[int(s * top + 0.5)]
