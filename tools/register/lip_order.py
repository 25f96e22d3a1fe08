"""The lips kept in order: the upper lip above its inner rim, the lower lip below its own.

Where the mouth's opening is seen (`mouth_opening`), each lip pair's inner rims are where
the dark run along the head's up direction ends. The rest of a lip lies on its rim's far
side from the opening, so a skin track or a vermilion border that puts an upper-lip vertex
below its rim (or a lower-lip one above its rim) has slipped: a track left behind on the
teeth or the other lip as the lip moved 15-20 mm (a disgust's raised upper lip, a wide-open
jaw), or a border found around it. Such a pull is dropped, and the vertex follows its
neighbours. A track off the range surface pulls its vertex onto a line of sight instead
(`skin_tracking`); its place on the line nearest the frame's guess
(`lines_of_sight.nearest_on_sights`) is put in order likewise:
LK tracks left on the vermilion's old place in the image, in the opening a disgust's upper
lip had risen from, held the lip 13 mm below its rim (development paper seed 192).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gem3d.tools.face.topology import FaceModel

from .mouth_opening import LipEdges


@dataclass(frozen=True)
class LipColumns:
    """For each lip pair (P of them), the lips' coarse vertices in its column (nearest to it
    across the face, between the mouth's corners): `upper[k]` above the lip line, `lower[k]`
    below it; the pairs' own vertices are the rims and are not among them."""

    upper: tuple[np.ndarray, ...]
    lower: tuple[np.ndarray, ...]

    @classmethod
    def of(cls, model: FaceModel) -> LipColumns:
        """The columns of the generic model's lips."""
        vertices = model.coarse_vertices
        pairs = np.asarray(model.coarse_lip_pairs)
        corner = vertices[model.feature("right_mouth_corner")]
        mouth = np.setdiff1d(model.coarse_regions["mouth"], pairs)
        lips = mouth[np.abs(vertices[mouth, 0]) < abs(corner[0])]
        column = np.argmin(np.abs(vertices[lips, 0, None] - vertices[pairs[:, 0], 0]), axis=1)
        above = vertices[lips, 1] > vertices[pairs[column, 0], 1]
        upper = tuple(lips[(column == k) & above] for k in range(len(pairs)))
        lower = tuple(lips[(column == k) & ~above] for k in range(len(pairs)))
        return cls(upper, lower)


def out_of_order(
    columns: LipColumns, edges: LipEdges, up: np.ndarray, points: np.ndarray, margin_mm: float
) -> np.ndarray:
    """The vertices (V,) bool whose pulls `points` (V, 3) (NaN rows: none) put an upper-lip
    vertex more than `margin_mm` below its column's upper inner rim along the head's `up`
    (3,), or a lower-lip vertex as far above its lower rim; False where the rim is not seen."""
    up = up / np.linalg.norm(up)
    wrong = np.zeros(len(points), bool)
    for k, (upper, lower) in enumerate(zip(columns.upper, columns.lower, strict=True)):
        top, bottom = edges.points[k]
        with np.errstate(invalid="ignore"):  # NaN pulls or rims compare False
            wrong[upper] |= (points[upper] - top) @ up < -margin_mm
            wrong[lower] |= (points[lower] - bottom) @ up > margin_mm
    return wrong
