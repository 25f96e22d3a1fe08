"""Per-subject albedo textures in the generic model's uv space.

A texture is painted in the flattened frontal plane (`uv_to_plane`, mm) of the texel
grid, anchored on the plane positions of the model's 22 feature points and on its
openings (the eye holes and the lip slit, from `boundary_loops`), so it follows the
topology. Layers, bottom to top:

* skin: a two-chromophore model (`skin_reflectance`: optical densities of melanin and
  of haemoglobin, which the melanin screens, add per channel) with melanin and
  haemoglobin maps that vary at several scales (blotches, mottling,
  cheek flush, a redder nose tip, periorbital darkening, freckles, moles) times a fine
  detail map (pores, mottling);
* lips: the vermilion between the outer lip contours through the lip feature points,
  redder, with vertical lip lines, a dark lip line and darker commissures;
* nose: a darker alar crease around each wing and dark nostrils under the tip;
* stubble (some male subjects): a faint beard shadow with follicle dots;
* eyebrows: a band through the three brow feature points filled with hair strands;
* eyes: the openings dark, a dark upper lash line with lashes, a fainter lower one and
  a lid crease.

Every layer has smooth edges, and every random choice comes from the caller's
generator, so a texture is a function of (model, traits, generator state).

Texel ``(r, c)`` of a ``size x size`` texture has its centre at
``u = (c + 0.5) / size``, ``v = 1 - (r + 0.5) / size`` (v = 0 at the bottom row), the
convention of `gem3d.tools.face.render` and of the capture simulator.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, fields

import numpy as np
from scipy import ndimage

from gem3d.tools.face.mean_face import uv_to_plane
from gem3d.tools.face.topology import FaceModel, boundary_loops

__all__ = [
    "BASE_OD",
    "HAEMOGLOBIN_OD",
    "MELANIN_OD",
    "MELANIN_SCREENING",
    "SEXES",
    "SkinTraits",
    "albedo_texture",
    "linear_to_srgb",
    "sample_traits",
    "skin_reflectance",
    "srgb_to_linear",
]

SEXES = ("female", "male", "unknown")

# Optical densities (natural log) per sRGB channel of unpigmented skin and of one unit of
# epidermal melanin and of dermal haemoglobin (broad-band approximations).
BASE_OD = np.array([0.03, 0.22, 0.56])
MELANIN_OD = np.array([0.62, 0.85, 1.00])
HAEMOGLOBIN_OD = np.array([0.10, 0.45, 0.28])
MELANIN_SCREENING = 0.4
for _a in (BASE_OD, MELANIN_OD, HAEMOGLOBIN_OD):
    _a.setflags(write=False)

_LIP_SCALE = 0.88  # the vermilion, thin and translucent, reflects less than skin
_LIP_MELANIN = 0.2  # the vermilion's own brownish tone, added to the skin's melanin
_EYE_LIN = np.array([0.010, 0.007, 0.007])  # the eye openings (seen as shadowed eyes)
_NOSTRIL_LIN = np.array([0.025, 0.014, 0.012])

# Skin types (roughly Fitzpatrick I-VI): population share, melanin range, and the
# chances of the brow colours in _BROW_SRGB.
_SKIN_TYPES = (
    (0.12, (0.08, 0.22), (0.05, 0.15, 0.25, 0.25, 0.18, 0.12)),
    (0.20, (0.22, 0.40), (0.08, 0.25, 0.30, 0.20, 0.12, 0.05)),
    (0.22, (0.40, 0.75), (0.20, 0.40, 0.25, 0.10, 0.04, 0.01)),
    (0.18, (0.75, 1.20), (0.55, 0.40, 0.05, 0.00, 0.00, 0.00)),
    (0.14, (1.20, 1.90), (0.70, 0.30, 0.00, 0.00, 0.00, 0.00)),
    (0.14, (1.90, 3.30), (0.85, 0.15, 0.00, 0.00, 0.00, 0.00)),
)
# black, dark brown, brown, light brown, blond, red (brows are darker than scalp hair)
_BROW_SRGB = (
    (0.15, 0.12, 0.11),
    (0.24, 0.18, 0.14),
    (0.36, 0.26, 0.19),
    (0.48, 0.36, 0.26),
    (0.59, 0.47, 0.33),
    (0.55, 0.31, 0.19),
)


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """sRGB transfer function inverse: values in [0, 1] (any shape) to linear light."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(c: np.ndarray) -> np.ndarray:
    """sRGB transfer function: linear values in [0, 1] (any shape) to sRGB in [0, 1]."""
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


@functools.cache
def _srgb_lut() -> np.ndarray:
    """uint8 sRGB codes of 16384 evenly spaced linear values in [0, 1]."""
    return np.round(255.0 * linear_to_srgb(np.linspace(0.0, 1.0, 16384))).astype(np.uint8)


def skin_reflectance(melanin: np.ndarray, haemoglobin: np.ndarray, dtype=np.float64) -> np.ndarray:
    """Linear RGB reflectance of the two-chromophore skin model.

    The optical density is ``BASE_OD + melanin * MELANIN_OD + blood * HAEMOGLOBIN_OD``,
    where the epidermal melanin screens the dermal blood:
    ``blood = haemoglobin / (1 + MELANIN_SCREENING * melanin)``.

    Parameters
    ----------
    melanin, haemoglobin : array_like of the same shape S
        Chromophore amounts (about 0.1 for very fair to 3 for very dark skin; 0.2 to 1
        for haemoglobin, 2 to 4 in the lips).
    dtype : numpy float type
        Of the computation and the result.

    Returns
    -------
    ndarray of shape S + (3,)
        Linear reflectance in (0, 1).
    """
    m = np.asarray(melanin, dtype=dtype)[..., None]
    h = np.asarray(haemoglobin, dtype=dtype)[..., None] / (1 + MELANIN_SCREENING * m)
    od = BASE_OD.astype(dtype) + m * MELANIN_OD.astype(dtype) + h * HAEMOGLOBIN_OD.astype(dtype)
    return np.exp(-od)


_TRAIT_RANGES = {  # valid values of the SkinTraits fields
    "melanin": (0.05, 3.5),
    "haemoglobin": (0.1, 1.2),
    "brow_density": (0.2, 1.0),
    "brow_thickness": (4.0, 14.0),
    "lip_redness": (1.0, 4.5),
    "lip_pigment": (0.5, 1.6),
    "freckles": (0.0, 1.0),
    "moles": (0, 12),
    "blotchiness": (0.0, 1.0),
    "pores": (0.0, 1.0),
    "flush": (0.0, 1.0),
    "under_eye": (0.0, 1.0),
    "stubble": (0.0, 1.0),
}


@dataclass(frozen=True)
class SkinTraits:
    """Appearance parameters of one subject's face.

    Attributes
    ----------
    melanin : float
        Epidermal melanin, 0.05 (very fair) to 3.5 (very dark); see `skin_reflectance`.
    haemoglobin : float
        Dermal blood, 0.1 (pale) to 1.2 (ruddy).
    brow_rgb : tuple of 3 floats
        sRGB colour in [0, 1] of brow hair (also lashes, darkened, and stubble).
    brow_density : float
        Hair cover of the brows, 0.2 (sparse) to 1.
    brow_thickness : float
        Height of the brow at its inner head, mm (4 to 14); it tapers to the tail.
    lip_redness : float
        Haemoglobin added in the vermilion (1 to 4.5).
    lip_pigment : float
        Melanin of the vermilion relative to the skin's (0.5 to 1.6).
    freckles : float
        Freckle density, 0 (none) to 1 (many, over the nose and cheeks).
    moles : int
        Number of moles (0 to 12).
    blotchiness : float
        Unevenness of tone, 0 to 1.
    pores : float
        Visibility of pores, 0 to 1.
    flush : float
        Extra haemoglobin on the cheeks (0 to 1).
    under_eye : float
        Periorbital darkening, 0 to 1.
    stubble : float
        Beard shadow on the jaw, chin and upper lip, 0 (none) to 1.
    """

    melanin: float = 0.35
    haemoglobin: float = 0.5
    brow_rgb: tuple[float, float, float] = (0.24, 0.18, 0.14)
    brow_density: float = 0.8
    brow_thickness: float = 9.0
    lip_redness: float = 2.6
    lip_pigment: float = 1.0
    freckles: float = 0.0
    moles: int = 2
    blotchiness: float = 0.5
    pores: float = 0.5
    flush: float = 0.3
    under_eye: float = 0.3
    stubble: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "brow_rgb":
                rgb = np.asarray(value, dtype=np.float64)
                if rgb.shape != (3,) or not np.all((rgb >= 0) & (rgb <= 1)):
                    raise ValueError(
                        f"SkinTraits.brow_rgb: expected 3 values in [0, 1], got {value}"
                    )
                continue
            lo, hi = _TRAIT_RANGES[f.name]
            if not lo <= value <= hi:
                raise ValueError(
                    f"SkinTraits.{f.name}: expected a value in [{lo}, {hi}], got {value}"
                )

    @property
    def skin_rgb(self) -> tuple[float, float, float]:
        """Mean sRGB colour in [0, 1] of the bare skin (before detail and regions)."""
        return tuple(
            float(c) for c in linear_to_srgb(skin_reflectance(self.melanin, self.haemoglobin))
        )

    @property
    def lip_rgb(self) -> tuple[float, float, float]:
        """Mean sRGB colour in [0, 1] of the vermilion."""
        melanin = _LIP_MELANIN + self.melanin * self.lip_pigment
        lin = skin_reflectance(melanin, self.haemoglobin + self.lip_redness)
        lin *= _LIP_SCALE
        return tuple(float(c) for c in linear_to_srgb(lin))


def sample_traits(rng: np.random.Generator, sex: str) -> SkinTraits:
    """Draw a plausible subject's appearance.

    Skin types follow a broad mix from very fair to very dark; brow colour depends on
    the skin type (blond and red brows only on fairer skin), freckles are common on
    fair skin, lips are darker on darker skin, and about half of the male subjects have
    stubble.

    Parameters
    ----------
    rng : numpy.random.Generator
    sex : {"female", "male", "unknown"}
        "unknown" picks either at random.

    Returns
    -------
    SkinTraits
    """
    if sex not in SEXES:
        raise ValueError(f"sample_traits: sex must be one of {', '.join(SEXES)}, got {sex!r}")
    male = sex == "male" or (sex == "unknown" and rng.random() < 0.5)
    shares = np.array([t[0] for t in _SKIN_TYPES])
    k = int(rng.choice(len(_SKIN_TYPES), p=shares / shares.sum()))
    _, (m_lo, m_hi), brow_p = _SKIN_TYPES[k]
    melanin = rng.uniform(m_lo, m_hi) * (1.05 if male else 1.0)
    haemoglobin = np.clip(rng.normal(0.56 if male else 0.5, 0.12), 0.2, 0.9)
    brow = np.asarray(_BROW_SRGB[int(rng.choice(len(_BROW_SRGB), p=brow_p))])
    brow = np.clip(brow * rng.uniform(0.88, 1.1, 3) * rng.uniform(0.9, 1.1), 0.0, 1.0)
    freckly = rng.random() < (0.6, 0.35, 0.12, 0.04, 0.02, 0.01)[k]
    stubbly = male and rng.random() < 0.5
    return SkinTraits(
        melanin=float(melanin),
        haemoglobin=float(haemoglobin),
        brow_rgb=tuple(float(c) for c in brow),
        brow_density=float(np.clip(rng.uniform(0.6, 1.0) + (0.05 if male else 0.0), 0.2, 1.0)),
        brow_thickness=float(np.clip(rng.normal(10.0 if male else 8.5, 1.0), 6.0, 13.0)),
        lip_redness=float(rng.uniform(2.0, 3.2) - 0.2 * male),
        lip_pigment=float(np.clip(rng.uniform(0.8, 1.05) + 0.12 * min(melanin, 2.5), 0.5, 1.6)),
        freckles=float(rng.uniform(0.3, 1.0) if freckly else rng.uniform(0.0, 0.08)),
        moles=int(min(rng.poisson(2.0), 12)),
        blotchiness=float(rng.uniform(0.2, 0.9)),
        pores=float(np.clip(rng.uniform(0.3, 0.9) + 0.1 * male, 0.0, 1.0)),
        flush=float(rng.uniform(0.1, 0.6)),
        under_eye=float(rng.uniform(0.1, 0.7)),
        stubble=float(rng.uniform(0.35, 1.0) if stubbly else 0.0),
    )


# ---------------------------------------------------------------------------------------
# Geometry of the texel grid and of the model's landmarks, in the flattened plane (mm).


@dataclass(frozen=True)
class _Grid:
    """Plane coordinates of the texel centres: x[c] (columns), y[r] (rows, decreasing)."""

    size: int
    x: np.ndarray  # (size,)
    y: np.ndarray  # (size,)
    px_per_mm: float

    @classmethod
    def build(cls, size: int) -> _Grid:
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
class _Landmarks:
    """Feature points and openings of a model in the plane, mm."""

    points: dict[str, np.ndarray]  # feature name -> (2,)
    eyes: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]  # side -> loop, upper, lower
    slit: np.ndarray  # (k, 2) closed loop of the lip line

    @staticmethod
    @functools.lru_cache(maxsize=4)
    def build(model: FaceModel) -> _Landmarks:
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
        return _Landmarks(points, eyes, slit)


def _polyline_distance(X: np.ndarray, Y: np.ndarray, pts: np.ndarray, closed: bool):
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


def _inside(X: np.ndarray, Y: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Crossing-number point-in-polygon test, arrays of shape S -> bool array S."""
    a, b = poly, np.roll(poly, -1, axis=0)
    px, py = X.ravel()[:, None], Y.ravel()[:, None]
    straddle = (a[:, 1] > py) != (b[:, 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = a[:, 0] + (py - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return (np.sum(straddle & (px < xc), axis=1) % 2 == 1).reshape(X.shape)


def _step(d: np.ndarray, width: float) -> np.ndarray:
    """Smooth 1 -> 0 as the signed distance d goes from -width to +width."""
    t = np.clip(0.5 - 0.5 * d / width, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _gauss(X, Y, c, sx: float, sy: float) -> np.ndarray:
    cx, cy, sx, sy = float(c[0]), float(c[1]), float(sx), float(sy)  # keep X's dtype
    return np.exp(-0.5 * (((X - cx) / sx) ** 2 + ((Y - cy) / sy) ** 2))


def _arch(t: np.ndarray, power: float) -> np.ndarray:
    """``sin(pi t) ** power`` for t in [0, 1], zero outside: a bump along a curve."""
    return np.clip(np.sin(np.pi * np.clip(t, 0.0, 1.0)), 0.0, None) ** power


def _noise(rng: np.random.Generator, shape: tuple[int, int], sigma_px: float) -> np.ndarray:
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


def _splat(shape: tuple[int, int], pix: np.ndarray, weight: np.ndarray) -> np.ndarray:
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


def _strands(
    g: _Grid,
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
    cover = _splat((g.size, g.size), g.pixel(pts.reshape(-1, 2)), area.ravel())
    return cover * g.px_per_mm**2


def _along(chain: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points and unit tangents at arc-length fractions t of a polyline (k, 2)."""
    seg = np.hypot(*np.diff(chain, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    pts = np.column_stack([np.interp(t, s, chain[:, 0]), np.interp(t, s, chain[:, 1])])
    k = np.clip(np.searchsorted(s, t) - 1, 0, len(seg) - 1)
    tangent = (chain[k + 1] - chain[k]) / seg[k, None]
    return pts, tangent


def _rotate(v: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate vectors (n, 2) counter-clockwise by angles (n,) in radians."""
    c, s = np.cos(angle), np.sin(angle)
    return np.column_stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]])


def _over(col: np.ndarray, alpha: np.ndarray, layer: np.ndarray) -> None:
    """Composite, in place, a colour (3,) or (H, W, 3) with alpha (H, W) over col (H, W, 3)."""
    rows, cols = np.flatnonzero(alpha.any(axis=1)), np.flatnonzero(alpha.any(axis=0))
    if len(rows) == 0:
        return
    box = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
    a = np.clip(alpha[box], 0.0, 1.0).astype(col.dtype)[..., None]
    layer = np.asarray(layer, dtype=col.dtype)
    col[box] = col[box] * (1.0 - a) + (layer[box] if layer.ndim == 3 else layer) * a


class _Painter:
    """The maps of one texture: chromophores, detail, and layers over the skin."""

    def __init__(self, model: FaceModel, traits: SkinTraits, rng: np.random.Generator, size: int):
        self.g = _Grid.build(size)
        self.lm = _Landmarks.build(model)
        self.t = traits
        self.rng = rng
        self.shape = (size, size)
        self.X, self.Y = np.meshgrid(self.g.x.astype(np.float32), self.g.y.astype(np.float32))
        f32 = np.float32
        self.melanin = np.full(self.shape, traits.melanin, f32)
        self.haemoglobin = np.full(self.shape, traits.haemoglobin, f32)
        self.detail = np.ones(self.shape, f32)  # multiplies the skin's reflectance
        self.late = np.ones(self.shape, f32)  # multiplies skin and lips (creases, lip line)
        self.lip_alpha = np.zeros(self.shape, f32)
        self.lip_colour = np.zeros(self.shape + (3,), f32)
        self.layers: list[tuple[np.ndarray, np.ndarray]] = []  # (alpha, linear colour)

    def mm(self, sigma: float) -> float:
        """Texels of a length in mm."""
        return sigma * self.g.px_per_mm

    def blob(self, field: np.ndarray, c, sx: float, sy: float, amplitude: float) -> None:
        """Add a Gaussian of peak `amplitude` at plane point c (sigmas in mm) to a map."""
        win, X, Y = self.g.window(
            (c[0] - 3.5 * sx, c[1] - 3.5 * sy), (c[0] + 3.5 * sx, c[1] + 3.5 * sy)
        )
        field[win] += amplitude * _gauss(X, Y, c, sx, sy)

    def spots(self, n: int, lo, hi, accept, sigma_mm: float, amplitude: np.ndarray):
        """Gaussian spots of peak `amplitude` at n random plane points where `accept`."""
        rng = self.rng
        pts = rng.uniform(lo, hi, (n, 2))
        keep = rng.random(n) < accept(pts[:, 0], pts[:, 1])
        pts, amplitude = pts[keep], amplitude[keep]
        img = _splat(self.shape, self.g.pixel(pts), amplitude)
        sigma = max(self.mm(sigma_mm), 0.6)
        return ndimage.gaussian_filter(img, sigma) * (2.0 * np.pi * sigma**2)

    # -- skin ---------------------------------------------------------------------------

    def skin(self) -> None:
        t, p, rng, X, Y = self.t, self.lm.points, self.rng, self.X, self.Y
        b = t.blotchiness
        # uneven tone: pigment and blood vary at several scales
        blotches = 0.07 * _noise(rng, self.shape, self.mm(16))
        blotches += 0.04 * _noise(rng, self.shape, self.mm(4))
        self.melanin *= np.exp(b * blotches)
        blotches = 0.25 * _noise(rng, self.shape, self.mm(8))
        blotches += 0.10 * _noise(rng, self.shape, self.mm(2))
        self.haemoglobin *= np.exp(b * blotches)
        eye_y = 0.5 * (p["right_upper_lid"][1] + p["right_lower_lid"][1])
        wing = p["left_nose_wing"]
        for side in ("right", "left"):
            lid = p[f"{side}_upper_lid"]
            cheek = (1.25 * lid[0], eye_y + 0.7 * (wing[1] - eye_y))
            self.blob(self.haemoglobin, cheek, 13.0, 10.0, t.flush)
        tip, chin = p["nose_tip"], p["chin"]
        mouth = 0.5 * (p["upper_lip"] + p["lower_lip"])
        self.blob(self.haemoglobin, tip, 7.0, 6.0, 0.22)
        self.blob(self.haemoglobin, (chin[0], 0.5 * (chin[1] + mouth[1])), 14.0, 10.0, 0.08)
        self.blob(self.melanin, mouth, 26.0, 16.0, 0.08 * t.melanin)

        # fine grain and pores everywhere; large sebaceous pores on the nose; a dimpled chin
        self.detail *= np.exp(0.03 * _noise(rng, self.shape, self.mm(0.35)))
        self.melanin *= np.exp(0.04 * _noise(rng, self.shape, self.mm(1.0)))
        lo, hi = (self.g.x[0], self.g.y[-1]), (self.g.x[-1], self.g.y[0])
        n = int(0.6 * (hi[0] - lo[0]) * (hi[1] - lo[1]))
        pores = self.spots(n, lo, hi, self._pore_map, 0.15, rng.uniform(0.3, 1.0, n))
        self.detail *= np.exp(-(0.05 + 0.12 * t.pores) * pores)
        nw = abs(p["left_nose_wing"][0] - tip[0])
        box = (tip[0] - 1.6 * nw, tip[1] - 0.6 * nw), (tip[0] + 1.6 * nw, tip[1] + 2.5 * nw)
        n = int(0.6 * (box[1][0] - box[0][0]) * (box[1][1] - box[0][1]))
        nose_pores = self.spots(n, *box, self._nose_map, 0.22, rng.uniform(0.3, 1.0, n))
        self.detail *= np.exp(-(0.08 + 0.15 * t.pores) * nose_pores)
        win, X, Y = self.g.window(*box)
        grain = _noise(rng, X.shape, self.mm(0.3)) * self._nose_map(X, Y)
        self.detail[win] *= np.exp((0.04 + 0.04 * t.pores) * grain)
        win, X, Y = self.g.window((chin[0] - 45, chin[1] - 35), (chin[0] + 45, chin[1] + 35))
        chin_w = _gauss(X, Y, chin, 14.0, 10.0)
        self.detail[win] *= np.exp(0.11 * chin_w * _noise(rng, X.shape, self.mm(0.4)))

        # freckles over the nose and cheeks (and some on the forehead); moles anywhere
        n = int(rng.poisson(1200 * t.freckles))
        freckles = self.spots(
            n,
            (-75.0, -80.0),
            (75.0, 60.0),
            self._freckle_map,
            0.55,
            rng.uniform(0.25, 1.0, n) * rng.choice([1.0, 1.8], n, p=[0.8, 0.2]),
        )
        self.melanin += (0.4 + 0.5 * t.melanin) * freckles
        for _ in range(t.moles):
            for _try in range(20):
                c = rng.uniform((-65.0, -105.0), (65.0, 55.0))
                if min(np.hypot(*(q - c)) for q in p.values()) > 5.0:
                    break
            sigma, strength = rng.uniform(0.5, 1.1), rng.uniform(0.8, 1.6)
            self.blob(self.melanin, c, sigma, sigma, strength * (0.6 + 0.5 * t.melanin))

    def _pore_map(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        p = self.lm.points
        tip, chin = p["nose_tip"], p["chin"]
        w = 0.35 + 0.5 * _gauss(x, y, tip, 9.0, 8.0)
        w += 0.3 * _gauss(x, y, (0.0, 0.5 * (p["left_brow_mid"][1] + 70.0)), 40.0, 15.0)
        w += 0.3 * _gauss(x, y, (chin[0], chin[1] + 12.0), 16.0, 12.0)
        for side in ("right", "left"):
            wing = p[f"{side}_nose_wing"]
            w += 0.3 * _gauss(x, y, (wing[0] * 1.8, wing[1] + 8.0), 12.0, 12.0)
        return np.clip(w, 0.0, 1.0)

    def _nose_map(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        p = self.lm.points
        tip, wing = p["nose_tip"], p["left_nose_wing"]
        nw = abs(wing[0] - tip[0])
        w = _gauss(x, y, tip + (0.0, 0.2 * nw), 0.5 * nw, 0.6 * nw)
        for side in ("right", "left"):
            w += 0.8 * _gauss(x, y, p[f"{side}_nose_wing"], 0.35 * nw, 0.35 * nw)
        return np.clip(w, 0.0, 1.0)

    def _freckle_map(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        p = self.lm.points
        tip, bridge_y = p["nose_tip"], 0.5 * p["nose_tip"][1]
        w = 0.9 * _gauss(x, y, (0.0, bridge_y), 12.0, 14.0)
        w += 0.15 * _gauss(x, y, (0.0, 45.0), 45.0, 20.0) + 0.08
        for side in ("right", "left"):
            lid = p[f"{side}_lower_lid"]
            w += 0.8 * _gauss(x, y, (1.1 * lid[0], 0.5 * (lid[1] + tip[1])), 14.0, 11.0)
        return np.clip(w, 0.0, 1.0)

    # -- eyes ---------------------------------------------------------------------------

    def eyes(self) -> None:
        t, p, rng = self.t, self.lm.points, self.rng
        opening = np.zeros(self.shape)
        lash_line = np.zeros(self.shape)
        roots, dirs, lengths, bends = [], [], [], []
        for side, sgn in (("right", -1.0), ("left", 1.0)):
            loop, upper, lower = self.lm.eyes[side]
            inner, outer = upper[0], upper[-1]
            height = p[f"{side}_upper_lid"][1] - p[f"{side}_lower_lid"][1]
            # the upper lash line runs on past the outer corner, a little upward
            out = outer - upper[-2]
            wing = (
                outer
                + 0.25 * height * _rotate((out / np.hypot(*out))[None], np.array([0.3 * sgn]))[0]
            )
            upper_ext = np.vstack([upper, wing])
            t_outer = 1.0 - np.hypot(*(wing - outer)) / np.sum(
                np.hypot(*np.diff(upper_ext, axis=0).T)
            )

            win, X, Y = self.g.window(loop.min(0) - 1.4 * height, loop.max(0) + 1.4 * height)
            d, _ = _polyline_distance(X, Y, loop, closed=True)
            signed = np.where(_inside(X, Y, loop), -d, d)
            du, tu = _polyline_distance(X, Y, upper_ext, closed=False)
            dl, tl = _polyline_distance(X, Y, lower, closed=False)
            above = (du < dl) & (signed > 0)
            below = (dl <= du) & (signed > 0)
            opening[win] = np.maximum(opening[win], _step(signed, 0.12))

            taper = np.clip((1.0 - tu) / (1.0 - t_outer), 0.0, 1.0)
            w_up = (0.25 + 0.45 * np.minimum(tu, t_outer)) * np.where(tu > t_outer, taper, 1.0)
            w_lo = 0.22 + 0.1 * tl
            line = np.maximum(0.92 * _step(du - w_up, 0.18), 0.4 * _step(dl - w_lo, 0.15))
            lash_line[win] = np.maximum(lash_line[win], line)

            crease_d = 0.72 * height
            arch = _arch(tu / t_outer, 0.7)
            crease = np.exp(-0.5 * ((du - crease_d) / (0.1 * height)) ** 2) * arch * above
            lid = _step(du - crease_d, 1.0) * above
            under = np.exp(-0.5 * ((dl - 0.5 * height) / (0.3 * height)) ** 2) * below
            under *= _arch(tl, 0.5)
            self.melanin[win] *= 1.0 + 0.06 * lid + 0.45 * t.under_eye * under
            self.melanin[win] += (0.08 + 0.15 * t.melanin) * crease
            self.haemoglobin[win] += 0.12 * lid + 0.15 * t.under_eye * under
            self.late[win] *= 1.0 - 0.07 * crease
            # pink, slightly shadowed inner canthus
            canthus = _gauss(X, Y, inner, 0.18 * height, 0.18 * height) * (signed > 0)
            self.haemoglobin[win] += 0.6 * canthus

            # lashes: upper ones denser and longer toward the outer corner, curling up
            n = int(rng.integers(80, 120))
            s = 0.05 + 0.95 * rng.random(n) ** 0.8
            base, tangent = _along(upper, s)
            normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
            normal *= np.sign(normal[:, 1:2] + 1e-9)  # away from the opening: up
            tilt = np.deg2rad(10.0 + 45.0 * s)[:, None]  # toward the outer corner
            roots.append(base + 0.15 * normal)
            dirs.append(np.cos(tilt) * normal + np.sin(tilt) * tangent)
            lengths.append(rng.uniform(0.15, 0.3, n) * height * (0.6 + 0.6 * s))
            bends.append(np.column_stack([np.zeros(n), 0.25 * lengths[-1]]))
            n = int(rng.integers(30, 50))
            s = 0.15 + 0.85 * rng.random(n)
            base, tangent = _along(lower, s)
            normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
            normal *= -np.sign(normal[:, 1:2] + 1e-9)  # down
            roots.append(base + 0.1 * normal)
            tilt = np.deg2rad(25.0 * s)[:, None]
            dirs.append(np.cos(tilt) * normal + np.sin(tilt) * tangent)
            lengths.append(rng.uniform(0.06, 0.14, n) * height)
            bends.append(np.zeros((n, 2)))
        cover = _strands(
            self.g,
            np.vstack(roots),
            np.vstack(dirs),
            np.concatenate(lengths),
            0.09,
            np.vstack(bends),
            samples=12,
        )
        lash = np.maximum(lash_line, 1.0 - np.exp(-1.5 * cover))
        lash_colour = srgb_to_linear(np.asarray(t.brow_rgb)) * 0.45
        self.layers.append((lash, lash_colour))
        self.layers.append((opening, _EYE_LIN))

    # -- brows --------------------------------------------------------------------------

    def brows(self) -> None:
        t, p, rng = self.t, self.lm.points, self.rng
        tint = np.zeros(self.shape)
        roots, dirs, lengths, bends = [], [], [], []
        for side, sgn in (("right", -1.0), ("left", 1.0)):
            pts = np.array([p[f"{side}_brow_{k}"] for k in ("inner", "mid", "outer")])
            a = sgn * pts[:, 0]  # lateral coordinate, increasing outward
            coef = np.polyfit(a, pts[:, 1], 2)
            slope_coef = np.polyder(coef)
            head, tail = a[0] - 2.0, a[2] + 3.0
            span = tail - head

            def height(s, thick=t.brow_thickness):
                s = np.clip(s, 0.0, 1.0)
                return thick * (0.8 + 0.2 * np.clip(s / 0.12, 0.0, 1.0)) * (1.0 - 0.62 * s**1.5)

            ys = np.polyval(coef, np.linspace(head, tail, 20))
            lo = (min(sgn * head, sgn * tail) - 3.0, ys.min() - t.brow_thickness)
            hi = (max(sgn * head, sgn * tail) + 3.0, ys.max() + t.brow_thickness)
            win, X, Y = self.g.window(lo, hi)
            A = sgn * X
            s = (A - head) / span
            slope = np.polyval(slope_coef, A)
            across = (Y - np.polyval(coef, A)) / np.sqrt(1.0 + slope**2)
            env = _step(np.abs(across) - 0.5 * height(s), 0.7)
            env *= _step(-s * span, 1.0) * _step((s - 1.0) * span, 1.8)
            tint[win] = np.maximum(tint[win], env)

            # hairs grow in small clumps that share a root region and a direction
            n_clumps, per_clump = int(rng.poisson(150 * t.brow_density * t.brow_thickness / 9)), 3
            n = n_clumps * per_clump
            s = np.repeat(rng.random(n_clumps) ** 0.9, per_clump) + rng.normal(0, 0.006, n)
            w = np.repeat(rng.uniform(-1.0, 1.0, n_clumps), per_clump) + rng.normal(0, 0.06, n)
            s, w = np.clip(s, 0.0, 1.0), np.clip(w, -1.0, 1.0)
            jitter = np.repeat(rng.normal(0, 10, n_clumps), per_clump) + rng.normal(0, 3, n)
            ar = head + s * span
            slope = np.polyval(slope_coef, ar)
            tangent = np.column_stack([np.full(n, sgn), slope]) / np.sqrt(1 + slope**2)[:, None]
            normal = np.column_stack([-slope * sgn, np.ones(n)]) / np.sqrt(1 + slope**2)[:, None]
            body = np.clip((s - 0.04) / 0.22, 0.0, 1.0)
            theta = np.deg2rad((1 - body) * 75.0 + body * (8.0 - 28.0 * w) + jitter)
            roots.append(
                np.column_stack([sgn * ar, np.polyval(coef, ar)])
                + (0.45 * w * height(s))[:, None] * normal
            )
            dirs.append(np.cos(theta)[:, None] * tangent + np.sin(theta)[:, None] * normal)
            lengths.append((3.5 + 3.5 * body) * rng.uniform(0.75, 1.25, n))
            bends.append(-0.15 * lengths[-1][:, None] * normal)
        cover = _strands(
            self.g,
            np.vstack(roots),
            np.vstack(dirs),
            np.concatenate(lengths),
            0.1,
            np.vstack(bends),
        )
        alpha = 1.0 - (1.0 - 0.3 * t.brow_density * tint) * np.exp(-1.4 * cover)
        self.layers.append((alpha, srgb_to_linear(np.asarray(t.brow_rgb))))

    # -- mouth --------------------------------------------------------------------------

    def lips(self) -> None:
        t, p, rng = self.t, self.lm.points, self.rng
        right, left = p["right_mouth_corner"], p["left_mouth_corner"]
        top, bottom = p["upper_lip"], p["lower_lip"]
        x0, half = 0.5 * (right[0] + left[0]), 0.5 * (left[0] - right[0])
        gradient = (left[1] - right[1]) / (left[0] - right[0])

        def slit(x):
            return right[1] + (x - right[0]) * gradient

        h_up, h_lo = top[1] - slit(top[0]), slit(bottom[0]) - bottom[1]
        win, X, Y = self.g.window(
            (x0 - half - 8.0, bottom[1] - 6.0), (x0 + half + 8.0, top[1] + 6.0)
        )
        s = np.abs(X - x0) / half
        q = np.clip(s, 0.0, 1.0)
        bow = (1.0 + 0.22 * np.exp(-(((q - 0.25) / 0.12) ** 2))) * (
            1.0 - 0.14 * np.exp(-((q / 0.05) ** 2))
        )
        bow0 = (1.0 + 0.22 * np.exp(-((0.25 / 0.12) ** 2))) * 0.86
        up = slit(X) + h_up * (1.0 - q**2) ** 0.75 * bow / bow0
        lo = slit(X) - h_lo * (1.0 - q**2.2) ** 0.6
        dx = self.g.x[1] - self.g.x[0]
        cos_up = 1.0 / np.sqrt(1.0 + (np.gradient(up, axis=1) / dx) ** 2)
        cos_lo = 1.0 / np.sqrt(1.0 + (np.gradient(lo, axis=1) / dx) ** 2)
        d_up, d_lo = (Y - up) * cos_up, (lo - Y) * cos_lo
        alpha = _step(d_up, 0.3) * _step(d_lo, 0.35) * _step((s - 1.0) * half, 0.5)
        self.lip_alpha[win] = alpha

        # the vermilion: more blood, the skin's melanin scaled, redder toward the lip line,
        # with fine vertical lip lines
        ds = Y - slit(X)
        inner = np.exp(-0.5 * (ds / (0.45 * np.where(ds > 0, h_up, h_lo))) ** 2)
        melanin = _LIP_MELANIN + self.melanin[win] * t.lip_pigment * (
            1.0 + 0.1 * (ds > 0) * min(t.melanin, 1.0)
        )
        blood = self.haemoglobin[win] + t.lip_redness * (0.85 + 0.3 * inner)
        lines = rng.standard_normal(X.shape)
        lines = ndimage.gaussian_filter(lines, (self.mm(0.9), max(self.mm(0.15), 0.5)))
        lines *= (0.7 + 0.3 * np.abs(_noise(rng, X.shape, self.mm(2.0)))) / lines.std()
        blood *= np.exp(0.06 * _noise(rng, X.shape, self.mm(1.5)))
        grain = _noise(rng, X.shape, self.mm(0.35))
        shade = np.exp(0.1 * lines + 0.05 * grain) * (
            1.0 - 0.08 * np.exp(-0.5 * (np.minimum(d_up, d_lo) / 0.6) ** 2)
        )
        lip = _LIP_SCALE * skin_reflectance(melanin, blood, np.float32)
        self.lip_colour[win] = lip * shade[..., None]
        # the white roll: paler skin just above the upper vermilion border
        roll = np.exp(-0.5 * ((d_up - 0.6) / 0.4) ** 2) * (d_up > 0) * (1.0 - q**2)
        self.haemoglobin[win] -= 0.15 * roll * self.haemoglobin[win]
        self.detail[win] *= 1.0 + 0.03 * roll

        # the lip line, darkening toward the corners, and the commissures
        d, _ = _polyline_distance(X, Y, self.lm.slit, closed=True)
        line = np.exp(-0.5 * (d / 0.45) ** 2) * (0.3 + 0.35 * q**2)
        dark = line
        for corner, sgn in ((right, -1.0), (left, 1.0)):
            c = corner + (0.4 * sgn, 0.0)
            dark = dark + 0.45 * _gauss(X, Y, c, 1.6, 0.75)
            crease = corner + (2.5 * sgn, -2.0)
            dark = dark + 0.12 * _gauss(X, Y, crease, 1.2, 1.6)
        self.late[win] *= 1.0 - np.clip(dark, 0.0, 0.8)

    # -- nose ---------------------------------------------------------------------------

    def nose(self) -> None:
        p = self.lm.points
        tip = p["nose_tip"]
        nostrils = np.zeros(self.shape)
        for side, sgn in (("right", -1.0), ("left", 1.0)):
            wing = p[f"{side}_nose_wing"]
            nw = abs(wing[0] - tip[0])
            win, X, Y = self.g.window(
                (min(tip[0], wing[0]) - 0.5 * nw, wing[1] - 0.6 * nw),
                (max(tip[0], wing[0]) + 0.6 * nw, tip[1] + 0.5 * nw),
            )
            # nostril: a tilted ellipse between the tip and the wing, its outer end higher
            c = (tip[0] + 0.36 * (wing[0] - tip[0]), tip[1] + 0.6 * (wing[1] - tip[1]) - 0.26 * nw)
            ang = np.deg2rad(22.0) * sgn
            u = (X - c[0]) * np.cos(ang) + (Y - c[1]) * np.sin(ang)
            v = -(X - c[0]) * np.sin(ang) + (Y - c[1]) * np.cos(ang)
            a, b = 0.18 * nw, 0.1 * nw
            r = np.sqrt((u / a) ** 2 + (v / b) ** 2)
            nostrils[win] = np.maximum(nostrils[win], 0.92 * _step((r - 1.0) * b, 0.35))
            # alar crease: an arc around the wing, open toward the nose
            radius = 0.3 * nw
            cc = wing - (sgn * (radius - 0.05 * nw), 0.03 * nw)
            rho = np.hypot(X - cc[0], Y - cc[1])
            phi = np.arctan2(Y - cc[1], sgn * (X - cc[0]))  # 0 lateral, +pi/2 up
            arc = np.clip(
                np.cos(0.5 * np.pi * np.clip(phi / np.deg2rad(np.where(phi > 0, 110, 100)), -1, 1)),
                0,
                1,
            )
            crease = np.exp(-0.5 * ((rho - radius) / 0.55) ** 2) * arc
            self.late[win] *= 1.0 - 0.35 * crease
            self.haemoglobin[win] += 0.15 * _gauss(X, Y, cc, radius, radius)
            # nasolabial fold: a faint line from beside the wing toward the mouth corner
            corner = p[f"{side}_mouth_corner"]
            fold = np.array(
                [wing + (0.25 * nw * sgn, -0.2 * nw), corner + (0.3 * nw * sgn, -0.5 * nw)]
            )
            fwin, FX, FY = self.g.window(fold.min(0) - 4.0, fold.max(0) + 4.0)
            d, along = _polyline_distance(FX, FY, fold, closed=False)
            self.late[fwin] *= 1.0 - 0.07 * np.exp(-0.5 * (d / 1.3) ** 2) * _arch(along, 0.6)
        self.layers.append((nostrils, _NOSTRIL_LIN))

    # -- stubble ------------------------------------------------------------------------

    def stubble(self) -> None:
        t, p, rng = self.t, self.lm.points, self.rng
        if t.stubble <= 0.0:
            return
        corner, wing = p["left_mouth_corner"], p["left_nose_wing"]
        nw, eye_y = abs(wing[0] - p["nose_tip"][0]), p["left_eye_outer"][1]
        # upper edge of the beard, by distance from the midline: under the nose, down to
        # beside the mouth corners, then up the cheeks to the sideburns
        knots = [0.0, 0.8 * nw, corner[0] + 2, corner[0] + 12, corner[0] + 28, corner[0] + 44, 500]
        edge = [wing[1] - 0.45 * nw, wing[1] - 0.4 * nw, corner[1] + 5.0, corner[1] + 9.0]
        edge += [corner[1] + 28.0, eye_y - 8.0, eye_y - 8.0]
        edge_y = np.interp(np.abs(self.X), knots, edge) + 2.5 * _noise(rng, self.shape, self.mm(5))
        beard = _step(self.Y - edge_y + 4.0, 4.0)
        beard *= 1.0 - np.clip(1.6 * self.lip_alpha, 0.0, 1.0)
        beard *= 1.0 + 0.3 * _noise(rng, self.shape, self.mm(6.0)).clip(-1.0, 1.0)
        area = 180.0 * 150.0
        n = int(0.5 * area)
        dots = self.spots(
            n,
            (-90.0, -135.0),
            (90.0, 15.0),
            lambda x, y: np.ones_like(x),
            0.12,
            rng.uniform(0.4, 1.0, n),
        )
        alpha = t.stubble * beard * (0.2 + 0.35 * np.clip(dots, 0.0, 1.0))
        colour = srgb_to_linear(np.asarray(t.brow_rgb)) * (0.75, 0.8, 0.9)
        self.layers.append((alpha, colour))

    # -- result -------------------------------------------------------------------------

    def compose(self) -> np.ndarray:
        col = skin_reflectance(self.melanin, self.haemoglobin, np.float32)
        col *= self.detail[..., None]
        _over(col, self.lip_alpha, self.lip_colour)
        col *= self.late[..., None]
        for alpha, colour in self.layers:
            _over(col, alpha, colour)
        # no albedo is near white: compress smoothly from 0.8 toward at most 0.95
        knee = col > 0.8
        col[knee] = 0.8 + 0.15 * np.tanh((col[knee] - 0.8) / 0.15)
        lut = _srgb_lut()
        return lut[(np.clip(col, 0.0, 1.0) * (len(lut) - 1) + 0.5).astype(np.int32)]


def albedo_texture(
    model: FaceModel, traits: SkinTraits, rng: np.random.Generator, size: int = 512
) -> np.ndarray:
    """Paint a subject's albedo texture in the model's uv space.

    Parameters
    ----------
    model : FaceModel
        Supplies the feature points and the eye and lip openings (its dense mesh).
    traits : SkinTraits
        The subject's appearance (see `sample_traits`).
    rng : numpy.random.Generator
        Source of all the texture's randomness (pores, freckles, hairs, ...).
    size : int
        Width and height in texels (at least 128); 512 gives 0.47 mm per texel.

    Returns
    -------
    ndarray of shape (size, size, 3), uint8
        sRGB albedo; texel ``(r, c)`` is centred at ``u = (c + 0.5) / size``,
        ``v = 1 - (r + 0.5) / size`` (v = 0 at the bottom row).
    """
    if int(size) != size or size < 128:
        raise ValueError(f"albedo_texture: size must be an integer >= 128, got {size}")
    painter = _Painter(model, traits, rng, int(size))
    painter.skin()
    painter.lips()
    painter.nose()
    painter.eyes()
    painter.stubble()
    painter.brows()
    return painter.compose()
