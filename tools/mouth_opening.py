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
from scipy.ndimage import gaussian_filter1d, map_coordinates

from .rig import PinholeIntrinsics


@dataclass(frozen=True)
class OpeningParams:
    """How the opening is looked for along each pair's line."""

    window_mm: float = 30.0  # searched up and down from the pair's midpoint
    step_mm: float = 0.25  # sampling step along the line
    near_mm: float = 12.0  # the opening spans the midpoint or ends this close to it
    dark: float = 0.3  # darker than this share of the skin's brightness: the mouth's inside
    min_height_mm: float = 0.5  # shorter dark runs are noise or the closed lips' shadow


@dataclass(frozen=True)
class LipEdges:
    """One frame's inner lip rims: for each lip pair, the point on the upper and the lower
    rim (P, 2, 3) on the pair's line (NaN where none) and the planes' normals (P, 2, 3)."""

    points: np.ndarray
    normals: np.ndarray


def opening_edges(
    texture: np.ndarray,
    intrinsics: PinholeIntrinsics,
    vertices: np.ndarray,
    pairs: np.ndarray,
    up: np.ndarray,
    along: np.ndarray,
    params: OpeningParams | None = None,
) -> LipEdges:
    """The opening's edges in one frame's `texture` (h, w[, 3]) seen by `intrinsics`, on the
    lines along `up` through the midpoints of the lip `pairs` (P, 2) of the mesh placed in
    that frame, `vertices` (V, 3); `along` is the lip line's direction (the head's right)."""
    p = params or OpeningParams()
    image = np.asarray(texture, np.float64)
    if image.ndim == 3:
        image = image.mean(axis=2)
    up, along = _unit(up), _unit(along)
    s = np.arange(-p.window_mm, p.window_mm + 0.5 * p.step_mm, p.step_mm)
    centres = 0.5 * (vertices[pairs[:, 0]] + vertices[pairs[:, 1]])
    lines = centres[:, None, :] + s[None, :, None] * up  # (P, S, 3)
    pixels = intrinsics.project(lines.reshape(-1, 3))
    profiles = map_coordinates(image, [pixels[:, 1], pixels[:, 0]], order=1, mode="nearest")
    profiles = gaussian_filter1d(profiles.reshape(len(pairs), -1), 1.0, axis=1)
    points = np.full((len(pairs), 2, 3), np.nan)
    normals = np.full((len(pairs), 2, 3), np.nan)
    for k, profile in enumerate(profiles):
        edges = _dark_run(profile, s, p)
        if edges is None:
            continue
        for j, h in enumerate(edges):  # j 0: the upper lip's rim (the run's top)
            x = centres[k] + h * up
            n = np.cross(x, along)
            points[k, j], normals[k, j] = x, n / np.linalg.norm(n)
    return LipEdges(points, normals)


def _dark_run(profile: np.ndarray, s: np.ndarray, p: OpeningParams) -> tuple[float, float] | None:
    """The (top, bottom) positions on the line of the dark run nearest to its middle,
    interpolated where the profile crosses the darkness threshold; None if there is none."""
    threshold = p.dark * np.percentile(profile, 90)
    dark = profile < threshold
    index = np.flatnonzero(dark)
    if not len(index):
        return None
    runs = np.split(index, np.flatnonzero(np.diff(index) > 1) + 1)
    runs = [r for r in runs if r[0] > 0 and r[-1] < len(s) - 1]
    runs = [r for r in runs if s[r[-1]] - s[r[0]] >= p.min_height_mm]
    if not runs:
        return None

    def distance(r: np.ndarray) -> float:
        return 0.0 if s[r[0]] <= 0 <= s[r[-1]] else float(min(abs(s[r[[0, -1]]])))

    run = min(runs, key=distance)
    if distance(run) > p.near_mm:
        return None

    def crossing(inside: int, outside: int) -> float:
        a, b = profile[inside], profile[outside]
        w = (threshold - a) / (b - a) if b != a else 0.5
        return float(s[inside] + w * (s[outside] - s[inside]))

    return crossing(run[-1], run[-1] + 1), crossing(run[0], run[0] - 1)


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)
