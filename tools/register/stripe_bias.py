"""What the range surface makes of a face between its stripes, predicted and taken out.

The range surface (`range_surface`) smooths stripes about 5 mm apart. Where the skin curves
faster than that (the nose's ridge and tip, the lips and the creases around them) it cuts
across: behind the skin on a ridge, in front of it in a hollow. At the development seeds'
references the feet the fit was drawn onto were 0.4 mm deep at the nose and 0.5 mm forward
at the mouth on average (1.0 and 1.4 mm RMS). Fitted to them, the shape model read a flatter
face and, held on the surface, narrowed it: the jaw 0.35 mm a side and 0.8 mm forward, the
cheeks 0.6 mm. The feet taken on the true skin along the same rays removed both.

The bias follows from the face's shape, which the fit already has roughly: that face is
sampled where the capture's stripes were (the surface's nodes), smoothed as they were, and
compared with itself. The difference is taken from the capture's surface (analysis by
synthesis, as a scanner's model of its own blur; no truth is read).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.interpolate import LinearNDInterpolator

from .frame_fit import vertex_normals
from .range_surface import RangeSurface, met_on_rays, node_rbf


def stripe_bias(
    surface: RangeSurface, face: np.ndarray, faces: np.ndarray
) -> Callable[[np.ndarray], np.ndarray]:
    """The surface's depth bias (mm, + deeper than the skin) as a function of ray coordinates
    q (m, 2) (mm at `surface.z_ref`), for a face like the mesh `face` (n, 3, camera frame;
    quad `faces`): the face's depth at the surface's nodes, smoothed as the
    capture's nodes were, minus the face's own depth. Zero off the face's seen side; at a
    node beyond it the capture's own depth stands in, so the edge is smoothed alike."""
    normals = vertex_normals(face, faces)
    seen = (normals * face).sum(axis=1) < 0  # facing the camera at the origin
    q = face[seen, :2] / face[seen, 2:] * surface.z_ref
    depth = LinearNDInterpolator(q, face[seen, 2])
    at_nodes = depth(surface.nodes)
    beyond = ~np.isfinite(at_nodes)
    at_nodes[beyond] = surface.depth_on_rays(surface.nodes[beyond] / surface.z_ref)
    keep = np.isfinite(at_nodes)
    smoothed = node_rbf(
        surface.nodes[keep], at_nodes[keep], surface.node_counts[keep], surface.params
    )

    def bias(at: np.ndarray) -> np.ndarray:
        own = depth(at)
        out = np.zeros(len(at))
        on = np.isfinite(own)
        if np.any(on):
            out[on] = smoothed(at[on]) - own[on]
        return out

    return bias


@dataclass(frozen=True)
class DebiasedSurface:
    """A capture's range surface with its predicted bias between the stripes taken out
    (`stripe_bias`); queried along camera rays as the surface is."""

    surface: RangeSurface
    bias: Callable[[np.ndarray], np.ndarray]
    along_rays: ClassVar[bool] = True

    @classmethod
    def of(cls, surface: RangeSurface, face: np.ndarray, faces: np.ndarray) -> DebiasedSurface:
        """`surface` with the bias it has on a face like `face` (n, 3) removed."""
        return cls(surface, stripe_bias(surface, face, faces))

    def depth_on_rays(self, uv: np.ndarray) -> np.ndarray:
        """Camera-frame Z (m,) on the rays (X / Z, Y / Z) (m, 2); NaN where not valid."""
        z = self.surface.depth_on_rays(uv)
        ok = np.isfinite(z)
        if np.any(ok):
            z[ok] -= self.bias(uv[ok] * self.surface.z_ref)
        return z

    def project_onto(self, points: np.ndarray) -> np.ndarray:
        """The surface point on each point's camera ray (m, 3); NaN rows where none."""
        return met_on_rays(points, self.depth_on_rays)
