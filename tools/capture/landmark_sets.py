"""Standard landmark conventions and how each gives the generic model's 22 feature points.

A lab's landmarks come in a standard convention, not in gem3d's 22 names; each convention is
a table here (data, not code): for every feature point of the generic model (`FEATURE_NAMES`,
"right" being the subject's right) the 0-based indices of the standard's points whose mean
it is. One index is a point taken as it is; two or more are averaged (an eyelid's middle
between the two points of a six-point eye contour); none means the convention has no such
point (the feature is left missing, NaN, and the fit does without it).

- ``ibug68``: the iBUG 300-W 68 points (Sagonas et al. 2013), the convention of most 3D face
  tools and databases: jaw 0-16 (from the subject's right ear to the left), brows 17-26
  (subject's right brow 17-21, outer to inner), nose 27-35 (bridge 27-30 down to the tip 30,
  lower nose 31-35 from the right wing), eyes 36-47 (right eye 36-41 from its outer corner
  over the upper lid, left eye 42-47 from its inner corner), mouth 48-67 (outer contour 48-59
  from the right corner over the upper lip, inner contour 60-67).
- ``bu4dfe83``: BU-3DFE's and BU-4DFE's 83 points (Yin et al. 2006), in the groups menpo
  reads them by: right eye 0-7, left eye 8-15 (eight-point contours), right brow 16-25, left
  brow 26-35 (ten-point contours, upper edge first), nose sides 36-38 and 39-41, nostril line
  42-47, outer lip 48-59, inner lip 60-67, face contour 68-82 (chin at 75). Within a contour
  the points run as in iBUG's (from the point nearest the subject's right, over the top).
  The 83 have no nose tip: that feature is left missing.
- ``gem3d22``: gem3d's own named points (``name x y z``), one to one.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

import numpy as np

from gem3d.tools.face.layout import FEATURE_NAMES

#: The conventions `--landmarks` takes ("auto": told from each file, `detect`).
CONVENTIONS = ("ibug68", "bu4dfe83", "gem3d22")
#: Points in a file of each numbered convention.
SIZES: Mapping[str, int] = MappingProxyType({"ibug68": 68, "bu4dfe83": 83})

Table = Mapping[str, tuple[int, ...]]

#: iBUG-68 indices of each feature point (the mean of those listed).
IBUG68: Table = MappingProxyType(
    {
        "right_brow_inner": (21,),
        "right_brow_mid": (19,),
        "right_brow_outer": (17,),
        "left_brow_inner": (22,),
        "left_brow_mid": (24,),
        "left_brow_outer": (26,),
        "right_eye_outer": (36,),
        "right_eye_inner": (39,),
        "left_eye_inner": (42,),
        "left_eye_outer": (45,),
        "right_upper_lid": (37, 38),
        "right_lower_lid": (40, 41),
        "left_upper_lid": (43, 44),
        "left_lower_lid": (46, 47),
        "nose_tip": (30,),
        "right_nose_wing": (31,),
        "left_nose_wing": (35,),
        "right_mouth_corner": (48,),
        "left_mouth_corner": (54,),
        "upper_lip": (51,),
        "lower_lip": (57,),
        "chin": (8,),
    }
)

#: BU-4DFE-83 indices of each feature point (the mean of those listed; none: missing).
BU4DFE83: Table = MappingProxyType(
    {
        "right_brow_inner": (21,),
        "right_brow_mid": (18, 19, 23, 24),
        "right_brow_outer": (16,),
        "left_brow_inner": (26,),
        "left_brow_mid": (28, 29, 33, 34),
        "left_brow_outer": (31,),
        "right_eye_outer": (0,),
        "right_eye_inner": (4,),
        "left_eye_inner": (8,),
        "left_eye_outer": (12,),
        "right_upper_lid": (2,),
        "right_lower_lid": (6,),
        "left_upper_lid": (10,),
        "left_lower_lid": (14,),
        "nose_tip": (),
        "right_nose_wing": (42,),
        "left_nose_wing": (47,),
        "right_mouth_corner": (48,),
        "left_mouth_corner": (54,),
        "upper_lip": (51,),
        "lower_lip": (57,),
        "chin": (75,),
    }
)

TABLES: Mapping[str, Table] = MappingProxyType({"ibug68": IBUG68, "bu4dfe83": BU4DFE83})

#: menpo LJSON group labels of the iBUG-68 parts and the iBUG indices each stands for, in
#: both spellings menpo has written; its "left" is the image's left (the subject's right).
LJSON_PARTS: Mapping[str, range] = MappingProxyType(
    {
        "jaw": range(0, 17), "chin": range(0, 17),
        "left_eyebrow": range(17, 22), "leyebrow": range(17, 22),
        "right_eyebrow": range(22, 27), "reyebrow": range(22, 27),
        "nose": range(27, 36),
        "left_eye": range(36, 42), "leye": range(36, 42),
        "right_eye": range(42, 48), "reye": range(42, 48),
        "mouth": range(48, 68),
    }
)  # fmt: skip


def to_features(points: np.ndarray, convention: str, names: tuple[str, ...] = FEATURE_NAMES):
    """The feature points (len(names), 3) from a standard set's points (n, 3) by its table;
    NaN for a feature without a counterpart or whose points are missing (NaN)."""
    table = TABLES[convention]
    points = np.asarray(points, np.float64)
    if points.shape != (SIZES[convention], 3):
        raise ValueError(f"{convention} has {SIZES[convention]} points, not {len(points)}")
    out = np.full((len(names), 3), np.nan)
    for k, name in enumerate(names):
        rows = table.get(name, ())
        if rows:
            out[k] = points[list(rows)].mean(axis=0)  # NaN if any of them is missing
    return out


def ibug_from_ljson(data: object) -> np.ndarray:
    """iBUG-68 points (68, 3) from a parsed menpo LJSON document, read by its group labels
    (a file's point order need not be iBUG's); ValueError saying what is wrong."""
    if not isinstance(data, dict) or not isinstance(data.get("groups"), dict | list):
        raise ValueError("not menpo LJSON (no groups)")
    groups = data["groups"]
    candidates = groups.values() if isinstance(groups, dict) else groups
    for group in candidates:
        if not isinstance(group, dict) or "labels" not in group:
            continue
        raw = group.get("landmarks", {}).get("points", [])
        try:  # menpo writes a point not found as nulls
            points = np.array(
                [[np.nan if c is None else float(c) for c in p] for p in raw], np.float64
            )
        except (TypeError, ValueError):
            raise ValueError("LJSON points must be lists of numbers") from None
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError("LJSON points must be 3D (x, y, z)")
        out = np.full((68, 3), np.nan)
        seen: set[int] = set()
        for label in group["labels"]:
            part = LJSON_PARTS.get(str(label.get("label")))
            mask = list(label.get("mask", []))
            if part is None:
                continue
            if len(mask) != len(part):
                name, n = label["label"], len(part)
                raise ValueError(f"label {name!r} has {len(mask)} points, not {n}")
            out[list(part)] = points[mask]
            seen.update(part)
        if len(seen) == 68:
            return out
        raise ValueError(
            f"its labels cover {len(seen)} of the 68 iBUG points (expected the parts "
            "jaw, eyebrows, nose, eyes, mouth)"
        )
    raise ValueError("no labelled group of landmarks")
