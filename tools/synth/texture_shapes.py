"""What the texture painter draws with: the texel grid and the landmarks in the flattened
plane (mm), distances to polylines, soft steps and blobs, noise, splats, hair strands and
compositing.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from gem3d.tools.face.mean_face import uv_to_plane
from gem3d.tools.face.topology import FaceModel, boundary_loops


@dataclass(frozen=True)
class Grid:
    """Plane coordinates of the texel centres: x[c] (columns), y[r] (rows, decreasing)."""

    size: int
    x: np.ndarray  # (size,)
    y: np.ndarray  # (size,)
    px_per_mm: float

    @classmethod
    def build(cls, size: int) -> Grid:
        centres = (np.arange(size) + 0.5) / size
        # uv_to_plane is affine and axis-aligned, so X depends on u only and Y on v only.
        xy = uv_to_plane(np.column_stack([centres, 1.0 - centres]))
        return cls(size, xy[:, 0], xy[:, 1], 1.0 / abs(xy[1, 0] - xy[0, 0]))

    def window(self, lo: tuple[float, float], hi: tuple[float, float]):
        """Slices (rows, cols) of the texels in the plane box [lo, hi] and their X, Y."""
        cols = np.flatnonzero((self.x >= lo[0]) & (self.x <= hi[0]))
        rows = np.flatnonzero((self.y >= lo[1]) & (self.y <= hi[1]))
        if len(cols) == 0 or len(rows) == 0:
            return (slice(0, 0), slice(0, 0)), np.zeros((0, 0)), np.zeros((0, 0))
        win = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
        X, Y = np.meshgrid(self.x[win[1]], self.y[win[0]])
        return win, X, Y

    def pixel(self, xy: np.ndarray) -> np.ndarray:
        """Fractional (column, row) of plane points, ndarray (n, 2) -> (n, 2)."""
        xy = np.asarray(xy, dtype=np.float64)
        col = (xy[:, 0] - self.x[0]) * self.px_per_mm
        row = (self.y[0] - xy[:, 1]) * self.px_per_mm
        return np.column_stack([col, row])


@dataclass(frozen=True)
class Landmarks:
    """Feature points and openings of a model in the plane, mm."""

    points: dict[str, np.ndarray]  # feature name -> (2,)
    eyes: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]  # side -> loop, upper, lower
    slit: np.ndarray  # (k, 2) closed loop of the lip line

    @staticmethod
    @functools.lru_cache(maxsize=4)
    def build(model: FaceModel) -> Landmarks:
        uv = np.asarray(model.dense_texcoords, dtype=np.float64)
        xy = uv_to_plane(uv)
        index = dict(zip(model.feature_names, model.dense_features.tolist(), strict=True))
        xy.setflags(write=False)  # shared by every texture of this model
        points = {name: xy[v] for name, v in index.items()}
        loops = boundary_loops(model.dense_faces)

        def loop_with(name: str) -> list[int]:
            for loop in loops:
                if index[name] in loop.tolist():
                    return loop.tolist()
            raise ValueError(f"albedo_texture: no mesh boundary loop through the {name} vertex")

        eyes = {}
        for side in ("right", "left"):
            loop = loop_with(f"{side}_eye_inner")
            start = loop.index(index[f"{side}_eye_inner"])
            loop = loop[start:] + loop[:start]  # from the inner corner
            mid = loop.index(index[f"{side}_eye_outer"])
            first, second = loop[: mid + 1], loop[mid:] + loop[:1]
            upper, lower = (
                (first, second[::-1])
                if index[f"{side}_upper_lid"] in first
                else (second[::-1], first)
            )
            eyes[side] = (xy[loop], xy[upper], xy[lower])  # chains run inner -> outer
        slit = xy[loop_with("right_mouth_corner")]
        return Landmarks(points, eyes, slit)


def polyline_distance(X: np.ndarray, Y: np.ndarray, pts: np.ndarray, closed: bool):
    """Distance from points to a polyline, and the arc-length fraction of the nearest point.

    X, Y: arrays of one shape S; pts (k, 2). Returns two float32 arrays of shape S.
    """
    pts = np.asarray(pts, dtype=np.float32)
    a = pts if closed else pts[:-1]
    d = (np.roll(pts, -1, axis=0) if closed else pts[1:]) - a
    seg2 = np.maximum(np.sum(d * d, axis=1), 1e-12)
    seg = np.sqrt(seg2)
    start = np.concatenate([[0.0], np.cumsum(seg)[:-1]]).astype(np.float32)
    px = X.astype(np.float32).reshape(-1, 1) - a[:, 0]
    py = Y.astype(np.float32).reshape(-1, 1) - a[:, 1]
    t = np.clip((px * d[:, 0] + py * d[:, 1]) / seg2, 0.0, 1.0)
    px -= t * d[:, 0]
    py -= t * d[:, 1]
    d2 = px * px + py * py
    k = np.argmin(d2, axis=1)
    n = np.arange(len(k))
    arc = np.clip((start[k] + t[n, k] * seg[k]) / seg.sum(), 0.0, 1.0)
    return np.sqrt(d2[n, k]).reshape(X.shape), arc.reshape(X.shape)


def inside(X: np.ndarray, Y: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Crossing-number point-in-polygon test, arrays of shape S -> bool array S."""
    a, b = poly, np.roll(poly, -1, axis=0)
    px, py = X.ravel()[:, None], Y.ravel()[:, None]
    straddle = (a[:, 1] > py) != (b[:, 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = a[:, 0] + (py - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return (np.sum(straddle & (px < xc), axis=1) % 2 == 1).reshape(X.shape)


def step(d: np.ndarray, width: float) -> np.ndarray:
    """Smooth 1 -> 0 as the signed distance d goes from -width to +width."""
    t = np.clip(0.5 - 0.5 * d / width, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def gauss(X, Y, c, sx: float, sy: float) -> np.ndarray:
    cx, cy, sx, sy = float(c[0]), float(c[1]), float(sx), float(sy)  # keep X's dtype
    return np.exp(-0.5 * (((X - cx) / sx) ** 2 + ((Y - cy) / sy) ** 2))


def arch(t: np.ndarray, power: float) -> np.ndarray:
    """``sin(pi t) ** power`` for t in [0, 1], zero outside: a bump along a curve."""
    return np.clip(np.sin(np.pi * np.clip(t, 0.0, 1.0)), 0.0, None) ** power


def noise(rng: np.random.Generator, shape: tuple[int, int], sigma_px: float) -> np.ndarray:
    """Gaussian noise low-passed at `sigma_px` texels, unit standard deviation, float32."""
    if sigma_px < 2.5:
        n = rng.standard_normal(shape, dtype=np.float32)
        if sigma_px > 0.3:
            n = ndimage.gaussian_filter(n, sigma_px)
    else:  # blur on a grid 2 sigma / 3 apart, then interpolate (bilinear) up
        k = sigma_px / 1.5
        coarse = rng.standard_normal((int(shape[0] / k) + 5, int(shape[1] / k) + 5))
        n = ndimage.gaussian_filter(coarse, 1.5).astype(np.float32)
        for axis, size in enumerate(shape):
            x = np.arange(size) / k + 2.0
            i = x.astype(np.int64)
            w = (x - i).astype(np.float32)
            lo, hi = np.take(n, i, axis=axis), np.take(n, i + 1, axis=axis)
            w = w[:, None] if axis == 0 else w[None, :]
            n = lo + w * (hi - lo)
    return n / n.std()


def splat(shape: tuple[int, int], pix: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Bilinearly accumulate weights at fractional (column, row) pixels into an image."""
    h, w = shape
    c0, r0 = np.floor(pix[:, 0]), np.floor(pix[:, 1])
    fc, fr = pix[:, 0] - c0, pix[:, 1] - r0
    out = np.zeros(h * w)
    for dr, dc, wt in (
        (0, 0, (1 - fr) * (1 - fc)),
        (0, 1, (1 - fr) * fc),
        (1, 0, fr * (1 - fc)),
        (1, 1, fr * fc),
    ):
        r, c = r0.astype(np.int64) + dr, c0.astype(np.int64) + dc
        ok = (r >= 0) & (r < h) & (c >= 0) & (c < w)
        out += np.bincount(r[ok] * w + c[ok], weights=(weight * wt)[ok], minlength=h * w)
    return out.reshape(h, w)


def strands(
    g: Grid,
    roots: np.ndarray,
    dirs: np.ndarray,
    lengths: np.ndarray,
    width: float,
    bend: np.ndarray | None = None,
    samples: int = 24,
) -> np.ndarray:
    """Fractional cover of the texels by hairs: straight (or bent) tapering strokes.

    roots, dirs: (n, 2) plane points and unit directions; lengths (n,) mm; width mm;
    bend: (n, 2) extra displacement at the tip, growing quadratically along the hair.
    """
    s = (np.arange(samples) + 0.5) / samples
    pts = roots[:, None, :] + dirs[:, None, :] * (lengths[:, None] * s)[..., None]
    if bend is not None:
        pts = pts + bend[:, None, :] * (s**2)[None, :, None]
    area = width * (lengths[:, None] / samples) * (1.2 - 0.8 * s)  # mm^2, tapering
    cover = splat((g.size, g.size), g.pixel(pts.reshape(-1, 2)), area.ravel())
    return cover * g.px_per_mm**2


def along(chain: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points and unit tangents at arc-length fractions t of a polyline (k, 2)."""
    seg = np.hypot(*np.diff(chain, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    pts = np.column_stack([np.interp(t, s, chain[:, 0]), np.interp(t, s, chain[:, 1])])
    k = np.clip(np.searchsorted(s, t) - 1, 0, len(seg) - 1)
    tangent = (chain[k + 1] - chain[k]) / seg[k, None]
    return pts, tangent


def rotate(v: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate vectors (n, 2) counter-clockwise by angles (n,) in radians."""
    c, s = np.cos(angle), np.sin(angle)
    return np.column_stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]])


def over(col: np.ndarray, alpha: np.ndarray, layer: np.ndarray) -> None:
    """Composite, in place, a colour (3,) or (H, W, 3) with alpha (H, W) over col (H, W, 3)."""
    rows, cols = np.flatnonzero(alpha.any(axis=1)), np.flatnonzero(alpha.any(axis=0))
    if len(rows) == 0:
        return
    box = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
    a = np.clip(alpha[box], 0.0, 1.0).astype(col.dtype)[..., None]
    layer = np.asarray(layer, dtype=col.dtype)
    col[box] = col[box] * (1.0 - a) + (layer[box] if layer.ndim == 3 else layer) * a
