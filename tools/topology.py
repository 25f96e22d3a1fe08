"""The generic face model: quad topology at two resolutions and the mean neutral face.

One 2D parameterisation ``(u, v)`` of the front of the face carries two quad meshes
that correspond exactly:

* the coarse mesh (268 vertices, 244 quads, the paper's tracking mesh);
* the dense mesh (4856 vertices, 4756 quads, the paper's synthesis mesh), obtained by
  splitting every coarse quad into a regular grid of sub-quads, so every coarse vertex
  is a dense vertex and every dense vertex has bilinear coordinates in one coarse quad.

Layout of the coarse mesh (in the flattened frontal plane, millimetres):

* a core grid of 8 x 6 cells over the centre of the face (nose between and below the
  eyes, cheeks on both sides), from which three 2 x 2 blocks are removed: one around
  each eye and one around the mouth;
* each removed block is refilled by 4 concentric rings of 8 quads; the innermost loop
  of an eye block is the eye opening (a hole), the innermost loop of the mouth block is
  the lip line (a slit: upper- and lower-lip vertices are distinct but coincide at
  rest, so the lips can part);
* 4 rings of 28 quads around the core grid reach out to the outline (forehead,
  temples, jaw and under the chin).

A ring does not change ``V - F``, so the counts are fixed by the boundary alone
(``V - F = E_boundary / 2 - 2`` for four boundary loops): 28 outline edges + 8 per eye
+ 8 for the slit = 52 gives ``268 - 244 = 24``. The dense mesh subdivides the strips
("chords") of quads with the counts in ``DENSE_DIVISIONS``, chosen to hit 4856 / 4756.

The head frame is right-handed, millimetres: x toward the subject's left, y up, z out
of the face toward the viewer, origin at the midpoint between the inner eye corners.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
import scipy.sparse as sp

__all__ = [
    "DENSE_DIVISIONS",
    "FEATURE_NAMES",
    "MEAN_FACE_PARAMS",
    "REGION_NAMES",
    "FaceModel",
    "boundary_loops",
    "generic_model",
    "mean_face",
    "plane_to_uv",
    "triangulate",
    "upsample_matrix",
    "uv_to_plane",
]

N_COARSE_VERTICES, N_COARSE_FACES = 268, 244
N_DENSE_VERTICES, N_DENSE_FACES = 4856, 4756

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
# Mean-face geometry: a curved base surface displaced along its normal by smooth terms.

MEAN_FACE_PARAMS: Mapping[str, float] = MappingProxyType(
    {
        "head_radius": 80.0,  # horizontal radius of curvature across the upper face
        "jaw_radius": 52.0,  # ... across the chin and jaw, where the face narrows
        "forehead_radius": 85.0,  # vertical radius of the forehead above the brows
        "chin_radius": 18.0,  # vertical radius where the chin turns under
        "brow_ridge": 4.0,  # height of the superciliary arches
        "glabella": 3.0,  # height of the glabella between the brows
        "socket_depth": 13.0,  # depth of the orbits
        "eyeball": 8.0,  # bulge of the eyeball under the lids
        "nose_bridge": 5.0,  # height of the nasal root above the orbits
        "nose_height": 11.0,  # height of the nasal dorsum at the tip
        "nose_width": 1.0,  # scale of the nose half-width
        "nose_tip": 3.0,  # roundness of the tip (lobule)
        "alae": 6.0,  # height of the nose wings
        "mouth_protrusion": 9.0,  # forward bulge of the teeth and maxilla
        "philtrum": 1.0,  # height of the philtral columns
        "upper_lip": 3.5,  # fullness of the upper lip
        "lower_lip": 4.0,  # fullness of the lower lip
        "lip_line": 1.5,  # depth of the groove between the lips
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

INNER_CANTHUS_XY = (16.0, 0.0)  # inner eye corner: half the 32 mm intercanthal distance
_FOREHEAD_START_Y = 22.0  # the forehead starts curving back above the brows
_CHIN_START_Y = -100.0  # the chin starts turning under
_NOSE_ROOT_Y, _NOSE_TIP_Y = 8.0, -42.0  # nasion and pronasale heights


def _gauss(x: np.ndarray, y: np.ndarray, cx: float, cy: float, sx: float, sy: float):
    return np.exp(-0.5 * (((x - cx) / sx) ** 2 + ((y - cy) / sy) ** 2))


def _pair(x: np.ndarray, y: np.ndarray, cx: float, cy: float, sx: float, sy: float):
    """Mirror-symmetric pair of Gaussians at (+-cx, cy), smooth across the midline."""
    return _gauss(x, y, cx, cy, sx, sy) + _gauss(x, y, -cx, cy, sx, sy)


def _smoothstep(t: np.ndarray) -> np.ndarray:
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _base(xy: np.ndarray, p: Mapping[str, float]) -> np.ndarray:
    """Curved base: a horizontal wrap that tightens toward the jaw, a forehead arc and a
    chin arc, parameterised by arc length. ndarray (n, 2) -> (n, 3)."""
    X, Y = xy[:, 0], xy[:, 1]
    narrowing = _smoothstep((-25.0 - Y) / 80.0)  # from the cheekbones down to the chin
    R = p["head_radius"] + (p["jaw_radius"] - p["head_radius"]) * narrowing
    theta = X / R
    x = R * np.sin(theta)
    z = -R * (1.0 - np.cos(theta))
    y = Y.copy()
    up = Y > _FOREHEAD_START_Y
    t = (Y[up] - _FOREHEAD_START_Y) / p["forehead_radius"]
    y[up] = _FOREHEAD_START_Y + p["forehead_radius"] * np.sin(t)
    z[up] -= p["forehead_radius"] * (1.0 - np.cos(t))
    down = Y < _CHIN_START_Y
    t = (_CHIN_START_Y - Y[down]) / p["chin_radius"]
    y[down] = _CHIN_START_Y - p["chin_radius"] * np.sin(t)
    z[down] -= p["chin_radius"] * (1.0 - np.cos(t))
    return np.column_stack([x, y, z])


def _nose(X: np.ndarray, Y: np.ndarray, p: Mapping[str, float]) -> np.ndarray:
    """Nasal dorsum from the root to just under the tip, widening toward the tip."""
    s = (_NOSE_ROOT_Y - Y) / (_NOSE_ROOT_Y - _NOSE_TIP_Y)  # 0 at the root, 1 at the tip
    sp_ = np.clip(s, 0.0, None)
    profile = sp_**1.4 * np.exp(-((np.clip(s - 1.0, 0.0, None) / 0.1) ** 2))
    half_width = p["nose_width"] * (4.5 + 4.0 * np.clip(s, 0.0, 1.0))
    return p["nose_height"] * profile * np.exp(-0.5 * (X / half_width) ** 2)


def _relief(xy: np.ndarray, p: Mapping[str, float]) -> np.ndarray:
    """Height of the anatomical terms above the base, ndarray (n, 2) -> (n,)."""
    X, Y = xy[:, 0], xy[:, 1]
    lips = np.exp(-((X / 21.0) ** 4))  # lip vermilion fades out at the mouth corners
    h = (
        p["brow_ridge"] * _pair(X, Y, 30.0, 17.0, 15.0, 6.0)
        + p["glabella"] * _gauss(X, Y, 0.0, 15.0, 9.0, 7.0)
        - p["socket_depth"] * _pair(X, Y, 31.0, 2.0, 13.0, 10.0)
        + p["eyeball"] * _pair(X, Y, 31.5, 0.5, 9.0, 7.5)
        + p["nose_bridge"] * _gauss(X, Y, 0.0, 2.0, 6.0, 10.0)
        + _nose(X, Y, p)
        + p["nose_tip"] * _gauss(X, Y, 0.0, -40.0, 6.0, 5.0)
        + p["alae"] * _pair(X, Y, 15.0, -45.0, 5.5, 4.5)
        + p["mouth_protrusion"] * _gauss(X, Y, 0.0, -62.0, 30.0, 26.0)
        + p["philtrum"] * _pair(X, Y, 5.0, -58.0, 2.0, 4.0)
        + p["upper_lip"] * lips * _gauss(X, Y, 0.0, -64.5, 1e9, 3.0)
        + p["lower_lip"] * lips * _gauss(X, Y, 0.0, -72.5, 1e9, 3.5)
        - p["lip_line"] * lips * _gauss(X, Y, 0.0, -68.0, 1e9, 1.0)
        - p["mentolabial"] * _gauss(X, Y, 0.0, -85.0, 16.0, 5.0)
        + p["chin"] * _gauss(X, Y, 0.0, -103.0, 13.0, 9.0)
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
    normal = np.cross(dx, dy)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return base + _relief(xy, p)[:, None] * normal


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
        Points in the head frame, mm, float64. The inner eye corners are at
        ``(+-16, 0, 0)`` for the default parameters (times ``width_scale``).
    """
    p = dict(MEAN_FACE_PARAMS)
    if params:
        unknown = set(params) - set(p)
        if unknown:
            raise ValueError(f"unknown mean-face parameters {sorted(unknown)}")
        p.update({k: float(v) for k, v in params.items()})
    xy = uv_to_plane(np.atleast_2d(uv))
    canthi = np.array([INNER_CANTHUS_XY, (-INNER_CANTHUS_XY[0], INNER_CANTHUS_XY[1])])
    origin = _raw_face(canthi, p).mean(axis=0)
    points = _raw_face(xy, p) - origin
    return points * (p["width_scale"], p["height_scale"], p["depth_scale"])
