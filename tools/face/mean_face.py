"""The mean neutral face over the flattened frontal plane that parameterises the face.

The mean face (`mean_face`) is a curved base (a horizontal wrap that tightens toward
the jaw, an arc over the forehead, a turn under the jaw line) displaced by smooth
anatomical terms (brow ridge, orbits, eyeballs under the lids, nose, wings, lips,
philtrum, chin, cheekbones, ...) whose amplitudes are `MEAN_FACE_PARAMS`. The head frame
is right-handed, millimetres: x toward the subject's left, y up, z out of the face
toward the viewer, origin at the midpoint between the inner eye corners.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

import numpy as np

# ---------------------------------------------------------------------------------------
# Parameter domain: (u, v) in [0, 1]^2 is an affine image of the flattened frontal plane
# (X, Y) in mm, X toward the subject's left and Y up, arc length along the curved base.

UV_SCALE_MM = 240.0  # mm of flattened face per unit of u or v
UV_CENTRE = (0.5, 0.6)  # (u, v) of the midpoint between the inner eye corners


def uv_to_plane(uv: np.ndarray) -> np.ndarray:
    """Map parameter coordinates to the flattened frontal plane.

    Parameters
    ----------
    uv : ndarray of shape (n, 2)
        Parameter coordinates in [0, 1]^2.

    Returns
    -------
    ndarray of shape (n, 2)
        Flattened coordinates (X, Y) in mm; (0, 0) is the inner-eye-corner midpoint.
    """
    return (np.asarray(uv, dtype=np.float64) - UV_CENTRE) * UV_SCALE_MM


def plane_to_uv(xy: np.ndarray) -> np.ndarray:
    """Inverse of `uv_to_plane`: ndarray of shape (n, 2) in mm to (n, 2) in [0, 1]^2."""
    return np.asarray(xy, dtype=np.float64) / UV_SCALE_MM + UV_CENTRE


# ---------------------------------------------------------------------------------------
# Mean-face geometry: a curved base surface displaced by smooth anatomical terms.

MEAN_FACE_PARAMS: Mapping[str, float] = MappingProxyType(
    {
        "head_radius": 90.0,  # horizontal radius of curvature across the upper face
        "jaw_radius": 58.0,  # ... across the chin and jaw, where the face narrows
        "forehead_radius": 85.0,  # vertical radius of the forehead above the brows
        "chin_radius": 22.0,  # vertical radius where the chin turns under
        "brow_ridge": 9.0,  # height of the superciliary arches
        "glabella": 3.0,  # height of the glabella between the brows
        "socket_depth": 11.0,  # depth of the orbits
        "eyeball": 19.0,  # bulge of the eyeball under the lids
        "nose_bridge": 5.0,  # height of the nasal root above the orbits
        "nose_height": 12.0,  # height of the nasal dorsum at the tip
        "nose_width": 1.0,  # scale of the nose half-width
        "nose_tip": 3.0,  # roundness of the tip (lobule)
        "alae": 6.0,  # height of the nose wings
        "mouth_protrusion": 5.0,  # forward bulge of the teeth and maxilla
        "philtrum": 1.0,  # height of the philtral columns
        "upper_lip": 4.0,  # fullness of the upper lip
        "lower_lip": 4.5,  # fullness of the lower lip
        "lip_line": 2.0,  # depth of the groove between the lips
        "mentolabial": 3.0,  # depth of the fold between lower lip and chin
        "chin": 6.0,  # forward bulge of the chin
        "cheekbone": 6.0,  # height of the zygomatic prominences
        "cheek": 3.0,  # fullness of the cheeks beside the nose and mouth
        "nasolabial": 1.5,  # depth of the nasolabial folds
        "temple": 3.0,  # depth of the temporal hollows
        "width_scale": 1.0,  # overall scale of x
        "height_scale": 1.0,  # overall scale of y
        "depth_scale": 1.0,  # overall scale of z
    }
)

INNER_CANTHUS_XY = (16.0, 0.0)  # inner eye corner: 32 mm intercanthal distance
_FOREHEAD_START_Y = 22.0  # the forehead starts curving back above the brows
_CHIN_START_Y = -108.0  # the chin starts turning under
_NOSE_ROOT_Y, _NOSE_TIP_Y = 12.0, -42.0  # nasion and pronasale heights


def _gauss(x: np.ndarray, y: np.ndarray, cx: float, cy: float, sx: float, sy: float):
    return np.exp(-0.5 * (((x - cx) / sx) ** 2 + ((y - cy) / sy) ** 2))


def _pair(x: np.ndarray, y: np.ndarray, cx: float, cy: float, sx: float, sy: float):
    """Mirror-symmetric pair of Gaussians at (+-cx, cy), smooth across the midline."""
    return _gauss(x, y, cx, cy, sx, sy) + _gauss(x, y, -cx, cy, sx, sy)


def _smoothstep(t: np.ndarray) -> np.ndarray:
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _jaw_line(X: np.ndarray) -> np.ndarray:
    """Height Y (mm, flattened) of the lower border of the mandible; it rises backward."""
    return _CHIN_START_Y + 25.0 * (X / 60.0) ** 2


def _base(xy: np.ndarray, p: Mapping[str, float]) -> np.ndarray:
    """Curved base, parameterised by arc length: a horizontal wrap that tightens toward
    the jaw, an arc back over the forehead, and a turn under the jaw line around its
    local horizontal normal. ndarray (n, 2) -> (n, 3)."""
    X, Y = xy[:, 0], xy[:, 1]
    jaw = _jaw_line(X)
    Yw = np.maximum(Y, jaw)  # below the jaw line, start from the jaw line and turn under
    narrowing = _smoothstep((-25.0 - Yw) / 80.0)  # from the cheekbones down to the chin
    R = p["head_radius"] + (p["jaw_radius"] - p["head_radius"]) * narrowing
    theta = X / R
    normal = np.column_stack([np.sin(theta), np.zeros_like(X), np.cos(theta)])
    points = np.column_stack([R * normal[:, 0], Yw, R * (normal[:, 2] - 1.0)])
    t = np.clip(Y - _FOREHEAD_START_Y, 0.0, None) / p["forehead_radius"]
    points[:, 1] += p["forehead_radius"] * np.sin(t) - np.clip(Y - _FOREHEAD_START_Y, 0.0, None)
    points[:, 2] -= p["forehead_radius"] * (1.0 - np.cos(t))
    t = (jaw - np.minimum(Y, jaw)) / p["chin_radius"]
    points[:, 1] -= p["chin_radius"] * np.sin(t)
    points -= (p["chin_radius"] * (1.0 - np.cos(t)))[:, None] * normal
    return points


def _nose(X: np.ndarray, Y: np.ndarray, p: Mapping[str, float]) -> np.ndarray:
    """Nasal dorsum from the root to just under the tip, widening toward the tip."""
    s = (_NOSE_ROOT_Y - Y) / (_NOSE_ROOT_Y - _NOSE_TIP_Y)  # 0 at the root, 1 at the tip
    profile = np.clip(s, 0.0, None) ** 1.1 * np.exp(-((np.clip(s - 1.0, 0.0, None) / 0.1) ** 2))
    half_width = p["nose_width"] * (4.5 + 4.0 * np.clip(s, 0.0, 1.0))
    return p["nose_height"] * profile * np.exp(-0.5 * (X / half_width) ** 2)


def _relief(xy: np.ndarray, p: Mapping[str, float]) -> np.ndarray:
    """Height of the anatomical terms above the base, ndarray (n, 2) -> (n,)."""
    X, Y = xy[:, 0], xy[:, 1]
    lips = np.exp(-((X / 21.0) ** 4))  # lip vermilion fades out at the mouth corners
    h = (
        p["brow_ridge"] * _pair(X, Y, 31.0, 20.0, 17.0, 7.5)
        + p["glabella"] * _gauss(X, Y, 0.0, 15.0, 9.0, 7.0)
        - p["socket_depth"] * _pair(X, Y, 31.5, 2.0, 13.0, 10.0)
        + p["eyeball"] * _pair(X, Y, 31.0, 2.0, 9.5, 8.5)
        + p["nose_bridge"] * _gauss(X, Y, 0.0, 2.0, 6.0, 10.0)
        + _nose(X, Y, p)
        + p["nose_tip"] * _gauss(X, Y, 0.0, -40.0, 6.0, 5.0)
        + p["alae"] * _pair(X, Y, 14.0, -45.0, 5.5, 4.5)
        + p["mouth_protrusion"] * _gauss(X, Y, 0.0, -62.0, 30.0, 26.0)
        + p["philtrum"] * _pair(X, Y, 5.0, -58.0, 2.0, 4.0)
        + p["upper_lip"] * lips * _gauss(X, Y, 0.0, -64.5, 1e9, 3.0)
        + p["lower_lip"] * lips * _gauss(X, Y, 0.0, -72.5, 1e9, 3.5)
        - p["lip_line"] * lips * _gauss(X, Y, 0.0, -68.0, 1e9, 1.0)
        - p["mentolabial"] * _gauss(X, Y, 0.0, -85.0, 16.0, 5.0)
        + p["chin"] * _gauss(X, Y, 0.0, -103.0, 17.0, 10.0)
        + p["cheekbone"] * _pair(X, Y, 47.0, -24.0, 14.0, 10.0)
        + p["cheek"] * _pair(X, Y, 34.0, -45.0, 14.0, 14.0)
        - p["nasolabial"] * _fold(X, Y)
        - p["temple"] * _pair(X, Y, 60.0, 20.0, 10.0, 14.0)
    )
    return h


def _fold(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Nasolabial folds: thin grooves from the nose wings to beside the mouth corners."""
    out = np.zeros_like(X)
    for sign in (-1.0, 1.0):
        a = np.array([sign * 19.0, -48.0])  # beside the nose wing
        b = np.array([sign * 31.0, -76.0])  # beside the mouth corner
        d = b - a
        t = np.clip(((X - a[0]) * d[0] + (Y - a[1]) * d[1]) / (d @ d), 0.0, 1.0)
        dist2 = (X - a[0] - t * d[0]) ** 2 + (Y - a[1] - t * d[1]) ** 2
        out += np.exp(-0.5 * dist2 / 2.5**2) * np.sin(np.pi * t) ** 0.5
    return out


def _raw_face(xy: np.ndarray, p: Mapping[str, float]) -> np.ndarray:
    base = _base(xy, p)
    eps = 1e-3
    dx = (_base(xy + (eps, 0.0), p) - _base(xy - (eps, 0.0), p)) / (2 * eps)
    dy = (_base(xy + (0.0, eps), p) - _base(xy - (0.0, eps), p)) / (2 * eps)
    # Features protrude forward rather than radially: displace along the bisector of
    # the base normal and +z.
    normal = np.cross(dx, dy)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    direction = normal + (0.0, 0.0, 1.0)
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    return base + _relief(xy, p)[:, None] * direction


def mean_face(uv: np.ndarray, params: Mapping[str, float] | None = None) -> np.ndarray:
    """Evaluate the generator's mean neutral face at parameter coordinates.

    Parameters
    ----------
    uv : ndarray of shape (n, 2)
        Parameter coordinates (see `uv_to_plane`).
    params : mapping of str to float, optional
        Overrides of `MEAN_FACE_PARAMS` (amplitudes and radii in mm, scales unitless).

    Returns
    -------
    ndarray of shape (n, 3)
        Points in the head frame, mm, float64: the midpoint of the inner eye corners
        (about ``(+-16, 0, 0)``) is the origin for any parameters.

    Raises
    ------
    ValueError
        If `uv` is not of shape (n, 2) or `params` names an unknown parameter.
    """
    uv = np.asarray(uv, dtype=np.float64)
    if uv.ndim != 2 or uv.shape[1] != 2:
        raise ValueError(f"expected uv of shape (n, 2), got {uv.shape}")
    p = dict(MEAN_FACE_PARAMS)
    if params:
        unknown = set(params) - set(p)
        if unknown:
            raise ValueError(f"unknown mean-face parameters {sorted(unknown)}")
        p.update({k: float(v) for k, v in params.items()})
    xy = uv_to_plane(uv)
    canthi = np.array([INNER_CANTHUS_XY, (-INNER_CANTHUS_XY[0], INNER_CANTHUS_XY[1])])
    origin = _raw_face(canthi, p).mean(axis=0)
    points = _raw_face(xy, p) - origin
    return points * (p["width_scale"], p["height_scale"], p["depth_scale"])
