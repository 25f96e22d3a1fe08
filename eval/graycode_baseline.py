"""Baseline: a Gray-code capture decoded by OpenCV, against our two-frame (6,2)-BCSL.

On one simulated static scene (the generic model's mean face at 700 mm, or a test
surface of :mod:`gem3d.tools.synth.surfaces`), with the same rig, the same capture physics
(:func:`gem3d.tools.capture.field_sim.simulate_projection`) and the same ground truth:

- **Gray code**: OpenCV's ``structured_light.GrayCodePattern`` for the projector's
  resolution (1024 x 768: 10 column and 10 row bit planes, each with its inverse, 40
  pattern images) plus its all-black and all-white images for the shadow mask: 42
  camera images.  The scene is static and each image is held for one NTSC frame (both
  fields), so a capture takes 42 frames (1.4 s at 30 Hz); even one image per field
  would take 21.  OpenCV's ``decode`` builds a *two-camera* disparity map (it indexes
  the second camera's pixels), so with our single camera every pixel is decoded by
  OpenCV's ``getProjPixel`` where the shadow mask holds (white minus black above the
  black threshold, as ``decode`` computes it); its projector column is triangulated
  with :func:`gem3d.tools.capture.triangulate.triangulate` (the row code is decoded too, as
  ``getProjPixel`` requires, but unused: the rig is calibrated for columns).
- **BCSL**: two frames of :func:`~gem3d.tools.capture.field_sim.simulate_fields` (pattern 0
  and pattern 1, each with its complement) decoded by
  :class:`~gem3d.tools.capture.decode.Decoder`; the second frame gives the points, scored by
  :func:`gem3d.eval.capture_scores.score_frame` against the reference truth.

Depth error, for both: decoded z minus the true surface's z on the same camera ray
(:func:`gem3d.eval.capture_scores._true_depth` of the simulator's truth), mm; RMS and
95th percentile of ``|error|`` over the correct points (BCSL: right boundary index
within 3 px; Gray code: decoded column within ``COLUMN_TOLERANCE_PX`` of the true one)
and over all decoded points.  Gray code gives a point at every lit pixel it decodes
(both fields: 640 x 480), BCSL only on stripe boundaries (reference field, 640 x 240):
the point counts are reported.

Usage::

    from gem3d.eval import graycode_baseline
    print(graycode_baseline.format_report(graycode_baseline.run()))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gem3d.tools.capture.decode import Decoder, DecoderParams
from gem3d.tools.capture.field_sim import (
    CaptureParams,
    FieldTruth,
    simulate_fields,
    simulate_projection,
)
from gem3d.tools.capture.rig import Rig, default_rig
from gem3d.tools.capture.triangulate import triangulate
from gem3d.tools.face.scene import world_to_camera
from gem3d.tools.face.topology import generic_model
from gem3d.tools.synth import surfaces

from .capture_scores import _true_depth, score_frame, summarize, visible_boundaries

#: OpenCV's defaults (from 3D Underworld): white - black > 40 is lit (shadow mask);
#: ``|pattern - inverse| >= 5`` for every bit, else the pixel is not decoded.
BLACK_THRESHOLD = 40
WHITE_THRESHOLD = 5
#: A decoded column this close to the true one is correct (the last bit is uncertain
#: at its transitions; Gray code makes any single-bit error a +-1 column error).
COLUMN_TOLERANCE_PX = 1.5
FIELDS_PER_FRAME = 2
BCSL_FRAMES = 2
FPS = 30.0
#: Linear albedo of the scenes (a light skin tone).
SKIN = (0.75, 0.55, 0.45)
SCENES = ("face", "plane", "bumpy", "cluttered")


@dataclass(frozen=True)
class Scene:
    """A static mesh in the camera frame with its albedo.

    Attributes
    ----------
    name : str
    vertices : ndarray of shape (V, 3), float64
        Camera frame, mm.
    faces : ndarray of shape (F, 4), int32
    albedo : ndarray of shape (V, 3), float64
        Linear, in [0, 1].
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    albedo: np.ndarray


def make_scene(name: str = "face") -> Scene:
    """The static scene ``name``, one of :data:`SCENES`.

    ``face``: the generic model's dense mean face at the working distance
    (:func:`gem3d.tools.face.scene.world_to_camera`); ``plane``: a fronto-parallel
    100 x 80 mm rectangle at 700 mm; ``bumpy``: :func:`gem3d.tools.synth.surfaces.bumpy_sheet`;
    ``cluttered``: :func:`gem3d.tools.synth.surfaces.cluttered_scene`.  All of albedo
    :data:`SKIN`.
    """
    if name == "face":
        model = generic_model()
        vertices = world_to_camera(model.dense_vertices.astype(np.float64))
        faces = np.asarray(model.dense_faces)
    else:
        shapes = {
            "plane": lambda: surfaces.plane(100.0, 80.0, center=(0.0, 0.0, 700.0), n=21),
            "bumpy": surfaces.bumpy_sheet,
            "cluttered": surfaces.cluttered_scene,
        }
        if name not in shapes:
            raise ValueError(f"unknown scene {name!r}; expected one of {', '.join(SCENES)}")
        shape = shapes[name]()
        vertices, faces = shape.vertices, shape.faces
    albedo = np.tile(np.asarray(SKIN), (len(vertices), 1))
    return Scene(name, np.asarray(vertices, np.float64), faces, albedo)


# --------------------------------------------------------------------------- Gray code


def graycode_pattern(rig: Rig):
    """OpenCV's Gray-code pattern object for the rig's projector, default thresholds.

    Returns
    -------
    cv2.structured_light.GrayCodePattern
    """
    import cv2

    pattern = cv2.structured_light.GrayCodePattern.create(rig.projector.width, rig.projector.height)
    # the setters' names in OpenCV <= 5.1; later opencv_contrib calls them dark/light
    black = getattr(pattern, "setBlackThreshold", None) or pattern.setDarkThreshold
    white = getattr(pattern, "setWhiteThreshold", None) or pattern.setLightThreshold
    black(BLACK_THRESHOLD)
    white(WHITE_THRESHOLD)
    return pattern


def graycode_images(pattern) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """The projector images of a Gray-code capture.

    Parameters
    ----------
    pattern : cv2.structured_light.GrayCodePattern

    Returns
    -------
    patterns : list of ndarray of shape (H_p, W_p), uint8
        ``pattern.getNumberOfPatternImages()`` images: each bit plane then its inverse,
        column planes first.
    black, white : ndarray of shape (H_p, W_p), uint8
        The shadow-mask images.
    """
    ok, images = pattern.generate()
    if not ok:
        raise RuntimeError("OpenCV GrayCodePattern.generate() failed")
    black, white = pattern.getImagesForShadowMasks(None, None)
    return [np.asarray(im) for im in images], np.asarray(black), np.asarray(white)


def capture_graycode(
    rig: Rig, scene: Scene, params: CaptureParams, rng: np.random.Generator
) -> tuple[list[np.ndarray], tuple[FieldTruth, FieldTruth]]:
    """Camera frames of the scene under every Gray-code image, as OpenCV reads them.

    Returns
    -------
    frames : list of ndarray of shape (H, W), uint8
        Grey camera frames (Rec.601 luma of the RGB frame): the pattern images in
        OpenCV's order, then black, then white.
    truth : tuple of 2 FieldTruth
        Of the frame's fields 0 and 1 (the scene is static).
    """
    import cv2

    patterns, black, white = graycode_images(graycode_pattern(rig))
    frames, truth = [], None
    for image in [*patterns, black, white]:
        rgb, truth = simulate_projection(rig, scene.vertices, scene.faces, image, scene.albedo,
                                         params=params, seed=rng, return_truth=True)  # fmt: skip
        frames.append(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    return frames, truth


def decode_graycode(rig: Rig, frames: list[np.ndarray]) -> np.ndarray:
    """Projector column of every camera pixel, by OpenCV.

    Parameters
    ----------
    rig : Rig
    frames : list of ndarray of shape (H, W), uint8
        As :func:`capture_graycode` returns: the patterns, black, white.

    Returns
    -------
    ndarray of shape (H, W), float64
        Decoded projector x (integer values: the column's centre); NaN where the shadow
        mask fails or ``getProjPixel`` reports an error.
    """
    pattern = graycode_pattern(rig)
    *images, black, white = frames
    mask = white.astype(np.int32) - black.astype(np.int32) > BLACK_THRESHOLD
    columns = np.full(black.shape, np.nan)
    for y, x in zip(*np.nonzero(mask), strict=True):
        error, pixel = pattern.getProjPixel(images, int(x), int(y))
        if not error:
            columns[y, x] = pixel[0]
    return columns


def score_graycode(
    rig: Rig, columns: np.ndarray, truth: tuple[FieldTruth, FieldTruth]
) -> dict[str, float | int]:
    """Triangulate decoded columns and score them against the fields' truth.

    Parameters
    ----------
    rig : Rig
    columns : ndarray of shape (H, W)
        :func:`decode_graycode`'s output (frame pixels).
    truth : tuple of 2 FieldTruth
        Fields 0 and 1: frame row ``2 r + p`` is row ``r`` of field ``p``.

    Returns
    -------
    dict
        ``points`` (decoded points in the depth range), ``lit_pixels`` (lit by the
        projector, both fields), ``decoded_share`` (lit pixels decoded), ``wrong_share``
        (points not correct: column off by more than ``COLUMN_TOLERANCE_PX``, or at a
        pixel the truth has unlit, over the points), ``unlit_share`` (the latter alone:
        the blurred rim of an object or a shadow), ``depth_rms_mm``, ``depth_p95_mm``,
        ``depth_bias_mm`` (correct points), ``depth_rms_all_mm``, ``depth_p95_all_mm``
        (all points with a true surface on their ray).
    """
    y, x = np.nonzero(np.isfinite(columns))
    col = columns[y, x]
    points = triangulate(rig, np.stack([x, y], axis=1).astype(np.float64), col)
    z_lo, z_hi = DecoderParams().depth_range_mm
    with np.errstate(invalid="ignore"):
        keep = (points[:, 2] >= z_lo) & (points[:, 2] <= z_hi)
    y, x, col, z = y[keep], x[keep], col[keep], points[keep, 2]
    true_z, true_col = np.full(len(z), np.nan), np.full(len(z), np.nan)
    for parity, t in enumerate(truth):
        sel = y % FIELDS_PER_FRAME == parity
        row = y[sel] // FIELDS_PER_FRAME
        true_z[sel] = _true_depth(t, row, x[sel].astype(np.float64))
        true_col[sel] = t.column[row, x[sel]]
    err = z - true_z
    with np.errstate(invalid="ignore"):
        correct = np.abs(col - true_col) <= COLUMN_TOLERANCE_PX
    lit = _frame_of(truth[0].lit, truth[1].lit)
    lit_decoded = lit[y, x]
    n_lit = int(np.count_nonzero(lit))
    good = correct & np.isfinite(err)
    return {
        "points": len(z),
        "lit_pixels": n_lit,
        "decoded_share": int(np.count_nonzero(lit_decoded)) / n_lit if n_lit else float("nan"),
        "wrong_share": float(np.mean(~correct)) if len(z) else float("nan"),
        "unlit_share": float(np.mean(~lit_decoded)) if len(z) else float("nan"),
        **_depth_stats(err[good], err[np.isfinite(err)]),
    }


def _depth_stats(err: np.ndarray, err_all: np.ndarray) -> dict[str, float]:
    """RMS, p95 of |error| and bias of correct points; RMS and p95 of all points, mm."""

    def rms(e: np.ndarray) -> float:
        return float(np.sqrt(np.mean(e**2))) if len(e) else float("nan")

    def p95(e: np.ndarray) -> float:
        return float(np.percentile(np.abs(e), 95)) if len(e) else float("nan")

    return {
        "depth_rms_mm": rms(err),
        "depth_p95_mm": p95(err),
        "depth_bias_mm": float(np.mean(err)) if len(err) else float("nan"),
        "depth_rms_all_mm": rms(err_all),
        "depth_p95_all_mm": p95(err_all),
    }


def column_bits_share(
    frames: list[np.ndarray], n_column_bits: int, truth: tuple[FieldTruth, FieldTruth]
) -> float:
    """Share of lit pixels that would decode if only the column bits had to pass.

    ``getProjPixel`` refuses a pixel if *any* bit plane, row planes included, has
    ``|pattern - inverse| < WHITE_THRESHOLD``; a single calibrated camera needs only the
    columns.  A diagnostic of what the row planes cost (numpy, not OpenCV).

    Parameters
    ----------
    frames : list of ndarray of shape (H, W), uint8
        As :func:`capture_graycode` returns (column planes first).
    n_column_bits : int
    truth : tuple of 2 FieldTruth

    Returns
    -------
    float
    """
    *images, black, white = frames
    planes = np.stack(images[: 2 * n_column_bits]).astype(np.int32)
    strong = np.all(np.abs(planes[0::2] - planes[1::2]) >= WHITE_THRESHOLD, axis=0)
    ok = strong & (white.astype(np.int32) - black.astype(np.int32) > BLACK_THRESHOLD)
    lit = _frame_of(truth[0].lit, truth[1].lit)
    return float(np.count_nonzero(ok & lit) / max(1, np.count_nonzero(lit)))


def _frame_of(field0: np.ndarray, field1: np.ndarray) -> np.ndarray:
    """Interlace two (H / 2, W) field arrays into the (H, W) frame."""
    frame = np.empty((2 * len(field0),) + field0.shape[1:], field0.dtype)
    frame[0::2], frame[1::2] = field0, field1
    return frame


def graycode_frames(n_images: int) -> dict[str, int | float]:
    """Frames a Gray-code capture of ``n_images`` camera images needs.

    Returns
    -------
    dict
        ``camera_images``; ``frames`` (each image held for one NTSC frame, both fields:
        what is simulated); ``frames_one_image_per_field`` (the bound if the projector
        changed every field); ``seconds`` (``frames`` at 30 Hz).
    """
    return {
        "camera_images": n_images,
        "frames": n_images,
        "frames_one_image_per_field": -(-n_images // FIELDS_PER_FRAME),
        "seconds": n_images / FPS,
    }


def run_graycode(rig: Rig, scene: Scene, params: CaptureParams, seed: int) -> dict:
    """Capture, decode (OpenCV) and score the Gray-code baseline on ``scene``."""
    pattern = graycode_pattern(rig)
    n_patterns = int(pattern.getNumberOfPatternImages())
    frames, truth = capture_graycode(rig, scene, params, np.random.default_rng(seed))
    n_bits_x = int(np.ceil(np.log2(rig.projector.width)))
    return {
        **graycode_frames(len(frames)),
        "pattern_images": n_patterns,
        "shadow_mask_images": len(frames) - n_patterns,
        "column_only_images": 2 * n_bits_x + 2,
        "decoded_share_column_bits_only": column_bits_share(frames, n_bits_x, truth),
        **score_graycode(rig, decode_graycode(rig, frames), truth),
    }


# --------------------------------------------------------------------------- BCSL


def run_bcsl(rig: Rig, scene: Scene, params: CaptureParams, seed: int) -> dict:
    """Two BCSL frames of the static ``scene``, decoded and scored (second frame).

    Returns
    -------
    dict
        ``frames``, ``camera_images`` (fields), ``seconds``, ``status`` (of the second
        frame), ``points``, ``lit_pixels`` (of the reference field), ``visible``
        (interior visible boundaries), ``correct_share``, ``wrong_share``,
        ``spurious_share`` and the depth figures of
        :func:`gem3d.eval.capture_scores.summarize`, plus ``depth_p95_all_mm``.
    """
    rng = np.random.default_rng(seed)
    still = (scene.vertices, scene.vertices)
    video = [
        simulate_fields(
            rig,
            still,
            scene.faces,
            scene.albedo,
            frame_index=k,
            params=params,
            seed=rng,
            return_truth=True,
        )  # fmt: skip
        for k in range(BCSL_FRAMES)
    ]
    decoder = Decoder(rig)
    decoded = [decoder.decode(fields) for fields, _ in video]
    out, reference = decoded[-1], video[-1][1].reference
    score = score_frame(rig, reference, out.pixels, out.points, out.boundary,
                        visible=visible_boundaries(rig, reference))  # fmt: skip
    s = summarize([score])
    keys = ("visible", "correct_share", "wrong_share", "spurious_share", "depth_rms_mm",
            "depth_p95_mm", "depth_bias_mm", "depth_rms_all_mm")  # fmt: skip
    return {
        "frames": BCSL_FRAMES,
        "camera_images": BCSL_FRAMES * FIELDS_PER_FRAME,
        "seconds": BCSL_FRAMES / FPS,
        "status": out.status,
        "points": len(out.points),
        "lit_pixels": int(np.count_nonzero(reference.lit)),
        **{k: s[k] for k in keys},
        "depth_p95_all_mm": _depth_stats(score.depth_error, score.depth_error_all)[
            "depth_p95_all_mm"
        ],
    }


# --------------------------------------------------------------------------- report


def run(seed: int = 0, scene: str = "face") -> dict:
    """Gray code (OpenCV) and BCSL on the same static scene.

    Parameters
    ----------
    seed : int
        Noise of both captures.
    scene : str
        One of :data:`SCENES`.

    Returns
    -------
    dict
        ``scene``, ``seed``, ``opencv`` (version), ``graycode`` (see
        :func:`run_graycode`, :func:`score_graycode`) and ``bcsl`` (see
        :func:`run_bcsl`).
    """
    import cv2

    rig, params = default_rig(), CaptureParams()
    shape = make_scene(scene)
    return {
        "scene": scene,
        "seed": seed,
        "opencv": cv2.__version__,
        "graycode": run_graycode(rig, shape, params, seed),
        "bcsl": run_bcsl(rig, shape, params, seed),
    }


_ROWS = (
    ("frames", "frames (NTSC, 30 Hz)", "{:d}"),
    ("camera_images", "camera images", "{:d}"),
    ("seconds", "capture time, s", "{:.3f}"),
    ("points", "points per reconstruction", "{:d}"),
    ("lit_pixels", "lit pixels (resolution of the points)", "{:d}"),
    ("decoded_share", "lit pixels decoded", "{:.1%}"),
    ("decoded_share_column_bits_only", "  if only column bits had to pass", "{:.1%}"),
    ("correct_share", "visible boundaries decoded correctly", "{:.1%}"),
    ("wrong_share", "wrong points", "{:.2%}"),
    ("unlit_share", "  of which at unlit pixels", "{:.2%}"),
    ("spurious_share", "  of which near no true boundary", "{:.2%}"),
    ("depth_rms_mm", "depth RMS, correct points, mm", "{:.3f}"),
    ("depth_p95_mm", "depth p95, correct points, mm", "{:.3f}"),
    ("depth_bias_mm", "depth bias, mm", "{:+.3f}"),
    ("depth_rms_all_mm", "depth RMS, all points, mm", "{:.3f}"),
    ("depth_p95_all_mm", "depth p95, all points, mm", "{:.3f}"),
)


def format_report(result: dict) -> str:
    """A side-by-side text table of :func:`run`'s result."""
    g, b = result["graycode"], result["bcsl"]

    def cell(d: dict, key: str, fmt: str) -> str:
        return fmt.format(d[key]) if key in d else "-"

    lines = [
        f"Gray code (OpenCV {result['opencv']}) vs (6,2)-BCSL, static scene "
        f"{result['scene']!r}, seed {result['seed']}",
        f"{'':40s} {'Gray code':>12s} {'BCSL':>12s}",
    ]
    lines += [f"{label:40s} {cell(g, k, f):>12s} {cell(b, k, f):>12s}" for k, label, f in _ROWS]
    lines += [
        f"Gray code: {g['pattern_images']} pattern images + {g['shadow_mask_images']} "
        f"shadow-mask images, each held one frame (static scene); "
        f"{g['frames_one_image_per_field']} frames at one image per field; "
        f"{g['column_only_images']} images if only columns were coded.",
        "Gray code: a point at every decoded lit pixel of the 640x480 frame; BCSL: points on "
        "stripe boundaries of the 640x240 reference field, and a moving face is fine.",
        "wrong points: Gray code, column off by more than "
        f"{COLUMN_TOLERANCE_PX} px or pixel unlit in the truth (over its points); BCSL, "
        "not on a true boundary of its index (over the visible boundaries).",
    ]
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    print(format_report(run()))
