"""The generic face model: quad topology at two resolutions and the mean neutral face.

One 2D parameterisation ``(u, v)`` of the front of the face carries two quad meshes
that correspond exactly:

* the coarse mesh (268 vertices, 244 quads: the paper's tracking mesh);
* the dense mesh (4856 vertices, 4756 quads: the paper's synthesis mesh), obtained by
  splitting every coarse quad into a regular grid of sub-quads, so every coarse vertex
  is a dense vertex and every dense vertex has bilinear coordinates in one coarse quad.

Layout of the coarse mesh, in the flattened frontal plane (`uv_to_plane`, mm):

* a core grid of 8 x 6 cells over the centre of the face (nose between and below the
  eyes, cheeks on both sides), from which three 2 x 2 blocks are removed: one around
  each eye and one around the mouth;
* each block is refilled by 4 concentric rings of 8 quads. The innermost loop of an eye
  block is the eye opening (a hole); that of the mouth block is the lip line (a slit:
  upper- and lower-lip vertices are distinct but coincide at rest, so the lips part);
* 4 rings of 28 quads around the core grid reach out to the outline (forehead,
  temples, jaw and under the chin).

A ring does not change ``V - F``, so with four boundary loops the counts are fixed by
the boundary alone, ``V - F = E_boundary / 2 - 2``: 28 outline edges + 8 per eye + 8 for
the slit give ``268 - 244 = 24``. The dense mesh subdivides every strip of quads
("chord") by the counts in `DENSE_DIVISIONS`, which give 116 + 28 + 28 + 32 boundary
edges and exactly 4856 / 4756. Only two quads meet at each mouth corner, so at rest
(lips closed) each has a flat 180 degree angle there; it lies on the v0-v2 diagonal
that `triangulate` splits along, so no triangle is degenerate.

The mean face (`mean_face`) is a curved base (a horizontal wrap that tightens toward
the jaw, an arc over the forehead, a turn under the jaw line) displaced by smooth
anatomical terms (brow ridge, orbits, eyeballs under the lids, nose, wings, lips,
philtrum, chin, cheekbones, ...) whose amplitudes are `MEAN_FACE_PARAMS`. The head frame
is right-handed, millimetres: x toward the subject's left, y up, z out of the face
toward the viewer, origin at the midpoint between the inner eye corners.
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
    "RIGID_NAMES",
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


# ---------------------------------------------------------------------------------------
# Coarse layout, in the flattened frontal plane (mm). Core grid vertex (i, j), i = 0..8
# from the subject's right to left, j = 0..6 from the chin up; the right half is listed,
# the left half mirrors it. Entries at block interiors are wildcards (not vertices).

_CORE_RIGHT = np.array(
    [
        # i = 0        1            2            3             4
        [(-53, -86), (-44, -89), (-34, -92), (-21, -94), (0, -96)],  # j=0 chin crease
        [(-60, -70), (-53, -71), (-45, -71), (-36, -69), (0, 0)],  # j=1 mouth level
        [(-64, -48), (-51, -52), (-36, -55), (-19, -55), (0, -53)],  # j=2 subnasale
        [(-66, -24), (-53, -30), (-33, -36), (-15.5, -45), (0, -42)],  # j=3 wings, tip
        [(-67, 2), (-61, 2), (0, 0), (-6.5, 1.5), (0, -10)],  # j=4 eye line, bridge
        [(-63, 26), (-52, 29), (-32, 31), (-11, 27), (0, 16)],  # j=5 above brows, glabella
        [(-52, 42), (-42, 47), (-28, 50), (-14, 50), (0, 50)],  # j=6 forehead
    ],
    dtype=np.float64,
)
_EYE_BLOCKS = {"right": (1, 3), "left": (5, 3)}  # lower-left grid corner of each block
_MOUTH_BLOCK = (3, 0)
# Loop positions p = 0..7 around a 2 x 2 block, counter-clockwise from its lower-left
# corner: 0, 1, 2 bottom row, 3 middle of the right side, 4, 5, 6 top row, 7 left side.
_BLOCK_LOOP = ((0, 0), (1, 0), (2, 0), (2, 1), (2, 2), (1, 2), (0, 2), (0, 1))
_MIRROR_LOOP = (2, 1, 0, 7, 6, 5, 4, 3)  # loop position of the mirror image

# Right eye rings L1..L4 around the opening L4 (30 x 10 mm in 3D, the outer corner 3 mm
# higher than the inner), at loop positions p = 0 lower lateral, 1 lower mid, 2 lower
# medial, 3 medial corner, 4 upper medial, 5 upper mid, 6 upper lateral, 7 lateral corner.
# fmt: off
_RIGHT_EYE_RINGS = np.array([
    [(-46.0, -13.5), (-31.5, -16.5), (-18.5, -13.5), (-10.0, 2.0),  # L1 orbital rim, brow
     (-17.8, 19.0), (-33.5, 23.0), (-51.0, 18.0), (-58.0, 2.8)],
    [(-44.0, -8.8), (-31.0, -11.5), (-20.2, -8.8), (-12.5, 1.0),  # L2 lid crease
     (-19.8, 12.6), (-31.5, 14.8), (-45.0, 12.6), (-55.5, 3.2)],
    [(-43.0, -5.0), (-31.0, -7.3), (-21.0, -5.2), (-14.5, 0.5),  # L3 lids over the eyeball
     (-20.8, 8.4), (-31.0, 10.5), (-44.0, 9.0), (-52.5, 3.2)],
    [(-42.5, -2.0), (-31.0, -4.2), (-21.3, -2.5), (-16.0, 0.0),  # L4 lid margins
     (-21.6, 4.6), (-31.0, 6.3), (-43.0, 5.2), (-49.5, 3.2)],
])
# fmt: on
# Mouth rings L1..L4 at loop positions 0 (lower right), 1 (lower middle), 5 (upper
# middle), 6 (upper right), 7 (right corner); the left half mirrors them. L2 is the
# vermilion border (outer lip contour), L4 the lip line, 50 mm from corner to corner.
_MOUTH_RINGS_RIGHT = {
    0: [(-16.5, -83.0), (-12.6, -76.0), (-12.1, -72.5), (-12.1, -68.0)],
    1: [(0.0, -84.0), (0.0, -76.5), (0.0, -73.0), (0.0, -68.0)],
    5: [(0.0, -58.0), (0.0, -62.5), (0.0, -65.5), (0.0, -68.0)],
    6: [(-13.6, -58.5), (-10.7, -62.0), (-11.6, -65.0), (-12.1, -68.0)],
    # the corner: L3-L4 continue the lip line straight (two quads meet there at 180 deg)
    7: [(-31.5, -68.5), (-28.6, -68.3), (-26.7, -68.0), (-24.8, -68.0)],
}
_OUTLINE_CENTRE = (0.0, -30.0)  # the outline is a ray-cast from here
_OUTLINE_UPPER = (86.0, 102.0, 2.8)  # superellipse semi-axes and exponent above the centre
_OUTLINE_LOWER = (86.0, 100.0, 2.1)  # ... below it (jaw and under the chin)
_OUTLINE_FRACTIONS = (0.22, 0.5, 0.75, 1.0)  # outline rings, from the core grid out

# Dense subdivision counts of the strips of quads ("chords"): the 8 core columns, the 6
# core rows (rows 0 and 1 must agree, as must the upper and lower lip), and the rings.
DENSE_DIVISIONS: Mapping[str, tuple[int, ...]] = MappingProxyType(
    {
        "columns": (4, 3, 3, 4, 4, 3, 3, 4),
        "rows": (4, 4, 7, 4, 4, 7),
        "eye_rings": (6, 3, 2, 2),
        "mouth_rings": (6, 4, 2, 2),
        "outline_rings": (5, 7, 6, 7),
    }
)

FEATURE_NAMES: tuple[str, ...] = (
    "right_brow_inner",
    "right_brow_mid",
    "right_brow_outer",
    "left_brow_inner",
    "left_brow_mid",
    "left_brow_outer",
    "right_eye_outer",
    "right_eye_inner",
    "left_eye_inner",
    "left_eye_outer",
    "right_upper_lid",
    "right_lower_lid",
    "left_upper_lid",
    "left_lower_lid",
    "nose_tip",
    "right_nose_wing",
    "left_nose_wing",
    "right_mouth_corner",
    "left_mouth_corner",
    "upper_lip",
    "lower_lip",
    "chin",
)
REGION_NAMES: tuple[str, ...] = (
    "forehead",
    "brows",
    "eyes",
    "nose",
    "cheeks",
    "mouth",
    "chin",
    "jaw",
)
RIGID_NAMES: tuple[str, ...] = (
    "right_eye_inner",
    "left_eye_inner",
    "right_medial_orbit",
    "left_medial_orbit",
    "glabella",
    "nose_bridge",
    "right_forehead",
    "forehead",
    "left_forehead",
)


@dataclass(frozen=True)
class _Layout:
    xy: np.ndarray  # (n, 2) flattened coordinates of the coarse vertices
    faces: np.ndarray  # (f, 4) quads, counter-clockwise seen from the front
    divisions: dict[tuple[int, int], int]  # dense segments per coarse edge (a < b)
    named: dict[str, int]  # vertex of every feature and rigid name
    labels: np.ndarray  # (n,) index into REGION_NAMES
    lips: np.ndarray  # (2, 5) upper and lower lip line, from the right corner to the left


class _Builder:
    """Accumulates coarse vertices, quads and dense edge divisions."""

    def __init__(self) -> None:
        self.xy: list[tuple[float, float]] = []
        self.labels: list[int] = []
        self.faces: list[tuple[int, int, int, int]] = []
        self.divisions: dict[tuple[int, int], int] = {}

    def vertex(self, xy, region: str) -> int:
        self.xy.append((float(xy[0]), float(xy[1])))
        self.labels.append(REGION_NAMES.index(region))
        return len(self.xy) - 1

    def divide(self, a: int, b: int, n: int) -> None:
        key = (min(a, b), max(a, b))
        if self.divisions.setdefault(key, n) != n:
            raise AssertionError(f"edge {key} divided {self.divisions[key]} and {n} times")

    def ring(self, outer: list[int], points, regions: list[str], n_radial: int) -> list[int]:
        """Add a ring of quads inside (or outside) the closed loop `outer`."""
        inner = [self.vertex(pt, reg) for pt, reg in zip(points, regions, strict=True)]
        k = len(outer)
        for p in range(k):
            q = (p + 1) % k
            self.faces.append((outer[p], outer[q], inner[q], inner[p]))
            self.divide(inner[p], inner[q], self.divisions[tuple(sorted((outer[p], outer[q])))])
            self.divide(outer[p], inner[p], n_radial)
        return inner


# Region of core grid vertex (i, j) by row j (top to bottom) and column min(i, 8 - i):
# f forehead, b brows, n nose, c cheeks, m mouth, h chin, j jaw, - not a vertex.
_CORE_REGIONS = ("fffff", "fbbbn", "cc-nn", "cccnn", "cccmn", "jjjm-", "jjjhh")


_REGION_LETTERS = dict(f="forehead", b="brows", n="nose", c="cheeks", m="mouth", h="chin", j="jaw")


def _core_label(i: int, j: int) -> str:
    return _REGION_LETTERS[_CORE_REGIONS[6 - j][min(i, 8 - i)]]


def _outline_label(core_label: str, y: float) -> str:
    if core_label in ("forehead", "brows") or y > 15:
        return "forehead"
    if core_label in ("chin", "mouth", "nose") and y < -60:
        return "chin"
    return "jaw" if y < -45 else "cheeks"


def _outline_radius(angle: np.ndarray) -> np.ndarray:
    """Distance from the outline centre to the outline (two superellipses) at `angle`."""
    c, s = np.cos(angle), np.sin(angle)
    a, b, n = np.where((s >= 0)[:, None], _OUTLINE_UPPER, _OUTLINE_LOWER).T
    return (np.abs(c / a) ** n + np.abs(s / b) ** n) ** (-1.0 / n)


def _outline_points(core_xy: np.ndarray) -> np.ndarray:
    """Outline points for a closed core boundary loop that starts under the chin.

    Each point's angle around the outline centre is the mean of the angle of its core
    vertex and the angle at the same fraction of arc length, which spreads the points
    evenly where the core boundary turns a corner. ndarray (k, 2) -> (k, 2).
    """
    centre = np.asarray(_OUTLINE_CENTRE)
    d = core_xy - centre
    ray = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    ray += -0.5 * np.pi - ray[0]  # the loop starts straight under the centre
    closed = np.vstack([core_xy, core_xy[:1]])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
    angle = np.linspace(-0.5 * np.pi, 1.5 * np.pi, 2001)
    curve = centre + _outline_radius(angle)[:, None] * np.column_stack(
        [np.cos(angle), np.sin(angle)]
    )
    curve_arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve, axis=0), axis=1))])
    by_arc = np.interp(arc[:-1] / arc[-1], curve_arc / curve_arc[-1], angle)
    mixed = 0.5 * (ray + by_arc)
    return centre + _outline_radius(mixed)[:, None] * np.column_stack(
        [np.cos(mixed), np.sin(mixed)]
    )


@functools.cache
def _coarse_layout() -> _Layout:
    div = DENSE_DIVISIONS
    b = _Builder()
    blocks = [*_EYE_BLOCKS.values(), _MOUTH_BLOCK]
    interiors = {(i0 + 1, j0 + 1) for i0, j0 in blocks}
    block_cells = {(i0 + di, j0 + dj) for i0, j0 in blocks for di in (0, 1) for dj in (0, 1)}
    core = np.full((9, 7), -1)
    for j in range(7):
        for i in range(9):
            if (i, j) not in interiors:
                x, y = _CORE_RIGHT[j, min(i, 8 - i)]
                core[i, j] = b.vertex((x if i <= 4 else -x, y), _core_label(i, j))
    for j in range(7):
        for i in range(9):
            if i < 8 and core[i, j] >= 0 and core[i + 1, j] >= 0:
                b.divide(core[i, j], core[i + 1, j], div["columns"][i])
            if j < 6 and core[i, j] >= 0 and core[i, j + 1] >= 0:
                b.divide(core[i, j], core[i, j + 1], div["rows"][j])
    for j in range(6):
        for i in range(8):
            if (i, j) not in block_cells:
                b.faces.append((core[i, j], core[i + 1, j], core[i + 1, j + 1], core[i, j + 1]))

    def block_loop(i0: int, j0: int) -> list[int]:
        return [int(core[i0 + di, j0 + dj]) for di, dj in _BLOCK_LOOP]

    named: dict[str, int] = {}
    eye_regions = [
        ["cheeks"] * 3 + ["eyes"] + ["brows"] * 3 + ["eyes"],  # L1: orbital rim, brow
        ["eyes"] * 8,
        ["eyes"] * 8,
        ["eyes"] * 8,
    ]
    for side, (i0, j0) in _EYE_BLOCKS.items():
        pts = _RIGHT_EYE_RINGS
        if side == "left":
            pts = pts[:, list(_MIRROR_LOOP)] * (-1.0, 1.0)
        loops = [block_loop(i0, j0)]
        for k in range(4):
            loops.append(b.ring(loops[-1], pts[k], eye_regions[k], div["eye_rings"][k]))
        medial, lateral = (3, 7) if side == "right" else (7, 3)
        upper_inner, upper_outer = (4, 6) if side == "right" else (6, 4)
        named[f"{side}_brow_inner"] = loops[1][upper_inner]
        named[f"{side}_brow_mid"] = loops[1][5]
        named[f"{side}_brow_outer"] = loops[1][upper_outer]
        named[f"{side}_eye_inner"] = loops[4][medial]
        named[f"{side}_eye_outer"] = loops[4][lateral]
        named[f"{side}_upper_lid"] = loops[4][5]
        named[f"{side}_lower_lid"] = loops[4][1]
        named[f"{side}_medial_orbit"] = loops[0][medial]

    mouth = np.zeros((4, 8, 2))
    for p, pts in _MOUTH_RINGS_RIGHT.items():
        mouth[:, p] = pts
        mouth[:, _MIRROR_LOOP[p]] = np.asarray(pts) * (-1.0, 1.0)
    loops = [block_loop(*_MOUTH_BLOCK)]
    for k in range(4):
        loops.append(b.ring(loops[-1], mouth[k], ["mouth"] * 8, div["mouth_rings"][k]))
    slit = loops[4]
    lips = np.array([[slit[p] for p in (7, 6, 5, 4, 3)], [slit[p] for p in (7, 0, 1, 2, 3)]])
    named["right_mouth_corner"], named["left_mouth_corner"] = slit[7], slit[3]
    named["upper_lip"], named["lower_lip"] = loops[2][5], loops[2][1]

    # Outline rings around the core boundary, counter-clockwise from the chin's right.
    ij = [(i, 0) for i in range(4, 9)] + [(8, j) for j in range(1, 7)]
    ij += [(i, 6) for i in range(7, -1, -1)] + [(0, j) for j in range(5, -1, -1)]
    ij += [(i, 0) for i in range(1, 4)]
    inner = [int(core[i, j]) for i, j in ij]
    core_xy = np.array([b.xy[v] for v in inner])
    outline = _outline_points(core_xy)
    mirror = [ij.index((8 - i, j)) for i, j in ij]
    outline = 0.5 * (outline + outline[mirror] * (-1.0, 1.0))  # exactly symmetric
    outline[np.abs(outline[:, 0]) < 1e-9, 0] = 0.0
    core_labels = [REGION_NAMES[b.labels[v]] for v in inner]
    spokes = [inner]
    for k, f in enumerate(_OUTLINE_FRACTIONS):
        pts = core_xy + f * (outline - core_xy)
        regions = [_outline_label(c, y) for c, y in zip(core_labels, pts[:, 1], strict=True)]
        spokes.append(b.ring(spokes[-1], pts, regions, div["outline_rings"][k]))
    chin_spoke = ij.index((4, 0))
    named["chin"] = spokes[3][chin_spoke]
    named["forehead"] = spokes[2][ij.index((4, 6))]
    named["right_forehead"] = spokes[2][ij.index((2, 6))]
    named["left_forehead"] = spokes[2][ij.index((6, 6))]
    named["nose_tip"] = int(core[4, 3])
    named["right_nose_wing"], named["left_nose_wing"] = int(core[3, 3]), int(core[5, 3])
    named["glabella"], named["nose_bridge"] = int(core[4, 5]), int(core[4, 4])

    xy = np.array(b.xy)
    faces = _orient(np.array(b.faces, dtype=np.int32), xy)
    return _Layout(xy, faces, b.divisions, named, np.array(b.labels), lips)


def _orient(faces: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Make quads counter-clockwise in the plane (normals toward +z) and put a flat
    (180 degree) corner, as at the mouth corners, on the v0-v2 diagonal."""
    faces = faces.copy()
    flip = _signed_area(xy[faces]) < 0
    faces[flip] = faces[flip][:, ::-1]
    c = xy[faces]
    u, w = np.roll(c, -1, axis=1) - c, c - np.roll(c, 1, axis=1)  # out of / into a corner
    turn = w[..., 0] * u[..., 1] - w[..., 1] * u[..., 0]
    flat = np.abs(turn) <= 1e-9 * np.linalg.norm(u, axis=-1) * np.linalg.norm(w, axis=-1)
    odd = flat[:, 1] | flat[:, 3]
    faces[odd] = np.roll(faces[odd], -1, axis=1)
    return faces


def _signed_area(corners: np.ndarray) -> np.ndarray:
    """Shoelace area of polygons, ndarray (f, k, 2) -> (f,); positive if counter-clockwise."""
    x, y = corners[..., 0], corners[..., 1]
    return 0.5 * np.sum(x * np.roll(y, -1, axis=-1) - np.roll(x, -1, axis=-1) * y, axis=-1)


# ---------------------------------------------------------------------------------------
# Dense refinement: every coarse quad becomes an n_u x n_v grid of sub-quads.


@dataclass(frozen=True)
class _Refinement:
    faces: np.ndarray  # (F, 4) dense quads
    parent: np.ndarray  # (V,) coarse quad of every dense vertex
    bilinear: np.ndarray  # (V, 2) coordinates (s, t) in that quad
    edge_points: dict[tuple[int, int], list[int]]  # dense vertices inside edge (a < b), a to b


def _refine(faces: np.ndarray, divisions: dict[tuple[int, int], int], n_coarse: int):
    """Split each quad (v0, v1, v2, v3) into a grid, s along v0->v1 and t along v0->v3.

    Dense vertices 0..n_coarse-1 are the coarse vertices, then the edge interiors, then
    the quad interiors, so each shared edge contributes its points once.
    """
    parent = [-1] * n_coarse
    bilinear = [(0.0, 0.0)] * n_coarse
    for f, quad in enumerate(faces):  # a coarse vertex's parent: its first quad
        for corner, st in zip(quad, ((0, 0), (1, 0), (1, 1), (0, 1)), strict=True):
            if parent[corner] < 0:
                parent[corner], bilinear[corner] = f, st
    edge_points: dict[tuple[int, int], list[int]] = {}
    dense_faces = []
    for f, (v0, v1, v2, v3) in enumerate(faces):
        nu, nv = divisions[tuple(sorted((v0, v1)))], divisions[tuple(sorted((v0, v3)))]
        grid = np.full((nu + 1, nv + 1), -1, dtype=np.int64)
        grid[0, 0], grid[nu, 0], grid[nu, nv], grid[0, nv] = v0, v1, v2, v3
        sides = (
            (v0, v1, lambda k: (k, 0), nu),
            (v3, v2, lambda k, nv=nv: (k, nv), nu),
            (v0, v3, lambda k: (0, k), nv),
            (v1, v2, lambda k, nu=nu: (nu, k), nv),
        )
        for a, c, cell, n in sides:
            key = (min(a, c), max(a, c))
            if key not in edge_points:  # create the points, parented to this quad
                ks = range(1, n) if a < c else range(n - 1, 0, -1)
                edge_points[key] = []
                for k in ks:
                    i, j = cell(k)
                    edge_points[key].append(len(parent))
                    parent.append(f)
                    bilinear.append((i / nu, j / nv))
            pts = edge_points[key] if a < c else edge_points[key][::-1]
            for k, v in enumerate(pts, start=1):
                grid[cell(k)] = v
        for i in range(1, nu):
            for j in range(1, nv):
                grid[i, j] = len(parent)
                parent.append(f)
                bilinear.append((i / nu, j / nv))
        for i in range(nu):
            for j in range(nv):
                dense_faces.append((grid[i, j], grid[i + 1, j], grid[i + 1, j + 1], grid[i, j + 1]))
    return _Refinement(
        np.array(dense_faces, dtype=np.int32),
        np.array(parent, dtype=np.int32),
        np.array(bilinear, dtype=np.float64),
        edge_points,
    )


def _bilinear_weights(st: np.ndarray) -> np.ndarray:
    """Weights of the corners (v0, v1, v2, v3), ndarray (n, 2) -> (n, 4)."""
    s, t = st[:, 0], st[:, 1]
    return np.column_stack([(1 - s) * (1 - t), s * (1 - t), s * t, (1 - s) * t])


# ---------------------------------------------------------------------------------------
# Public model


@dataclass(frozen=True, eq=False)
class FaceModel:
    """The generic face model: both meshes, their correspondence and their annotations.

    All arrays are read-only. Vertex indices below 268 are the same vertex in both
    meshes (``coarse_to_dense`` is the identity on them), but use ``coarse_to_dense``
    rather than relying on it.

    Attributes
    ----------
    coarse_vertices : ndarray of shape (268, 3), float32
        Mean neutral face at the coarse vertices, head frame, mm.
    coarse_faces : ndarray of shape (244, 4), int32
        Quads, counter-clockwise seen from the front (normals toward +z).
    coarse_uv : ndarray of shape (268, 2), float64
        Parameter coordinates (see `uv_to_plane`).
    dense_vertices : ndarray of shape (4856, 3), float32
    dense_faces : ndarray of shape (4756, 4), int32
    dense_uv : ndarray of shape (4856, 2), float64
    coarse_texcoords, dense_texcoords : ndarray of shape (n_vertices, 2), float32
        Texture coordinates in [0, 1]^2, v up (image row ``(1 - v) * height``). They are
        the parameter coordinates, so upper- and lower-lip vertices share texels.
    coarse_to_dense : ndarray of shape (268,), int32
        Dense index of every coarse vertex.
    dense_parent : ndarray of shape (4856,), int32
        Coarse quad containing every dense vertex.
    dense_bilinear : ndarray of shape (4856, 2), float64
        Coordinates (s, t) in [0, 1]^2 of every dense vertex in its parent quad
        ``(v0, v1, v2, v3)``: ``(1-s)(1-t) v0 + s(1-t) v1 + s t v2 + (1-s) t v3``.
    feature_names : tuple of str
        The 22 tracked feature points, "right" being the subject's right.
    coarse_features, dense_features : ndarray of shape (22,), int32
        Vertex of each feature point, in the order of ``feature_names``.
    rigid_names : tuple of str
        Vertices that expressions barely move (inner eye corners, nose bridge, upper
        forehead), for head pose and for fixing deformation transfer.
    coarse_rigid, dense_rigid : ndarray of shape (len(rigid_names),), int32
    coarse_regions, dense_regions : mapping of str to ndarray of int32
        A partition of the vertices into ``REGION_NAMES`` (sorted indices).
    coarse_lip_pairs, dense_lip_pairs : ndarray of shape (n_pairs, 2), int32
        (upper-lip, lower-lip) vertices along the lip line, which coincide at rest.
    """

    coarse_vertices: np.ndarray
    coarse_faces: np.ndarray
    coarse_uv: np.ndarray
    dense_vertices: np.ndarray
    dense_faces: np.ndarray
    dense_uv: np.ndarray
    coarse_texcoords: np.ndarray
    dense_texcoords: np.ndarray
    coarse_to_dense: np.ndarray
    dense_parent: np.ndarray
    dense_bilinear: np.ndarray
    feature_names: tuple[str, ...]
    coarse_features: np.ndarray
    dense_features: np.ndarray
    rigid_names: tuple[str, ...]
    coarse_rigid: np.ndarray
    dense_rigid: np.ndarray
    coarse_regions: Mapping[str, np.ndarray]
    dense_regions: Mapping[str, np.ndarray]
    coarse_lip_pairs: np.ndarray
    dense_lip_pairs: np.ndarray

    def feature(self, name: str, dense: bool = False) -> int:
        """Vertex index of the feature point `name` in the coarse (or dense) mesh."""
        try:
            k = self.feature_names.index(name)
        except ValueError:
            raise KeyError(
                f"unknown feature point {name!r}; expected one of {', '.join(self.feature_names)}"
            ) from None
        return int((self.dense_features if dense else self.coarse_features)[k])

    def upsample_matrix(self) -> sp.csr_matrix:
        """Sparse map from coarse to dense vertices (bilinear in each coarse quad).

        Returns
        -------
        scipy.sparse.csr_matrix of shape (4856, 268)
            Rows sum to 1; ``M @ coarse_vertices`` gives dense vertices, exactly equal
            to the coarse ones at ``coarse_to_dense``.
        """
        weights = _bilinear_weights(self.dense_bilinear)
        cols = self.coarse_faces[self.dense_parent]
        rows = np.repeat(np.arange(len(weights)), 4)
        keep = weights.ravel() > 0
        shape = (len(weights), len(self.coarse_vertices))
        m = sp.csr_matrix((weights.ravel()[keep], (rows[keep], cols.ravel()[keep])), shape)
        m.sum_duplicates()
        return m

    def upsample(self, coarse_vertices: np.ndarray) -> np.ndarray:
        """Dense vertices from coarse ones.

        Parameters
        ----------
        coarse_vertices : ndarray of shape (..., 268, 3)

        Returns
        -------
        ndarray of shape (..., 4856, 3), float64
        """
        v = np.asarray(coarse_vertices, dtype=np.float64)
        if v.shape[-2:] != self.coarse_vertices.shape:
            raise ValueError(f"expected coarse vertices of shape (..., 268, 3), got {v.shape}")
        m = self.upsample_matrix()
        flat = np.moveaxis(v, -2, 0).reshape(v.shape[-2], -1)
        out = (m @ flat).reshape((m.shape[0],) + v.shape[:-2] + (3,))
        return np.moveaxis(out, 0, -2)


def triangulate(quads: np.ndarray) -> np.ndarray:
    """Split quads into triangles along the v0-v2 diagonal, keeping their orientation.

    Parameters
    ----------
    quads : ndarray of shape (n_faces, 4)

    Returns
    -------
    ndarray of shape (2 * n_faces, 3), int32
        Triangles ``(v0, v1, v2)`` and ``(v0, v2, v3)`` of quad ``i`` at rows 2i, 2i+1.
    """
    q = np.asarray(quads)
    if q.ndim != 2 or q.shape[1] != 4:
        raise ValueError(f"expected quads of shape (n_faces, 4), got {q.shape}")
    return np.stack([q[:, [0, 1, 2]], q[:, [0, 2, 3]]], axis=1).reshape(-1, 3).astype(np.int32)


def boundary_loops(faces: np.ndarray) -> list[np.ndarray]:
    """Closed loops of boundary edges of a consistently oriented, edge-manifold mesh.

    Parameters
    ----------
    faces : ndarray of shape (n_faces, k)
        Polygons (k = 3 or 4).

    Returns
    -------
    list of ndarray of int
        Each loop's vertices in the faces' winding order, starting at its smallest
        index; loops sorted by decreasing length, then by first vertex.
    """
    f = np.asarray(faces)
    edges = np.stack([f, np.roll(f, -1, axis=1)], axis=-1).reshape(-1, 2)
    directed = set(map(tuple, edges.tolist()))
    following = {a: b for a, b in directed if (b, a) not in directed}
    loops = []
    while following:
        start = min(following)
        loop = [start]
        while (nxt := following.pop(loop[-1])) != start:
            loop.append(nxt)
        loops.append(np.array(loop))
    return sorted(loops, key=lambda lp: (-len(lp), lp[0]))


def _frozen(a: np.ndarray, dtype) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=dtype)
    a.setflags(write=False)
    return a


def _regions(labels: np.ndarray) -> Mapping[str, np.ndarray]:
    return MappingProxyType(
        {
            name: _frozen(np.flatnonzero(labels == k), np.int32)
            for k, name in enumerate(REGION_NAMES)
        }
    )


@functools.cache
def generic_model() -> FaceModel:
    """Build (once) the generic face model with the default mean face.

    Returns
    -------
    FaceModel
        268-vertex / 244-quad coarse and 4856-vertex / 4756-quad dense meshes.
    """
    layout = _coarse_layout()
    refinement = _refine(layout.faces, layout.divisions, len(layout.xy))
    coarse_uv = plane_to_uv(layout.xy)
    weights = _bilinear_weights(refinement.bilinear)
    corners = layout.faces[refinement.parent]
    dense_uv = np.einsum("vk,vkd->vd", weights, coarse_uv[corners])
    coarse_to_dense = np.arange(len(coarse_uv))
    dense_uv[coarse_to_dense] = coarse_uv  # exact, not merely to rounding
    dense_labels = layout.labels[corners[np.arange(len(corners)), np.argmax(weights, axis=1)]]

    # Lip line: the dense points of corresponding upper and lower coarse edges pair up;
    # they coincide in the parameter plane (made bit-exact here), hence in 3D.
    def along(a: int, b: int) -> list[int]:
        pts = refinement.edge_points[(min(a, b), max(a, b))]
        return pts if a < b else pts[::-1]

    dense_lips = []
    for k in range(layout.lips.shape[1] - 1):
        (ua, ub), (la, lb) = layout.lips[:, k : k + 2]
        if k > 0:  # the coarse vertices between the corners
            dense_lips.append((ua, la))
        dense_lips += zip(along(ua, ub), along(la, lb), strict=True)
    dense_lips = np.array(dense_lips)
    dense_uv[dense_lips[:, 1]] = dense_uv[dense_lips[:, 0]]

    features = np.array([layout.named[n] for n in FEATURE_NAMES])
    rigid = np.array([layout.named[n] for n in RIGID_NAMES])
    coarse_xyz = mean_face(coarse_uv)
    return FaceModel(
        coarse_vertices=_frozen(coarse_xyz, np.float32),
        coarse_faces=_frozen(layout.faces, np.int32),
        coarse_uv=_frozen(coarse_uv, np.float64),
        dense_vertices=_frozen(mean_face(dense_uv), np.float32),
        dense_faces=_frozen(refinement.faces, np.int32),
        dense_uv=_frozen(dense_uv, np.float64),
        coarse_texcoords=_frozen(coarse_uv, np.float32),
        dense_texcoords=_frozen(dense_uv, np.float32),
        coarse_to_dense=_frozen(coarse_to_dense, np.int32),
        dense_parent=_frozen(refinement.parent, np.int32),
        dense_bilinear=_frozen(refinement.bilinear, np.float64),
        feature_names=FEATURE_NAMES,
        coarse_features=_frozen(features, np.int32),
        dense_features=_frozen(coarse_to_dense[features], np.int32),
        rigid_names=RIGID_NAMES,
        coarse_rigid=_frozen(rigid, np.int32),
        dense_rigid=_frozen(coarse_to_dense[rigid], np.int32),
        coarse_regions=_regions(layout.labels),
        dense_regions=_regions(dense_labels),
        coarse_lip_pairs=_frozen(layout.lips[:, 1:-1].T, np.int32),
        dense_lip_pairs=_frozen(dense_lips, np.int32),
    )


def upsample_matrix() -> sp.csr_matrix:
    """`FaceModel.upsample_matrix` of the generic model: csr_matrix of shape (4856, 268)."""
    return generic_model().upsample_matrix()
