"""Skin colour: the two-chromophore reflectance model, sRGB, and each subject's traits.

A subject's skin is its melanin and haemoglobin (`skin_reflectance`: optical densities of
melanin and of haemoglobin, which the melanin screens, add per channel); `SkinTraits`
holds those and the rest of its appearance (brows, lips, stubble), drawn by `sample_traits`
from skin types roughly Fitzpatrick I-VI.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, fields

import numpy as np

SEXES = ("female", "male", "unknown")

# Optical densities (natural log) per sRGB channel of unpigmented skin and of one unit of
# epidermal melanin and of dermal haemoglobin (broad-band approximations).
BASE_OD = np.array([0.03, 0.22, 0.56])
MELANIN_OD = np.array([0.62, 0.85, 1.00])
HAEMOGLOBIN_OD = np.array([0.10, 0.45, 0.28])
MELANIN_SCREENING = 0.4
for _a in (BASE_OD, MELANIN_OD, HAEMOGLOBIN_OD):
    _a.setflags(write=False)

LIP_SCALE = 0.88  # the vermilion, thin and translucent, reflects less than skin
LIP_MELANIN = 0.2  # the vermilion's own brownish tone, added to the skin's melanin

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
def srgb_lut() -> np.ndarray:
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
        melanin = LIP_MELANIN + self.melanin * self.lip_pigment
        lin = skin_reflectance(melanin, self.haemoglobin + self.lip_redness)
        lin *= LIP_SCALE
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
