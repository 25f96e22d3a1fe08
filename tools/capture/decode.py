"""Decoding raw NTSC fields into texture and range points, frame by frame.

The paper's steps (Sec. 3.1), per frame ``k`` (pattern ``P = k mod 2`` in field 0,
its complement in field 1):

1. check the fields (shape, dtype, content) -> ``bad_field`` / ``missing_frame``;
2. texture = the sum of the two fields in linear light (white light); beside it the same
   with the bands a motion between the fields leaves at the stripe boundaries refilled
   along the rows (:mod:`gem3d.tools.capture.motion_residue`), for dense optical flow;
3. stripe colours and boundaries from the difference, zero crossings with sub-pixel
   precision (:mod:`gem3d.tools.capture.zero_crossings`) -> ``no_pattern`` if none;
4. track each boundary from the previous frame, which showed the other pattern, and
   decode its four colours to the stripe boundary index by table look-up
   (:mod:`gem3d.tools.capture.boundary_tracking`) -> ``first_frame`` while only one pattern
   has been seen, ``decode_failed`` if too few boundaries decode;
5. depth: the camera ray through the boundary meets the projector plane of that
   boundary (:mod:`gem3d.tools.capture.triangulate`).

Which geometry the points are
-----------------------------
A zero crossing of field 0 minus field 1 in row ``r`` lies half-way between the two
fields: field 0 holds frame row ``2 r`` exposed at ``t_k``, field 1 frame row ``2 r + 1``
exposed at ``t_k + 1/60 s``, and the two mirror-image edges cross at the mean of their
positions.  So the points of frame ``k`` are the surface at ``t_k + 1/120 s`` (the mean
of the two field meshes), seen through frame row ``2 r + 0.5``: their image positions
are given in **field-0 pixel coordinates** ``(x, r + 0.25)`` (field-0 ``y`` is frame row
``2 y``), and triangulated with the field-0 intrinsics.  The texture (sum of the
fields) is centred on the same rows and time.  The simulator's
``CaptureTruth.reference`` is exactly this geometry, and
:mod:`gem3d.eval.capture_scores` scores against it.

The decoder reads nothing but the fields, their order and the rig: no truth, no
simulator parameters.  Frame ``k`` is the ``k``-th call (``None`` for a dropped frame
counts), or pass ``frame_index``; it shows pattern ``k mod 2``, unless a frame was lost
without notice (not passed as ``None``): the runs of three stripe colours seen along the
rows tell which pattern a frame shows (:func:`shown_pattern`), and when they clearly
say the other one, the pattern order is corrected from there on.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from .boundary_tracking import (
    BAD_DEPTH,
    REASONS,
    TrackedBoundaries,
    code_table,
    decode_boundaries,
    shown_pattern,
    start_tracks,
    stripe_triples,
)
from .motion_residue import residue_filled
from .rig import Rig
from .triangulate import boundary_planes, intersect
from .zero_crossings import field_tables, find_boundaries, texture

__all__ = ["FRAME_REASONS", "DecodedFrame", "Decoder", "DecoderParams", "decode_video"]

#: Frame status names, by their code in the database's ``flags/reason``.
FRAME_REASONS: dict[str, int] = {
    "ok": 0,
    "missing_frame": 1,
    "bad_field": 2,
    "no_pattern": 3,
    "decode_failed": 4,
    "first_frame": 5,
}


@dataclass(frozen=True)
class DecoderParams:
    """Thresholds of the decoder (algorithm settings, not properties of a capture).

    Attributes
    ----------
    gamma : float
        Camera encoding exponent (NTSC 0.45) used to linearise the fields.
    min_contrast : float
        Smallest ``|L0 - L1| / (L0 + L1)`` of a channel whose sign is trusted.
    min_difference : float
        Smallest ``|L0 - L1|`` (linear, full scale 1) trusted: the noise floor.
    min_run : int
        Shortest run of one colour (pixels) taken as a stripe.
    max_gap : int
        Most unclassified pixels between two stripes meeting at a boundary (the two
        fields' edges part by the motion between them: 4 px at 200 mm/s in depth).
    max_spread_px : float
        Largest disagreement of the switching channels' zero crossings.
    track_radius_px : float
        Tracking tolerance around the position predicted from a boundary's own velocity,
        px per frame (1/30 s): the change of its motion from one frame to the next.
    search_radius_px : float
        Largest motion along a row per frame of a boundary whose velocity is not known
        (8 px: a surface 700 mm away moving 100 mm/s in depth shifts the stripes by
        ~2.6 px per frame; turning 30 deg/s adds up to ~5 px on a face-sized surface).
    match_margin_px : float
        The chosen previous boundary must be this much nearer than any other candidate.
    match_rows : int
        A boundary with no previous one near it on its row is matched on the nearest rows
        within this many above or below (field rows) that have one: skin moving along the
        stripes brings other skin into a row (8: a disgust's upper lip rises 7 a frame; 4
        did worse on development quick seeds 242-244's disgusts).
    max_neighbour_gap_px : float
        Farthest neighbour along the row that can confirm a decoded index.
    vertical_support_px : float
        Column tolerance of a confirming boundary in the row above or below.
    bridge_frames : int
        Lost frames (dropped, bad, no pattern) tracking may bridge; beyond, start again.
    min_boundaries : int
        Fewer boundaries found: ``no_pattern``.
    min_points : int
        Fewer boundaries decoded: ``decode_failed``.
    depth_range_mm : (float, float)
        Points outside are rejected (``bad_depth``).
    black_level : int
        A field with 99.9 % of its values at or below this is black.
    saturated_fraction : float
        A field with more of its values at 255 is saturated (``bad_field``).
    residue_share : float or None
        A channel's normalised difference below this share of its plateau marks the band a
        motion between the fields left in the texture (None: no refilled texture).
    residue_gap_px : int
        Longest run of such pixels along a row that is refilled.
    residue_wide_gap_px : int or None
        The same for a second refill, reaching further (None: none), the texture the flow
        follows the mouth on (``DecodedFrame.refilled_wide``; 24 px: where a disgust's lips
        move fast, 28-38 % of the mouth's band pixels lay in runs longer than 8 px, 3-4 % in
        runs longer than 24; the mouth's hole and the background are wider).
    """

    gamma: float = 0.45
    min_contrast: float = 0.25
    min_difference: float = 0.012
    min_run: int = 2
    max_gap: int = 6
    max_spread_px: float = 1.5
    track_radius_px: float = 3.0
    search_radius_px: float = 8.0
    match_margin_px: float = 1.5
    match_rows: int = 8
    max_neighbour_gap_px: float = 40.0
    vertical_support_px: float = 3.0
    bridge_frames: int = 1
    min_boundaries: int = 20
    min_points: int = 50
    depth_range_mm: tuple[float, float] = (200.0, 3000.0)
    black_level: int = 8
    saturated_fraction: float = 0.5
    residue_share: float | None = 0.6
    residue_gap_px: int = 8
    residue_wide_gap_px: int | None = 24


@dataclass(frozen=True)
class DecodedFrame:
    """One decoded frame.

    Attributes
    ----------
    frame_index : int
    status : str
        One of :data:`FRAME_REASONS`.
    message : str
        What went wrong, in words ("" when ok, or a note such as a re-synchronised
        pattern order).
    pattern : int
        Pattern shown in field 0 (``frame_index mod n_patterns``).
    texture : ndarray of shape (H, W, 3), uint8
        Sum of the two fields (zeros when the fields are unusable); row ``r`` centred on
        frame row ``2 r + 0.5``.
    points : ndarray of shape (n, 3), float32
        Range points, camera frame, mm (empty unless ``status == "ok"``).
    pixels : ndarray of shape (n, 2), float32
        Their image positions ``(x, y)``, field-0 pixel coordinates (``y = r + 0.25``).
    boundary : ndarray of shape (n,), int32
        Their absolute stripe boundary index (between stripes ``i`` and ``i + 1``).
    counts : dict
        ``found`` (boundaries detected), ``decoded`` (points), ``rejected`` (dict
        reason -> count, reasons of :data:`gem3d.tools.capture.boundary_tracking.REASONS` and
        ``inconsistent_crossings``).
    refilled : ndarray of shape (H, W, 3), uint8, or None
        The texture with the bands a motion between the fields left refilled along the rows
        (:mod:`gem3d.tools.capture.motion_residue`); None without ``residue_share``.
    refilled_wide : ndarray of shape (H, W, 3), uint8, or None
        The same in runs up to ``residue_wide_gap_px``; None without it.
    """

    frame_index: int
    status: str
    message: str
    pattern: int
    texture: np.ndarray
    points: np.ndarray
    pixels: np.ndarray
    boundary: np.ndarray
    counts: dict = field(default_factory=dict)
    refilled: np.ndarray | None = None
    refilled_wide: np.ndarray | None = None

    @property
    def ok(self) -> bool:
        """True if the frame has geometry."""
        return self.status == "ok"

    @property
    def reason_code(self) -> int:
        """The status as the database's ``flags/reason`` code."""
        return FRAME_REASONS[self.status]


class Decoder:
    """Stateful per-video decoder: call :meth:`decode` on each frame in order.

    Parameters
    ----------
    rig : Rig
        Calibration and stripe code of the capture (a two-pattern code).
    params : DecoderParams, optional

    Raises
    ------
    ValueError
        If the rig's code does not have two patterns.
    """

    def __init__(self, rig: Rig, params: DecoderParams | None = None) -> None:
        self.rig = rig
        self.params = params or DecoderParams()
        p = self.params
        self._tables = field_tables(float(p.gamma), float(p.min_contrast), float(p.min_difference))
        self._window = rig.window()
        self._field = rig.camera_field(0)
        self._shape = (2, rig.camera.height // 2, rig.camera.width, 3)
        self._planes = boundary_planes(rig, rig.boundary_column(self._window.boundary_indices))
        self._direction = _stripe_direction(rig)
        self._table = code_table(self._window, self._direction)
        self._triples = stripe_triples(self._window)
        self.reset()

    def reset(self) -> None:
        """Forget the video: the next frame is frame 0 and a first frame."""
        self._next_index = 0
        self._tracks: TrackedBoundaries | None = None
        self._shift = 0  # pattern order correction after a frame lost unannounced

    def decode(self, fields: np.ndarray | None, frame_index: int | None = None) -> DecodedFrame:
        """Decode the next frame.

        Parameters
        ----------
        fields : ndarray of shape (2, H / 2, W, 3), uint8, or None
            Pattern field and complement field; None for a dropped frame.
        frame_index : int, optional
            The frame's number in the video (default: one more than the last call's).

        Returns
        -------
        DecodedFrame
            Never raises on bad input: the status says what happened.
        """
        k = self._next_index if frame_index is None else int(frame_index)
        self._next_index = k + 1
        pattern = (k + self._shift) % self.rig.n_patterns
        status, message = _check_fields(fields, self._shape, self.params)
        if status != "ok":
            readable = isinstance(fields, np.ndarray) and fields.shape == self._shape
            readable = readable and fields.dtype == np.uint8
            blank = np.zeros(self._shape[1:], np.uint8), None, None
            tex = self._textures(fields) if readable else blank
            return self._frame(k, status, message, pattern, tex)
        tex = self._textures(fields)
        p = self.params
        found = find_boundaries(fields, self._tables, p.min_run, p.max_gap, p.max_spread_px)
        counts: dict = {"found": len(found), "decoded": 0,
                        "rejected": {"inconsistent_crossings": found.n_inconsistent}}  # fmt: skip
        if len(found) < p.min_boundaries:
            message = f"{len(found)} stripe boundaries found (< {p.min_boundaries})"
            return self._frame(k, "no_pattern", message, pattern, tex, counts=counts)
        seen = shown_pattern(found, self._triples, self._direction)
        if seen is not None and seen != pattern:  # a frame was lost without notice
            self._shift ^= 1
            pattern = seen
            message = "pattern order re-synchronised (a frame was lost unannounced)"
        previous = self._tracks
        if previous is not None and not _can_follow(previous, k, p.bridge_frames):
            previous = None
        if previous is None:
            self._tracks = start_tracks(found, k, pattern)
            message = "one pattern seen so far: no code yet"
            return self._frame(k, "first_frame", message, pattern, tex, counts=counts)

        tracks, reason = self._decode_boundaries(found, previous, k, pattern)
        self._tracks = tracks
        keep = np.flatnonzero(tracks.index >= 0)
        pixels = np.stack([found.x[keep], found.rows[keep] + 0.25], axis=1).astype(np.float64)
        index = tracks.index[keep]
        points = self._triangulate(pixels, index)
        good = np.all(np.isfinite(points), axis=1)
        z_lo, z_hi = p.depth_range_mm
        good &= (points[:, 2] >= z_lo) & (points[:, 2] <= z_hi)
        reason[keep[~good]] = BAD_DEPTH
        tracks.index[keep[~good]] = -1
        keep, pixels, index, points = keep[good], pixels[good], index[good], points[good]
        tally = np.bincount(reason, minlength=len(REASONS))
        counts["rejected"].update({REASONS[c]: int(tally[c]) for c in range(1, len(REASONS))})
        counts["decoded"] = len(keep)
        if len(keep) < p.min_points:
            message = f"{len(keep)} boundaries decoded (< {p.min_points})"
            return self._frame(k, "decode_failed", message, pattern, tex, counts=counts)
        return self._frame(k, "ok", message, pattern, tex, points, pixels, index, counts)

    def _textures(self, fields: np.ndarray) -> tuple[np.ndarray, ...]:
        """The fields' texture, and that texture refilled in runs up to either reach (None
        without `residue_share`, or the wide reach)."""
        tex = texture(fields, self._tables)
        p = self.params
        if p.residue_share is None:
            return tex, None, None
        fill = partial(residue_filled, tex, fields, self._tables, p.residue_share)
        wide = None if p.residue_wide_gap_px is None else fill(p.residue_wide_gap_px)
        return tex, fill(p.residue_gap_px), wide

    def _decode_boundaries(self, found, previous, k, pattern):
        p = self.params
        return decode_boundaries(
            found, previous, k, pattern, self._table, self.rig.n_colors, self._direction,
            p.track_radius_px, p.search_radius_px, p.match_margin_px, p.max_neighbour_gap_px,
            p.vertical_support_px, p.match_rows,
        )  # fmt: skip

    def _triangulate(self, pixels: np.ndarray, index: np.ndarray) -> np.ndarray:
        rays = self._field.pixel_rays(pixels)
        return intersect(rays, self._planes[index - self._window.start])

    def _frame(self, k, status, message, pattern, tex, points=None, pixels=None, index=None,
               counts=None) -> DecodedFrame:  # fmt: skip
        return DecodedFrame(
            frame_index=k,
            status=status,
            message=message,
            pattern=pattern,
            texture=tex[0],
            refilled=tex[1],
            refilled_wide=tex[2],
            points=np.zeros((0, 3), np.float32) if points is None else points.astype(np.float32),
            pixels=np.zeros((0, 2), np.float32) if pixels is None else pixels.astype(np.float32),
            boundary=np.zeros(0, np.int32) if index is None else index.astype(np.int32),
            counts=counts if counts is not None else {"found": 0, "decoded": 0, "rejected": {}},
        )


def decode_video(
    rig: Rig, frames: Iterable[np.ndarray | None], params: DecoderParams | None = None
) -> Iterator[DecodedFrame]:
    """Decode a video's frames in order (one :class:`Decoder`).

    Parameters
    ----------
    rig : Rig
    frames : iterable of (2, H / 2, W, 3) uint8 arrays or None
        Raw fields per frame (None: dropped).
    params : DecoderParams, optional

    Yields
    ------
    DecodedFrame
    """
    decoder = Decoder(rig, params)
    for fields in frames:
        yield decoder.decode(fields)


def _can_follow(previous: TrackedBoundaries, k: int, bridge_frames: int) -> bool:
    """Can frame ``k`` take the other half of its codes from ``previous``?

    The frame just before always; across up to ``bridge_frames`` lost frames only if
    ``previous`` had complete codes itself (its colours in both patterns).
    """
    gap = k - previous.frame_index
    if gap == 1:
        return True
    return 1 < gap <= 1 + bridge_frames and bool(np.any(previous.index >= 0))


def _check_fields(fields: object, shape: tuple[int, ...], params: DecoderParams):
    """Status and message of raw fields before decoding ("ok" if usable)."""
    if fields is None:
        return "missing_frame", "no data for this frame (dropped)"
    if not isinstance(fields, np.ndarray):
        return "bad_field", f"fields must be a numpy array, got {type(fields).__name__}"
    if fields.shape != shape:
        return "bad_field", f"fields have shape {fields.shape}, expected {shape}"
    if fields.dtype != np.uint8:
        return "bad_field", f"fields have dtype {fields.dtype}, expected uint8"
    n = fields[0].size
    black = [np.count_nonzero(f > params.black_level) < 1e-3 * n for f in fields]
    if all(black):
        return "no_pattern", "both fields are black (projector off or nothing in view)"
    if any(black):
        return "bad_field", "a field is black while the other is not (a field was lost)"
    for p, f in enumerate(fields):
        share = np.count_nonzero(f == 255) / n
        if share > params.saturated_fraction:
            return "bad_field", f"field {p} is saturated ({100 * share:.0f}% of values at 255)"
    return "ok", ""


def _stripe_direction(rig: Rig) -> int:
    """+1 if the projector column grows with the camera column where both look."""
    depths = np.linspace(100.0, 5000.0, 491)
    centre = np.stack([np.zeros_like(depths), np.zeros_like(depths), depths], axis=1)
    uv = rig.project_to_projector(centre)
    p = rig.projector
    z = depths[np.nanargmin(np.hypot(uv[:, 0] - p.cx, uv[:, 1] - p.cy))]
    u = rig.project_to_projector(np.array([[-0.01 * z, 0.0, z], [0.01 * z, 0.0, z]]))[:, 0]
    return 1 if u[1] > u[0] else -1
