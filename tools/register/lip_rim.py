"""The lips' edges, seen as the edges of the range data's hole at the mouth.

The structured light may find no skin on the lips themselves (dark vermilion) and finds none
between parted lips: around the lip line the range surface has a hole, whose top edge moves
with the upper lip and whose bottom edge moves with the lower lip. At the reference frame the
hole's edges are measured along the head's up direction through each pair of facing lip
vertices of the generic model's lip line (its slit), relative to those vertices (no hole
there: the lips decode, and an opening's edges are the lips' inner rims). In every later frame
each lip vertex is pulled to its edge of the hole, less that offset. Where a frame shows no
hole near a pair, or its texture shows that pair's lips closed (the hole is then the
vermilion's, undecoded as the head turned: `where_parted`), the pair gets nothing. Nor does
a lip vertex whose edge lay far from it along up at the reference (`limit_mm`; the
registration's default 12 mm): that edge is the skin above or below the lip, turned from the
projector, which moves with that skin, not with the lip's rim, and lies at another depth.
Edges 14 mm or more from their vertex put the rim 13 mm off in depth (median), edges within
8 mm 1.1-2.0 mm (development quick seed 164 and paper seed 192, whose S06 had its edges 13-17
mm above the upper lip). The four mouth feature points alone leave the lips between them to
the model's closed-mouth shape, and are often lost as the mouth opens.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .asap import SurfaceTargets


class Surface(Protocol):
    """A frame's measured surface, as `register.Surface`."""

    along_rays: bool

    def project_onto(self, points: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class RimParams:
    """How far from the lip line the hole is looked for, and how tall it must be."""

    window_mm: float = 40.0  # searched up and down from the lip line (a raised upper lip: 30)
    near_mm: float = 8.0  # the mouth's hole reaches this close to the lip line, or spans it
    exit_mm: float = 25.0  # searched for the hole's edge from mouth skin found inside it
    step_mm: float = 0.5  # sampling step along the search line
    min_gap_mm: float = 2.0  # shorter runs without surface are not the mouth's hole


@dataclass(frozen=True)
class LipRim:
    """Where each lip vertex sat below its edge of the hole at the reference frame."""

    pairs: np.ndarray  # (P, 2) facing lip vertices (upper, lower)
    offsets: np.ndarray  # (P, 2) signed mm along up: edge minus vertex (upper, lower), NaN:
    # too far to be the lip's
    params: RimParams

    @classmethod
    def at_reference(
        cls,
        surface: Surface,
        vertices: np.ndarray,
        pairs: np.ndarray,
        up: np.ndarray,
        params: RimParams | None = None,
        limit_mm: float | None = None,
    ) -> LipRim:
        """Measure the hole's edges against the reference fit `vertices` (V, 3); a lip
        vertex farther than `limit_mm` from its edge along `up` gets no offset (NaN) and no
        pull."""
        params = params or RimParams()
        pairs = np.asarray(pairs)
        up = _unit(up)
        edges, _ = hole_edges(surface, vertices, pairs, up, params)
        centre = 0.5 * (vertices[pairs[:, 0]] + vertices[pairs[:, 1]])
        height = np.stack([(vertices[pairs[:, k]] - centre) @ up for k in (0, 1)], axis=1)
        offsets = np.where(np.isfinite(edges), edges - height, 0.0)
        if limit_mm is not None:
            offsets[np.abs(offsets) > limit_mm] = np.nan
        return cls(pairs, offsets, params)

    def targets(self, surface: Surface, vertices: np.ndarray, up: np.ndarray) -> np.ndarray:
        """Points (V, 3) the lip vertices are pulled to in a frame (the mesh placed there,
        `vertices` (V, 3), and the head's up direction), NaN rows elsewhere."""
        up = _unit(up)
        out = np.full(vertices.shape, np.nan)
        edges, feet = hole_edges(surface, vertices, self.pairs, up, self.params)
        for k in (0, 1):
            found = np.isfinite(edges[:, k]) & np.isfinite(self.offsets[:, k])
            out[self.pairs[found, k]] = feet[found, k] - self.offsets[found, k, None] * up
        return out


def where_parted(targets: np.ndarray, pairs: np.ndarray, inner_rims: np.ndarray) -> np.ndarray:
    """The rim `targets` (V, 3) (`LipRim.targets`) kept only at the lip `pairs` (P, 2) whose
    lips the texture shows parted: the opening's inner rims `inner_rims` (P, 2, 3)
    (`LipEdges.points`, NaN where the lips are closed). A hole where the reference had none
    is taken for an opening, but closed lips leave one too when the vermilion stops decoding
    (a head turned 11 degrees, lips darker than the skin): its edges, the vermilion's borders,
    pulled the lips 14-16 mm apart (development paper seed 192's S06_sadness, coarse mouth p95
    7.29 mm; 2.92 kept where parted)."""
    closed = ~np.isfinite(inner_rims).all(axis=(1, 2))
    out = targets.copy()
    out[np.asarray(pairs)[closed].ravel()] = np.nan
    return out


def hole_edges(
    surface: Surface,
    vertices: np.ndarray,
    pairs: np.ndarray,
    up: np.ndarray,
    params: RimParams,
) -> tuple[np.ndarray, np.ndarray]:
    """The hole's top and bottom edge on the line along `up` through each pair's midpoint.

    Returns
    -------
    edges : (P, 2) signed distance (mm, along up) of the top and bottom edge from the
        midpoint, NaN where no hole is found (or the surface is not matched along rays)
    feet : (P, 2, 3) the surface points at those edges, NaN likewise
    """
    edges = np.full((len(pairs), 2), np.nan)
    feet = np.full((len(pairs), 2, 3), np.nan)
    if not surface.along_rays:
        return edges, feet
    s = np.arange(-params.window_mm, params.window_mm + 0.5 * params.step_mm, params.step_mm)
    centres = 0.5 * (vertices[pairs[:, 0]] + vertices[pairs[:, 1]])
    lines = centres[:, None, :] + s[None, :, None] * up
    on = surface.project_onto(lines.reshape(-1, 3)).reshape(lines.shape)
    for k, foot in enumerate(on):
        run = _nearest_run(
            ~np.isfinite(foot).all(axis=1), s, params.min_gap_mm / params.step_mm, params.near_mm
        )
        if run is not None:
            top, bottom = run[1] + 1, run[0] - 1
            edges[k] = s[top], s[bottom]
            feet[k] = foot[top], foot[bottom]
    return edges, feet


def _nearest_run(
    off: np.ndarray, s: np.ndarray, min_length: float, near: float
) -> tuple[int, int] | None:
    """The run of `off` samples (first, last) nearest to s = 0, bounded by surface on both
    sides, at least `min_length` samples long, and spanning s = 0 or ending within `near` of
    it (farther: a nostril or a shadow, not the mouth)."""
    index = np.flatnonzero(off)
    if len(index) == 0:
        return None
    runs = np.split(index, np.flatnonzero(np.diff(index) > 1) + 1)
    runs = [r for r in runs if r[0] > 0 and r[-1] < len(s) - 1 and len(r) >= min_length]
    if not runs:
        return None

    def distance(r: np.ndarray) -> float:
        return 0.0 if s[r[0]] <= 0 <= s[r[-1]] else float(min(abs(s[r[[0, -1]]])))

    best = min(runs, key=distance)
    if distance(best) > near:
        return None
    return int(best[0]), int(best[-1])


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class HoleExits:
    """Mouth vertices on skin the scanner decoded at the reference frame, and their way out
    of the mouth: in a later frame such a vertex found inside the mouth's hole (its camera
    ray meets no surface) sits where the scanner sees through the face, which its skin
    cannot; it is drawn out to the hole's edge, onto the plane across its way out there (free
    to slide along the edge and in depth). The way out is up or down for skin above or below
    the lip line, outward along it for the corners (the hole cannot reach past them)."""

    vertices: np.ndarray  # (n,) vertex indices
    way: np.ndarray  # (n, 2) the way out in (up, right) of the head: (+-1, 0) or (0, +-1)
    params: RimParams

    @classmethod
    def at_reference(
        cls,
        surface: Surface,
        vertices: np.ndarray,
        candidates: np.ndarray,
        pairs: np.ndarray,
        up: np.ndarray,
        right: np.ndarray,
        params: RimParams | None = None,
    ) -> HoleExits:
        """The `candidates` (mouth-region vertex indices) that lie on decoded skin in the
        reference fit `vertices` (V, 3), off the lip line (through the lip `pairs`) or on it
        beyond them; `up` and `right` are the head's axes."""
        up, right = _unit(up), _unit(right)
        candidates, pairs = np.asarray(candidates), np.asarray(pairs).ravel()
        line = vertices[pairs].mean(axis=0)
        height = (vertices[candidates] - line) @ up
        lateral = (vertices[candidates] - line) @ right
        reach = np.abs((vertices[pairs] - line) @ right).max() + 1.0
        on_skin = np.isfinite(surface.project_onto(vertices[candidates])).all(axis=1)
        off_line, beyond = np.abs(height) >= 1.0, np.abs(lateral) > reach
        way = np.column_stack([np.sign(height) * off_line, np.sign(lateral) * ~off_line])
        keep = on_skin & (off_line | beyond) & surface.along_rays
        return cls(candidates[keep], way[keep], params or RimParams())

    def planes(
        self, inner: SurfaceTargets, surface: Surface, up: np.ndarray, right: np.ndarray
    ) -> SurfaceTargets:
        """`inner` with the vertices inside the hole drawn to its edges (the head's axes in
        this frame: `up`, `right`)."""
        axes = np.stack([_unit(up), _unit(right)])
        s = np.arange(self.params.step_mm, self.params.exit_mm, self.params.step_mm)

        def planes(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            points, normals = inner(x)
            inside = ~np.isfinite(surface.project_onto(x[self.vertices])).all(axis=1)
            v, out = self.vertices[inside], self.way[inside] @ axes
            if len(v):
                lines = x[v, None, :] + s[None, :, None] * out[:, None, :]
                on = surface.project_onto(lines.reshape(-1, 3)).reshape(lines.shape)
                found = np.isfinite(on).all(axis=2)
                first = np.argmax(found, axis=1)
                hit = found.any(axis=1)
                points[v[hit]] = on[hit, first[hit]]
                normals[v[hit]] = out[hit]
            return points, normals

        return planes
