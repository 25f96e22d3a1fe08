"""The coarse mesh's layout in the flattened frontal plane: vertices, quads, names.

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
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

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
def coarse_layout() -> _Layout:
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
