"""What the scanner's camera records: raw NTSC fields of a mesh lit by the BCSL patterns.

The capture (paper Sec. 3.1): an NTSC camera delivers frames of two interlaced 640 x 240
fields, each exposed for 1/60 s; the genlocked projector shows, in frame ``k``, pattern
``P = k mod s`` during field 0 and its complement during field 1.  Field 0 is exposed at
``t_k``, field 1 at ``t_k + 1/60 s``; the face moves in between, so the caller gives the
mesh at both field times.

One field, step by step (:func:`simulate_fields`):

1. rasterise the mesh into the field (:mod:`gem3d.tools.face.render`; field ``p`` row ``r``
   is frame row ``2 r + p``, see :mod:`gem3d.tools.capture.rig`);
2. projector visibility: render a depth map from the projector's viewpoint; a surface
   point is lit only if it is the first surface on its projector ray and faces it;
3. projected light at the point: its projector column picks the stripe, the stripe its
   colour in the pattern (or complement); the projector's defocus is a Gaussian blur
   across columns, computed in closed form (the pattern only varies along columns);
   light falls off with the cosine of incidence and the inverse square of distance;
4. reflected signal: albedo x (colour mixing (crosstalk) x (projector light + ambient));
5. the camera: optical blur, shot and read noise, gamma encoding, 8-bit quantisation.

:func:`simulate_projection` is the same physics for an arbitrary projector image (a
static scene, e.g. the Gray-code baseline): step 3 then samples the image, each projector
pixel a uniformly lit square blurred by the defocus Gaussian in both directions.

Lens distortion is applied by warping the vertices before rasterising (exact at the
vertices, linear in between: fine for meshes whose triangles span a few pixels).
All units mm and seconds; images linear in [0, 1] until the gamma step. The per-pixel
kernels are in `field_kernels`; the rest stays in one module (about 650 lines) because it is
one field's physics, step by step, with the parameters and the ground truth it records.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np
from scipy.ndimage import gaussian_filter1d

from gem3d.tools.face.render import Camera, rasterize, triangulate, vertex_normals

from .field_kernels import encode_kernel, shade_kernel
from .rig import PinholeIntrinsics, Rig

__all__ = [
    "CaptureParams",
    "CaptureTruth",
    "FieldTruth",
    "field_times",
    "simulate_fields",
    "simulate_projection",
    "simulate_video",
    "srgb_to_linear",
]

#: Frame row offset of the reference geometry: the decoder's boundaries come from the
#: difference of field 0 (frame row 2r) and field 1 (frame row 2r + 1).
REFERENCE_ROW_OFFSET = 0.5


@dataclass(frozen=True)
class CaptureParams:
    """Physical parameters of the simulated capture (all in one place, realistic defaults).

    Attributes
    ----------
    exposure : float
        Linear camera signal (fraction of saturation) of a white (albedo 1) surface
        facing the projector at ``reference_distance_mm`` under one fully-on projector
        channel.  0.6: an operator sets the iris so that bright skin (albedo ~0.7) stays
        clear of saturation in the brightest (crosstalk-boosted) channel.
    ambient : float
        Room light on the face, relative to one projector channel.  0.04: structured-light
        capture is done in a dimmed room; the room light only lowers the stripes'
        contrast (it cancels in the pattern - complement difference).
    projector_black : float
        Light an "off" channel still emits, relative to "on".  0.004: the contrast of a
        2004 LCD/DLP data projector is a few hundred to one (Infocus LP-70: ~250:1).
    projector_blur_px : float
        Gaussian defocus of the projector, sigma in projector pixels.  1.0: a projector
        focused at 700 mm with an f/2 lens keeps a ~1-2 px blur circle over a face's
        +-100 mm depth; it also stands for the pixel fill factor.
    camera_blur_px : float
        Gaussian optical blur of the camera, sigma in frame pixels (applied as sigma in x
        and sigma / 2 in field rows).  0.6: lens PSF plus pixel integration of a
        1/3-inch CCD; RGB component video output (composite video would blur colour far
        more).
    crosstalk : tuple of 3 tuples of 3 floats
        ``crosstalk[c][j]``: response of camera channel ``c`` to projector primary ``j``.
        The overlap of projector primaries and camera colour filters gives 2-12 %
        off-diagonal terms, largest between neighbouring bands (R-G, G-B).
    full_well : float
        Electrons at saturation: shot noise is ``sqrt(signal * full_well)`` electrons.
        10000 e-: a 1/3-inch interline CCD pixel of the HyperHAD type.
    read_noise : float
        Read plus analogue video noise, electrons rms.  30 e- (0.3 % of full scale,
        a ~50 dB SNR NTSC camera).
    gamma : float
        Camera encoding exponent, ``V = L ** gamma``.  0.45 is the NTSC/Rec.601 transfer
        the camera applies before the 8-bit digitiser.
    reference_distance_mm : float
        Distance at which the inverse-square falloff of projector light is 1 (the
        working distance).
    field_interval_s : float
        Time between the two field exposures (NTSC: 1/60 s).  Used by
        :func:`simulate_video` and :func:`field_times`; :func:`simulate_fields` takes the
        mesh at both times from the caller.
    motion_blur_samples : int
        Sub-exposure samples averaged per field (1: none).  Within one field the motion is
        taken as linear between the two given meshes; blur is symmetric about the field
        time, so boundary positions barely move; it costs one render per sample, hence
        off by default.
    shadow_map_scale : float
        Resolution of the projector depth map relative to the projector's (0.5: one texel
        per 2 x 2 projector pixels, 1.6 mm at 700 mm; shadows edges are that sharp).
    shadow_bias_mm : float
        Depth tolerance of the shadow test (against self-shadowing "acne").
    """

    exposure: float = 0.6
    ambient: float = 0.04
    projector_black: float = 0.004
    projector_blur_px: float = 1.0
    camera_blur_px: float = 0.6
    crosstalk: tuple[tuple[float, float, float], ...] = (
        (1.00, 0.10, 0.02),
        (0.08, 1.00, 0.12),
        (0.02, 0.10, 1.00),
    )
    full_well: float = 10000.0
    read_noise: float = 30.0
    gamma: float = 0.45
    reference_distance_mm: float = 700.0
    field_interval_s: float = 1.0 / 60.0
    motion_blur_samples: int = 1
    shadow_map_scale: float = 0.5
    shadow_bias_mm: float = 1.0

    def __post_init__(self) -> None:
        m = np.asarray(self.crosstalk, dtype=np.float64)
        if m.shape != (3, 3) or np.any(m < 0):
            raise ValueError(f"crosstalk must be a non-negative 3x3 matrix, got {m}")
        checks = {
            "exposure": self.exposure > 0,
            "ambient": self.ambient >= 0,
            "projector_black": 0 <= self.projector_black < 1,
            "projector_blur_px": self.projector_blur_px >= 0,
            "camera_blur_px": self.camera_blur_px >= 0,
            "full_well": self.full_well > 0,
            "read_noise": self.read_noise >= 0,
            "gamma": self.gamma > 0,
            "motion_blur_samples": self.motion_blur_samples >= 1,
            "shadow_map_scale": 0 < self.shadow_map_scale <= 2,
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"CaptureParams: invalid {', '.join(bad)}")

    def noiseless(self) -> CaptureParams:
        """The same capture without shot and read noise."""
        return replace(self, full_well=math.inf, read_noise=0.0)

    def with_noise_scale(self, scale: float) -> CaptureParams:
        """The same capture with shot and read noise (standard deviations) times ``scale``."""
        if scale <= 0:
            return self.noiseless()
        # shot sd ~ sqrt(S / full_well), read sd = read_noise / full_well (relative units)
        return replace(self, full_well=self.full_well / scale**2,
                        read_noise=self.read_noise / scale)  # fmt: skip


@dataclass(frozen=True)
class FieldTruth:
    """Ground truth of one camera field (or of the decoder's reference field).

    Attributes
    ----------
    depth : ndarray of shape (H, W), float32
        Camera-frame z of the visible surface at each pixel centre, mm; NaN where empty.
    column : ndarray of shape (H, W), float32
        Projector x coordinate (pixels, distorted) of the visible point; NaN where the
        point is not lit (shadowed, facing away, outside the projector's image) or empty.
    surface : ndarray of shape (H, W), bool
        Some surface is visible.
    lit : ndarray of shape (H, W), bool
        The visible point is lit by the projector.
    frame_row_offset : float
        Row ``r`` of these arrays is frame row ``2 r + frame_row_offset``.
    time : float
        Time of this geometry after field 0's exposure, s.
    """

    depth: np.ndarray
    column: np.ndarray
    surface: np.ndarray
    lit: np.ndarray
    frame_row_offset: float
    time: float


@dataclass(frozen=True)
class CaptureTruth:
    """Ground truth of one simulated frame.

    Attributes
    ----------
    fields : tuple of 2 FieldTruth
        Field 0 (pattern, frame rows 2r, time 0) and field 1 (complement, frame rows
        2r + 1, one field interval later).
    reference : FieldTruth
        The geometry the decoder reconstructs: the mean of the two field meshes, seen at
        frame rows ``2 r + 0.5`` (see :mod:`gem3d.tools.capture.decode`).
    pattern : int
        Pattern shown in field 0.
    """

    fields: tuple[FieldTruth, FieldTruth]
    reference: FieldTruth
    pattern: int


def field_times(frame_index: int, fps: float = 30.0, params: CaptureParams | None = None):
    """Exposure times of a frame's two fields.

    Parameters
    ----------
    frame_index : int
    fps : float
        Frame rate (NTSC: 30, strictly 29.97).
    params : CaptureParams, optional
        For the field interval (default 1/60 s).

    Returns
    -------
    tuple of 2 float
        ``(t_k, t_k + field_interval_s)`` with ``t_k = frame_index / fps``, seconds.
    """
    dt = (params or CaptureParams()).field_interval_s
    t0 = frame_index / fps
    return t0, t0 + dt


def srgb_to_linear(values: np.ndarray) -> np.ndarray:
    """sRGB-encoded uint8 (or float in [0, 1]) to linear float32 in [0, 1]."""
    v = np.asarray(values)
    if v.dtype == np.uint8:
        return _SRGB_LUT[v]
    v = np.clip(v.astype(np.float32), 0.0, 1.0)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(np.float32)


_c = np.arange(256) / 255.0
_SRGB_LUT = np.where(_c <= 0.04045, _c / 12.92, ((_c + 0.055) / 1.055) ** 2.4).astype(np.float32)
_SRGB_LUT.setflags(write=False)
del _c


# --------------------------------------------------------------------------- the frame


def simulate_fields(
    rig: Rig,
    vertices: tuple[np.ndarray, np.ndarray] | np.ndarray,
    faces: np.ndarray,
    albedo: np.ndarray | None = None,
    *,
    uv: np.ndarray | None = None,
    texture: np.ndarray | None = None,
    frame_index: int = 0,
    params: CaptureParams | None = None,
    seed: int | np.random.Generator = 0,
    return_truth: bool = False,
) -> np.ndarray | tuple[np.ndarray, CaptureTruth]:
    """Raw camera fields of one frame: pattern ``frame_index mod s`` and its complement.

    Parameters
    ----------
    rig : Rig
        Camera, projector and stripe code.
    vertices : pair of ndarray of shape (V, 3), or ndarray of shape (2, V, 3)
        The mesh in the camera frame, mm, at the exposure of field 0 and of field 1.
    faces : ndarray of shape (F, 3) or (F, 4), int
        Triangles or quads.
    albedo : ndarray of shape (V, 3), optional
        Per-vertex albedo: float, linear, in [0, 1]; or uint8, sRGB.  Default grey 0.5.
    uv : ndarray of shape (V, 2), optional
        Texture coordinates (v = 0 at the texture's bottom row), with ``texture``.
    texture : ndarray of shape (Ht, Wt, 3), uint8, optional
        sRGB albedo image (as in the subjects file); replaces ``albedo``.
    frame_index : int
        Frame number ``k``: field 0 shows pattern ``k mod n_patterns``.
    params : CaptureParams, optional
        Defaults to ``CaptureParams()``.
    seed : int or numpy.random.Generator
        Noise source (a Generator is advanced, so a video can share one).
    return_truth : bool
        Also return the :class:`CaptureTruth`.

    Returns
    -------
    fields : ndarray of shape (2, H / 2, W, 3), uint8
        ``[0]`` the pattern field (frame rows 0, 2, ...), ``[1]`` the complement field
        (frame rows 1, 3, ...); ``H, W`` the camera's frame size (480, 640).
    truth : CaptureTruth
        Only if ``return_truth``.
    """
    params = params or CaptureParams()
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    v0, v1 = _check_vertices(vertices)
    scene = _Scene.build(rig, v0, faces, albedo, uv, texture)
    pattern = int(frame_index) % rig.n_patterns
    code = rig.window()
    bits = code.code.pattern_colors(pattern)[code.start : code.start + code.count] > 0
    shown = (bits.astype(np.float64), 1.0 - bits.astype(np.float64))

    fields = np.empty((2, rig.camera.height // 2, rig.camera.width, 3), np.uint8)
    truths = []
    n = params.motion_blur_samples
    for parity in (0, 1):
        # the mesh moves linearly from v0 (a = 0) to v1 (a = 1), a in field intervals;
        # field p is centred at a = p and exposed over [p - 1/2, p + 1/2]
        centre = _light_field(rig, scene, _along(v0, v1, parity), parity, shown[parity], params)
        signal = centre.signal
        if n > 1:
            signal = np.zeros_like(signal)
            for s in range(n):
                a = parity + (s + 0.5) / n - 0.5
                lit = _light_field(rig, scene, _along(v0, v1, a), parity, shown[parity], params)
                signal += lit.signal / n
        fields[parity] = _expose(signal, params, rng)
        truths.append(centre.truth(parity, parity * params.field_interval_s))
    if not return_truth:
        return fields
    ref = _light_field(rig, scene, _along(v0, v1, 0.5), REFERENCE_ROW_OFFSET, shown[0], params)
    reference = ref.truth(REFERENCE_ROW_OFFSET, 0.5 * params.field_interval_s)
    return fields, CaptureTruth((truths[0], truths[1]), reference, pattern)


def simulate_video(
    rig: Rig,
    vertices_at: Callable[[float], np.ndarray],
    faces: np.ndarray,
    n_frames: int,
    albedo: np.ndarray | None = None,
    *,
    uv: np.ndarray | None = None,
    texture: np.ndarray | None = None,
    fps: float = 30.0,
    params: CaptureParams | None = None,
    seed: int | np.random.Generator = 0,
    return_truth: bool = False,
) -> Iterator[np.ndarray | tuple[np.ndarray, CaptureTruth]]:
    """Frames of a moving mesh, one after the other (see :func:`simulate_fields`).

    Parameters
    ----------
    vertices_at : callable
        ``vertices_at(t)`` gives the (V, 3) mesh at time ``t`` seconds.
    n_frames : int
    fps : float
        Frame rate; frame ``k``'s fields are exposed at :func:`field_times`.
    seed : int or numpy.random.Generator
        One generator drives the whole video.
    (others as in :func:`simulate_fields`)

    Yields
    ------
    fields, or (fields, truth)
        Per frame.
    """
    params = params or CaptureParams()
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    for k in range(n_frames):
        t0, t1 = field_times(k, fps, params)
        yield simulate_fields(
            rig, (vertices_at(t0), vertices_at(t1)), faces, albedo, uv=uv, texture=texture,
            frame_index=k, params=params, seed=rng, return_truth=return_truth,
        )  # fmt: skip


def simulate_projection(
    rig: Rig,
    vertices: np.ndarray,
    faces: np.ndarray,
    image: np.ndarray,
    albedo: np.ndarray | None = None,
    *,
    uv: np.ndarray | None = None,
    texture: np.ndarray | None = None,
    parity: int | None = None,
    params: CaptureParams | None = None,
    seed: int | np.random.Generator = 0,
    return_truth: bool = False,
) -> np.ndarray | tuple[np.ndarray, FieldTruth | tuple[FieldTruth, FieldTruth]]:
    """What the camera records of a static mesh while the projector shows ``image``.

    The physics of :func:`simulate_fields` (projector visibility and shadows, defocus,
    cosine and inverse-square falloff, albedo, ambient light, crosstalk, camera blur,
    noise, gamma, 8 bits), with the stripe pattern replaced by an arbitrary image: a
    projector pixel ``(i, j)`` is a uniformly lit square centred on ``(x, y) = (j, i)``,
    blurred by the defocus Gaussian (``projector_blur_px``) along both axes; an "off"
    pixel still emits ``projector_black``.

    Parameters
    ----------
    rig : Rig
    vertices : ndarray of shape (V, 3)
        The mesh in the camera frame, mm (static: one mesh for both fields).
    faces : ndarray of shape (F, 3) or (F, 4), int
    image : ndarray of shape (H_p, W_p) or (H_p, W_p, 3)
        The projector image, ``(H_p, W_p)`` the projector's size: grey (all three
        primaries alike) or RGB (channel ``c`` drives primary ``c``); uint8 (0..255) or
        float in [0, 1], taken as linear light (binary patterns are unaffected by the
        projector's tone curve).
    albedo, uv, texture
        As in :func:`simulate_fields`.
    parity : {None, 0, 1}
        None: a full interlaced frame, both fields exposed under ``image``; 0 or 1: that
        field only.
    params : CaptureParams, optional
        ``motion_blur_samples`` is ignored (the mesh is static).
    seed : int or numpy.random.Generator
        Noise source (a Generator is advanced, so a sequence of images can share one).
    return_truth : bool
        Also return the ground truth.

    Returns
    -------
    camera : ndarray of shape (H, W, 3) or (H / 2, W, 3), uint8
        The frame (row ``2 r + p`` from field ``p``), or the field ``parity``.
    truth : FieldTruth, or tuple of 2 FieldTruth
        Only if ``return_truth``: that of the field, or of fields 0 and 1 of the frame
        (``column`` is the projector x of the point seen, as for the stripes).
    """
    params = params or CaptureParams()
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices: expected one (V, 3) mesh (static scene), got {v.shape}")
    if parity not in (None, 0, 1):
        raise ValueError(f"parity must be None, 0 or 1, got {parity!r}")
    scene = _Scene.build(rig, v, faces, albedo, uv, texture)
    light = _projector_image(rig, image)
    out, truths = [], []
    for p in (0, 1) if parity is None else (parity,):
        lit = _light_field(rig, scene, v, p, _NO_STRIPES, params, light)
        out.append(_expose(lit.signal, params, rng))
        truths.append(lit.truth(p, p * params.field_interval_s))
    if parity is None:
        camera = np.empty((rig.camera.height, rig.camera.width, 3), np.uint8)
        camera[0::2], camera[1::2] = out
        truth = (truths[0], truths[1])
    else:
        camera, truth = out[0], truths[0]
    return (camera, truth) if return_truth else camera


# --------------------------------------------------------------------------- internals


#: Stand-ins for the unused light source of :func:`shade_kernel`.
_NO_STRIPES = np.zeros((0, 3), np.float64)
_NO_IMAGE = np.zeros((0, 0, 3), np.float64)


def _projector_image(rig: Rig, image: np.ndarray) -> np.ndarray:
    """A projector image as (H_p, W_p, 3) float64 light in [0, 1] (see simulate_projection)."""
    img = np.asarray(image)
    size = (rig.projector.height, rig.projector.width)
    if img.ndim not in (2, 3) or img.shape[:2] != size or (img.ndim == 3 and img.shape[2] != 3):
        raise ValueError(
            f"image: expected the projector's ({size[0]}, {size[1]}) or "
            f"({size[0]}, {size[1]}, 3), got {img.shape}"
        )
    light = img / 255.0 if img.dtype == np.uint8 else np.clip(img.astype(np.float64), 0.0, 1.0)
    if light.ndim == 2:
        light = np.repeat(light[:, :, None], 3, axis=2)
    return np.ascontiguousarray(light, dtype=np.float64)


def _along(v0: np.ndarray, v1: np.ndarray, a: float) -> np.ndarray:
    """The mesh at ``a`` field intervals after field 0 (linear motion)."""
    return v0 if a == 0 else v1 if a == 1 else (1.0 - a) * v0 + a * v1


def _check_vertices(vertices: object) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(vertices, np.ndarray) and vertices.ndim == 3:
        pair = (vertices[0], vertices[1]) if len(vertices) == 2 else None
    elif isinstance(vertices, (tuple, list)) and len(vertices) == 2:
        pair = tuple(vertices)
    else:
        pair = None
    if pair is None:
        raise ValueError("vertices: expected the mesh at both field times, (2, V, 3)")
    v0, v1 = (np.asarray(v, dtype=np.float64) for v in pair)
    if v0.ndim != 2 or v0.shape[1] != 3 or v0.shape != v1.shape:
        raise ValueError(f"vertices: expected two (V, 3) arrays, got {v0.shape}, {v1.shape}")
    return v0, v1


@dataclass(frozen=True)
class _Scene:
    """The mesh's fixed parts: topology and albedo."""

    faces: np.ndarray
    triangles: np.ndarray
    mode: int  # 0 vertex albedo, 1 texture
    vertex_albedo: np.ndarray  # (V, 3) float64 linear (mode 0)
    uv: np.ndarray  # (V, 2) float64 (mode 1)
    texture: np.ndarray  # (Ht, Wt, 3) float32 linear (mode 1)

    @classmethod
    def build(cls, rig, v0, faces, albedo, uv, texture) -> _Scene:
        triangles, _ = triangulate(faces)
        if len(triangles) and (triangles.min() < 0 or triangles.max() >= len(v0)):
            raise ValueError(f"faces: vertex indices must be in [0, {len(v0) - 1}]")
        n = len(v0)
        empty_uv, empty_tex = np.zeros((0, 2)), np.zeros((1, 1, 3), np.float32)
        if texture is not None or uv is not None:
            if texture is None or uv is None:
                raise ValueError("texture and uv must be given together")
            uv = np.ascontiguousarray(uv, dtype=np.float64)
            tex = np.asarray(texture)
            if uv.shape != (n, 2):
                raise ValueError(f"uv: expected shape ({n}, 2), got {uv.shape}")
            if tex.dtype != np.uint8 or tex.ndim != 3 or tex.shape[2] != 3:
                raise ValueError(f"texture: expected (Ht, Wt, 3) uint8, got {tex.shape}")
            lin = np.ascontiguousarray(srgb_to_linear(tex))
            return cls(faces, triangles, 1, np.zeros((0, 3)), uv, lin)
        if albedo is None:
            col = np.full((n, 3), 0.5)
        else:
            a = np.asarray(albedo)
            if a.shape != (n, 3):
                raise ValueError(f"albedo: expected shape ({n}, 3), got {a.shape}")
            col = srgb_to_linear(a) if a.dtype == np.uint8 else np.clip(a, 0.0, 1.0)
        return cls(faces, triangles, 0, np.ascontiguousarray(col, np.float64), empty_uv, empty_tex)


@dataclass
class _LitField:
    signal: np.ndarray  # (H, W, 3) float32 linear, before the camera
    depth: np.ndarray
    column: np.ndarray
    lit: np.ndarray
    surface: np.ndarray = field(repr=False)

    def truth(self, row_offset: float, time: float) -> FieldTruth:
        depth = np.where(self.surface, self.depth, np.nan).astype(np.float32)
        return FieldTruth(depth, self.column, self.surface, self.lit, row_offset, time)


def _field_camera(intr: PinholeIntrinsics, row_offset: float) -> Camera:
    """Pinhole camera of the field whose row r is frame row 2 r + row_offset."""
    return Camera(intr.fx, intr.fy / 2.0, intr.cx, (intr.cy - row_offset) / 2.0,
                  intr.width, intr.height // 2)  # fmt: skip


def _warp(points: np.ndarray, intr: PinholeIntrinsics) -> np.ndarray:
    """Points moved so that a pinhole projection lands on their distorted pixel."""
    if not intr.has_distortion:
        return points
    z = points[:, 2:3]
    with np.errstate(divide="ignore", invalid="ignore"):
        xd = intr.distort(points[:, :2] / np.where(z > 0, z, np.nan))
    warped = np.concatenate([xd * z, z], axis=1)
    return np.where(np.isfinite(warped), warped, points)


def _projector_depth_map(rig: Rig, vertices_proj: np.ndarray, faces, scale: float) -> np.ndarray:
    """Projector-frame z of the first surface along each (down-scaled) projector pixel."""
    p = rig.projector
    w, h = max(1, round(p.width * scale)), max(1, round(p.height * scale))
    sx, sy = w / p.width, h / p.height
    cam = Camera(p.fx * sx, p.fy * sy, (p.cx + 0.5) * sx - 0.5, (p.cy + 0.5) * sy - 0.5, w, h)
    return rasterize(_warp(vertices_proj, p), faces, cam).depth


def _light_field(
    rig: Rig,
    scene: _Scene,
    vertices: np.ndarray,
    row_offset: float,
    stripe_bits: np.ndarray,
    params: CaptureParams,
    image: np.ndarray = _NO_IMAGE,
) -> _LitField:
    """Steps 1-4 of the module docstring for one field: linear signal before the camera.

    The projector shows the stripes ``stripe_bits`` (count, 3), or ``image`` (H_p, W_p, 3)
    when that is not empty (see :func:`simulate_projection`).
    """
    intr = rig.camera
    cam = _field_camera(intr, row_offset)
    r = rasterize(_warp(vertices, intr), scene.faces, cam)
    v_proj = rig.to_projector(vertices)
    smap = _projector_depth_map(rig, v_proj, scene.faces, params.shadow_map_scale)
    normals = vertex_normals(vertices, scene.triangles)
    p = rig.projector
    proj = np.array([p.fx, p.fy, p.cx, p.cy, p.width, p.height, p.k1, p.k2, p.p1, p.p2, p.k3])
    h, w = cam.height, cam.width
    signal = np.empty((h, w, 3), np.float32)
    column = np.empty((h, w), np.float32)
    lit = np.empty((h, w), np.bool_)
    shade_kernel(
        r.triangle, r.barycentric, scene.triangles, vertices, normals, scene.mode,
        scene.vertex_albedo, scene.uv, scene.texture, np.ascontiguousarray(rig.R.T),
        rig.t.copy(), proj, smap, smap.shape[1] / p.width, smap.shape[0] / p.height,
        params.shadow_bias_mm, np.ascontiguousarray(stripe_bits), float(rig.stripe_width_px),
        image, params.projector_blur_px, params.projector_black, params.ambient,
        np.asarray(params.crosstalk, np.float64), params.exposure,
        params.reference_distance_mm, signal, column, lit,
    )  # fmt: skip
    return _LitField(signal, r.depth, column, lit, r.mask)


def _expose(signal: np.ndarray, params: CaptureParams, rng: np.random.Generator) -> np.ndarray:
    """Step 5: camera blur, shot + read noise, gamma, 8-bit quantisation."""
    img = signal
    if params.camera_blur_px > 0:
        img = gaussian_filter1d(img, params.camera_blur_px, axis=1, mode="nearest")
        if params.camera_blur_px / 2 > 0.25:
            img = gaussian_filter1d(img, params.camera_blur_px / 2, axis=0, mode="nearest")
    out = np.empty(img.shape, np.uint8)
    if math.isinf(params.full_well) and params.read_noise == 0:
        noise = np.zeros((1, 1, 1), np.float32)
    else:
        noise = rng.standard_normal(img.shape, dtype=np.float32)
    read2 = (params.read_noise / params.full_well) ** 2
    lut = _gamma_lut(params.gamma)
    encode_kernel(np.ascontiguousarray(img, np.float32), noise, 1.0 / params.full_well, read2,
                   lut, out)  # fmt: skip
    return out


@lru_cache(maxsize=8)
def _gamma_lut(gamma: float) -> np.ndarray:
    """8-bit code of linear signal ``i / (n - 1)``, ``n = 2**16``: ``round(255 L**gamma)``."""
    lin = np.arange(_LUT_SIZE) / (_LUT_SIZE - 1)
    lut = np.floor(255.0 * lin**gamma + 0.5).astype(np.uint8)
    lut.setflags(write=False)
    return lut


_LUT_SIZE = 1 << 16
