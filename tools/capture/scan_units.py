"""The unit a scan's coordinates are in, told from the size of a face, and conversion to mm.

gem3d works in millimetres; a scanner may write metres or centimetres, and a scan left in
metres would be fitted as a face a thousandth of its size. So before any fit each scan (and
each landmark file) is measured: its extent, the largest of its axes' spans between the 2nd
and 98th percentiles (stray points and a torso's edge aside), is compared with a face's. The
unit it looks like is the one of mm, cm, m that brings that extent closest to a typical face
on a log scale (`SCAN_MM` for a scan, `LANDMARKS_MM` for the span of the feature points),
within half a decade; none of them means it is not a face at all. `--units` converts on read
(`FACTORS`), and the converted scan must then look like millimetres.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gem3d.dataset.errors import GemFileError

#: Millimetres in one unit of each name `--units` takes.
FACTORS: dict[str, float] = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
NAMES = {"mm": "millimetres", "cm": "centimetres", "m": "metres"}
SCAN_MM = 200.0  # a face or head scan's extent (the real head scan of the tests: 320)
LANDMARKS_MM = 120.0  # the span of a face's feature points (brow to chin, ear to ear)
HALF_DECADE = 10**0.5
MIN_POINTS = 4  # fewer finite points than this tell no size (a landmark file of one point)


def extent(points: np.ndarray) -> float:
    """The largest span (2nd to 98th percentile) of finite points (n, 3) along an axis; NaN
    for fewer than `MIN_POINTS` or all in one place (no size to tell a unit from)."""
    p = np.asarray(points, np.float64).reshape(-1, 3)
    p = p[np.isfinite(p).all(axis=1)]
    if len(p) < MIN_POINTS:
        return float("nan")
    low, high = np.percentile(p, [2, 98], axis=0)
    size = float((high - low).max())
    return size if size > 0 else float("nan")  # all in one place: no size (plausibility's)


def apparent_unit(size: float, typical_mm: float) -> str | None:
    """The unit of mm, cm, m in which `size` is closest to `typical_mm` (within half a
    decade), None when it is in none of them the size of a face."""
    if not (np.isfinite(size) and size > 0):
        return None
    for unit, factor in FACTORS.items():
        if typical_mm / HALF_DECADE <= size * factor < typical_mm * HALF_DECADE:
            return unit
    return None


def check_unit(path: Path, points: np.ndarray, what: str, typical_mm: float) -> str | None:
    """The unit points (already converted to mm) look like; GemFileError (one line, naming
    the file and that unit) unless millimetres. None when too few points to tell."""
    size = extent(points)
    if not np.isfinite(size):
        return None
    unit = apparent_unit(size, typical_mm)
    if unit == "mm":
        return unit
    if unit is None:
        raise GemFileError(
            path, f"{what} {size:.3g} units across is not the size of a face in mm, cm or m"
        )
    raise GemFileError(
        path,
        f"{what} looks like {NAMES[unit]} ({size:.3g} across; a face is about {typical_mm:.0f}"
        f" mm): convert it or give --units {unit}",
    )


def check_scan_units(
    mesh: Path, vertices: np.ndarray, marks: Path | None, landmarks: np.ndarray | None
) -> None:
    """Refuse (GemFileError, one line) a scan or its landmarks (both converted to mm) that
    are not in millimetres, and a scan and landmarks in different units."""
    scan_error = landmark_error = None
    has_marks = marks is not None and landmarks is not None
    try:
        check_unit(mesh, vertices, "the scan", SCAN_MM)
    except GemFileError as exc:
        scan_error = exc
    if has_marks:
        try:
            check_unit(marks, landmarks, "the landmarks", LANDMARKS_MM)
        except GemFileError as exc:
            landmark_error = exc
    if has_marks and (scan_error is None) != (landmark_error is None):
        scan_unit = apparent_unit(extent(vertices), SCAN_MM)
        mark_unit = apparent_unit(extent(landmarks), LANDMARKS_MM)
        if scan_unit and mark_unit:
            raise GemFileError(
                marks if landmark_error else mesh,
                f"looks like {NAMES[mark_unit if landmark_error else scan_unit]}, but "
                f"{(mesh if landmark_error else marks).name} like "
                f"{NAMES[scan_unit if landmark_error else mark_unit]}: a scan and its "
                "landmarks must be in one unit",
            )
    if scan_error is not None:
        raise scan_error
    if landmark_error is not None:
        raise landmark_error
