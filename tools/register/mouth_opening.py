"""The lips' inner rims, seen in the texture as the edges of the mouth's opening.

Between parted lips the camera looks into the mouth, which the face's lights barely reach:
the opening is the darkest part of the face, far darker than the lips around it. Along the
head's up direction through each pair of facing lip vertices (the generic model's lip line),
the dark run's top and bottom edges are where the upper and lower lip's inner rims are in the
image. An edge in the image fixes a vertex only across it: each lip vertex is drawn onto the
plane through the camera centre that holds the edge's line of sight and the lip line's
direction, free along the lip line and in depth (the range data have a hole there). Where
the lips are closed no dark run is found and the pair gets nothing.

The range data's hole (`lip_rim`) shows the lips' outer edges, which the dark vermilion
leaves undecoded, and where the skin above the lip turns from the projector it merges with
the lip's hole; the texture's opening has neither.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d, label, map_coordinates

from gem3d.tools.capture.rig import PinholeIntrinsics


@dataclass(frozen=True)
class OpeningParams:
    """How the opening is looked for along each pair's line."""

    window_mm: float = 30.0  # searched up and down from the pair's midpoint
    step_mm: float = 0.25  # sampling step along the line
    near_mm: float = 12.0  # the opening spans the midpoint or ends this close to it
    dark: float = 0.3  # darker than this share of the skin's brightness: the mouth's inside
    lips: float = 0.75  # darker than this share: the lips (the vermilion) or the opening
    min_height_mm: float = 0.5  # shorter dark runs are noise or the closed lips' shadow
    reach_mm: float = 45.0  # the opening's ends are looked for this far along the lip line


@dataclass(frozen=True)
class LipEdges:
    """One frame's lip edges on each lip pair's line: the point on the upper and the lower
    lip's inner rim (P, 2, 3) and the planes' normals (P, 2, 3), NaN where the lips are
    closed; the same for their outer edges (the vermilion's borders with the skin),
    `outer_points` and `outer_normals`, NaN where not found; and the lines of sight (2, 3),
    unit, through the opening's two ends, the mouth's corners (its -along end first), NaN
    where the lips are closed."""

    points: np.ndarray
    normals: np.ndarray
    outer_points: np.ndarray
    outer_normals: np.ndarray
    ends: np.ndarray


def opening_edges(
    texture: np.ndarray,
    intrinsics: PinholeIntrinsics,
    vertices: np.ndarray,
    pairs: np.ndarray,
    up: np.ndarray,
    along: np.ndarray,
    params: OpeningParams | None = None,
) -> LipEdges:
    """The lips' edges in one frame's `texture` (h, w, 3) seen by `intrinsics`, on the lines
    along `up` through the midpoints of the lip `pairs` (P, 2) of the mesh placed in that
    frame, `vertices` (V, 3); `along` is the lip line's direction (the head's right)."""
    p = params or OpeningParams()
    up, along = _unit(up), _unit(along)
    s = np.arange(-p.window_mm, p.window_mm + 0.5 * p.step_mm, p.step_mm)
    centres = 0.5 * (vertices[pairs[:, 0]] + vertices[pairs[:, 1]])
    lines = centres[:, None, :] + s[None, :, None] * up  # (P, S, 3)
    pixels = intrinsics.project(lines.reshape(-1, 3))
    image = np.asarray(texture, np.float64)
    image = image.mean(axis=2) if image.ndim == 3 else image
    grey = map_coordinates(image, [pixels[:, 1], pixels[:, 0]], order=1, mode="nearest")
    grey = gaussian_filter1d(grey.reshape(len(pairs), -1), 1.0, axis=1)
    out = np.full((4, len(pairs), 2, 3), np.nan)  # inner points, normals, outer likewise
    for k in range(len(pairs)):
        dark_below = p.dark * np.percentile(grey[k], 90)
        dark = grey[k] < dark_below
        inner = _run(dark, s, p)
        edges = [None if inner is None else _crossings(grey[k], dark_below, inner, s)]
        lips_below = p.lips * np.percentile(grey[k], 90)
        lips = _run(grey[k] < lips_below, s, p, within=inner)
        edges.append(None if lips is None else _crossings(grey[k], lips_below, lips, s))
        for i, found in enumerate(edges):
            if found is None:
                continue
            for j, h in enumerate(found):  # j 0: the upper lip's (the run's top)
                x = centres[k] + h * up
                n = np.cross(x, along)
                out[2 * i, k, j], out[2 * i + 1, k, j] = x, n / np.linalg.norm(n)
    ends = opening_ends(image, intrinsics, out[0], centres, up, along, p)
    return LipEdges(*out, ends)


def opening_ends(
    image: np.ndarray,
    intrinsics: PinholeIntrinsics,
    rims: np.ndarray,
    centres: np.ndarray,
    up: np.ndarray,
    along: np.ndarray,
    p: OpeningParams,
) -> np.ndarray:
    """The lines of sight (2, 3) through the ends along the lip line of the dark region
    holding the middle lip pair's opening (the pairs' inner rims `rims` (P, 2, 3), NaN
    where closed): the mouth's corners, where the parted lips meet (a smile curves the
    opening up toward them, so its ends are its extremes, not where a straight line along
    the lips leaves it)."""
    out = np.full((2, 3), np.nan)
    seed = rims[len(rims) // 2].mean(axis=0)  # the middle pair's: the mouth opens widest there
    if not np.isfinite(seed).all():
        return out
    middle = centres.mean(axis=0)
    reach = [
        middle + a * p.reach_mm * along + b * p.window_mm * up for a in (-1, 1) for b in (-1, 1)
    ]
    box = intrinsics.project(np.array(reach))
    (c0, r0), (c1, r1) = np.floor(box.min(axis=0)), np.ceil(box.max(axis=0)) + 1
    c0, r0 = max(int(c0), 0), max(int(r0), 0)
    c1, r1 = min(int(c1), image.shape[1]), min(int(r1), image.shape[0])
    crop = image[r0:r1, c0:c1]
    if crop.size == 0:
        return out
    regions, _ = label(crop < p.dark * np.percentile(crop, 90))
    column, row = np.round(intrinsics.project(seed[None])[0] - [c0, r0]).astype(int)
    if not (0 <= row < crop.shape[0] and 0 <= column < crop.shape[1]) or not regions[row, column]:
        return out
    rows, columns = np.nonzero(regions == regions[row, column])
    pixels = np.column_stack([columns + c0, rows + r0]).astype(np.float64)
    a, b = intrinsics.project(np.stack([middle, middle + along]))
    position = pixels @ ((b - a) / np.linalg.norm(b - a))
    return intrinsics.pixel_directions(pixels[[np.argmin(position), np.argmax(position)]])


def _run(
    mask: np.ndarray, s: np.ndarray, p: OpeningParams, within: tuple[int, int] | None = None
) -> tuple[int, int] | None:
    """The (first, last) samples of the run of `mask` nearest to the line's middle, or the
    one holding the run `within` if given; None if there is none."""
    index = np.flatnonzero(mask)
    if not len(index):
        return None
    runs = np.split(index, np.flatnonzero(np.diff(index) > 1) + 1)
    runs = [r for r in runs if r[0] > 0 and r[-1] < len(s) - 1]
    runs = [r for r in runs if s[r[-1]] - s[r[0]] >= p.min_height_mm]

    def distance(r: np.ndarray) -> float:
        if within is not None:
            return 0.0 if r[0] <= within[0] and within[1] <= r[-1] else np.inf
        return 0.0 if s[r[0]] <= 0 <= s[r[-1]] else float(min(abs(s[r[[0, -1]]])))

    if not runs:
        return None
    run = min(runs, key=distance)
    if distance(run) > p.near_mm:
        return None
    return int(run[0]), int(run[-1])


def _crossings(
    signal: np.ndarray, threshold: float, run: tuple[int, int], s: np.ndarray
) -> tuple[float, float]:
    """The (top, bottom) positions on the line where `signal` crosses `threshold` just past
    the run's ends, interpolated between samples."""

    def crossing(inside: int, outside: int) -> float:
        a, b = signal[inside], signal[outside]
        w = (threshold - a) / (b - a) if b != a else 0.5
        return float(s[inside] + np.clip(w, 0.0, 1.0) * (s[outside] - s[inside]))

    return crossing(run[1], run[1] + 1), crossing(run[0], run[0] - 1)


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)
