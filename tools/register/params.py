"""What registering a video takes: its parameters, and the interfaces of its pluggable parts.

`RegistrationParams` holds every weight of the per-frame fit in one place; the protocols are
what the fit asks of a frame's measured surface and of the skin trackers and the mouth's
opening finder, so tests and other scanners can plug in their own.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .asap import AsapParams
from .mouth_opening import LipEdges
from .skin_flow import FlowParams
from .skin_reacquire import ReacquireParams
from .skin_tracking import SkinTracks


class SkinReacquirer(Protocol):
    """Skin of the reference frame's coarse fit `reference` (V, 3), frame `ref`, looked for
    again in frame `t` around `guess` (V, 3), for the vertices `candidates`: (V, 3)
    camera-frame targets, NaN where none."""

    def __call__(
        self, t: int, reference: np.ndarray, ref: int, guess: np.ndarray, candidates: np.ndarray
    ) -> np.ndarray: ...


class SkinTracker(Protocol):
    """Skin points of the reference frame's coarse fit (V, 3) at frame `ref`, tracked
    through the video: camera-frame targets and, where the surface has none, lines of sight
    (`SkinTracks`); `motion` (T, 4, 4) is the head's rigid motion of each frame since the
    reference (NaN where unknown)."""

    def __call__(self, reference: np.ndarray, ref: int, motion: np.ndarray) -> SkinTracks: ...


class OpeningFinder(Protocol):
    """The lips' edges and the mouth's corners in frame `t`'s texture (`mouth_opening`),
    looked for on the lines along `up` through the lip pairs of the mesh placed there,
    `vertices` (V, 3); `along` is the lip line's direction. None where the frame has no
    texture."""

    def __call__(
        self, t: int, vertices: np.ndarray, up: np.ndarray, along: np.ndarray
    ) -> LipEdges | None: ...


class Surface(Protocol):
    """A frame's measured surface, as the fit queries it."""

    #: whether `project_onto` matches a point along its camera ray (from the origin), so only
    #: points whose surface faces the camera can be matched (else by closest point)
    along_rays: bool

    def project_onto(self, points: np.ndarray) -> np.ndarray:
        """The surface point (m, 3) matched to each point (m, 3); NaN rows where none."""
        ...


@dataclass(frozen=True)
class RegistrationParams:
    """Weights of the per-frame fit (all in one place; a mesh edge and a vertex drawn onto
    the surface weigh 1)."""

    feature_weight: float = 20.0  # tracked feature points
    reference_depth_share: float = 0.0  # of a feature point's pull along its line of sight
    # placing and laying a capture's reference (its depth is the range surface's at its pixel,
    # at the nose's base the upper lip's behind it: `lines_of_sight`); later frames hold the
    # reference's offsets from the points, so a steady depth bias cancels there
    reference_feature_weight: float = 1.0  # the annotated first-frame points on a face's shape
    reference_tight: tuple[str, ...] = ()  # feature points it follows at feature_weight instead
    skin_weight: float = 4.0  # skin points tracked in the texture (or by flow, at the mouth)
    inner_lip_skin: bool = False  # the lips' inner rims tracked as skin too: at a closed
    # mouth's reference the hole opens under them, and their tracks stay on the teeth or go
    # with the other lip (10-35 mm off in the development seeds' wide surprises and disgusts)
    hidden_mm: float | None = 1.0  # a vertex whose surface point met along its camera ray
    # lies in front of it and this much nearer to another part of the mesh is hidden behind
    # that part: no surface pull there (`occlusion`; None: every facing vertex pulled)
    rim_weight: float = 10.0  # lips pulled to the mouth hole's edges (0: off, no exits either)
    opening_weight: float = 10.0  # lips' edges and corners seen in the texture (0: off)
    rim_where_parted: bool = True  # a lip pair pulled to the range hole's edges only where
    # the texture shows its lips parted (`lip_rim.where_parted`; off, or with no texture
    # opening to ask, `opening_weight` 0: wherever there is a hole)
    rim_offset_limit_mm: float | None = 12.0  # a lip vertex farther than this from its
    # hole's edge at the reference is not that edge's: no rim pull (`LipRim.at_reference`;
    # None: any)
    opening_agreement_mm: float = 4.0  # other lip pulls farther across the opening: dropped
    border_skin_first: bool = True  # ...but at the vermilion's borders a skin track wins:
    # an edge looked for around a lip that moved 20 mm finds another (15 mm off, its track 0.3)
    lip_order_mm: float | None = 1.0  # a lip pull this far on the wrong side of its lip's
    # inner rim seen in the texture (an upper-lip one below it, ...) is dropped (`lip_order`)
    lip_order_sights: bool = True  # ...and a skin track's line of sight likewise (its point
    # nearest the frame's guess, `lines_of_sight.nearest_on_sights`)
    stabilized: tuple[str, ...] = ("lk",)  # the skin trackers ("lk", "flow") run on images
    # with the head's rigid motion undone
    lk_slip_mm: float = 8.0  # an LK mouth track this far from the flow's slid: the flow's kept
    slip_by_appearance: bool = True  # ...unless LK's looks more like its skin (`patch_match`)
    feature_slip_mm: float | None = 8.0  # a feature point this far from its vertex's skin
    # track (the flow's, `FlowParams.fill`) slid: dropped in that frame, the skin track kept
    # (None: not checked)
    # skin with no range surface at its tracked pixel (the stripes never reached it, or a fast
    # motion left a hole) pulled across its line of sight (`SkinTracks.sights`), in these
    # regions: everywhere, the weakly textured forehead, cheeks, chin and jaw came out
    # 0.01-0.09 mm RMS worse (development quick seeds 1 and 3)
    sight_regions: tuple[str, ...] = ("mouth", "brows", "eyes")
    frame: AsapParams = AsapParams(iterations=3)  # each frame, from the moved reference
    reference: AsapParams = AsapParams(iterations=15)  # laying the generic model on the first
    shape_modes: int = 30  # modes of the neutral shape model placed first (0: generic model)
    shape_noise_mm: float = 1.0  # its fit's tolerance at a point or a tangent plane
    shape_robust_mm: float | None = 0.5  # planes farther from its fit weigh less (Huber;
    # along camera rays: a capture's range surface, wrong where the stripes miss the skin)
    stripe_bias_rounds: int = 2  # a capture's reference placed again on its range surface
    # with the surface's bias between the stripes, predicted on the face last placed, taken out
    # (`stripe_bias`; 0: not), then laid and fitted on that surface
    min_facing: float = 0.3  # cosine between a vertex normal and its ray, to be drawn along it
    dense_smoothness: float = 2.0  # weight of the Laplacian of the dense refinement
    dense_prior: float = 0.2  # pull of the dense refinement toward the upsampled coarse fit
    dense_biharmonic: tuple[str, ...] = ("mouth",)  # dense regions that follow the coarse mesh by
    # biharmonic interpolation instead of its bilinear patches (`frame_fit.dense_interpolation`)
    dense_detail: bool = True  # the dense shape's detail carried from the reference frame on
    dense_steps: int = 1  # draws of the dense mesh onto the surface, each from the last
    dense_pinned: bool = False  # the dense mesh's coarse vertices kept at the coarse fit
    refit_mm: tuple[float, float] | None = (2.0, 6.0)  # fitted again where it moved this far
    min_tracked: int = 6  # feature points a frame after the reference needs to be fitted
    # (fewer: bridged from its neighbours); the head's motion is matched on the still skin too
    jaw_hinge: bool = True  # each frame's prior has the lower face turned open about the jaw's
    # hinge by the angle its tracked chin and jaw skin show (`jaw_hinge`)
    dense_jaw: bool = True  # ...and the dense mesh's prior likewise, by the dense mesh's own
    # shares (`jaw_hinge.dense_carried_share`), the coarse fit's departure from its prior
    # added through the interpolation
    temporal_weight: float = 0.25  # each neighbour frame's share in a frame's mesh, brought
    # onto it by their still skin (`sequence_fit.smoothed_in_time`)
    reacquire: ReacquireParams = ReacquireParams()  # lost lower-face skin looked for again
    flow: FlowParams | None = FlowParams()  # mouth skin LK lost, followed by optical flow
