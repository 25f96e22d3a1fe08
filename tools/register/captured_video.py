"""Registration of one captured video (paper Sec. 3.2): from raw fields to fitted meshes.

Per frame the fields are decoded into texture and range points, the range points smoothed
into a surface (RBF), and the 22 feature points tracked in the texture from the first
frame's annotation; the coarse and dense meshes are then fitted (`sequence_fit`,
`frame_fit`), the rigid head pose separated from the local deformation, and the labels
derived.

What feeds the fit, each from its own module:

* feature points: Lucas-Kanade in the texture (`tracking`); a lost point is looked for again
  where the head's rigid motion in 3D puts it (`rigid_prediction`);
* skin between them: tracked in the texture (`skin_tracking`), where the tracker lost or let
  slide the mouth's skin followed by optical flow (`skin_flow`), and lost lower-face skin
  found again against the reference image (`skin_reacquire`);
* the lips: pulled to the edges of the range data's hole at the mouth (`lip_rim`) and drawn
  onto the edges of the mouth's dark opening in the texture (`mouth_opening`);
* the first frame: the subject's neutral fitted by hand (`annotations`) or agreed by its
  videos (`gem3d.tools.build.consensus`), else the neutral shape model (`shape_model`).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from itertools import islice
from typing import Any

import numpy as np

from gem3d.dataset.errors import GemFileError
from gem3d.dataset.reader import GemFile
from gem3d.dataset.schema import current_schema
from gem3d.tools.capture.captures_file import decode_video, session_rig
from gem3d.tools.capture.decode import DecodedFrame
from gem3d.tools.capture.rig import PinholeIntrinsics
from gem3d.tools.face.topology import FaceModel, generic_model

from .annotations import Annotations, first_frame_annotation
from .frame_fit import mesh_laplacian, vertex_normals
from .intensity import video_labels
from .mouth_opening import LipEdges, opening_edges
from .params import OpeningFinder, RegistrationParams, SkinReacquirer, SkinTracker, Surface
from .patch_match import patch_correlation
from .range_surface import fit_range_surface
from .registered import RegisteredVideo
from .rigid_prediction import rigid_predictor
from .sequence_fit import (
    FeatureTracker,
    SequenceFit,
    fit_sequence,
    reference_alone,
)
from .shape_model import ShapeModel
from .skin_flow import FILL, FlowParams, flow_tracks
from .skin_reacquire import ReacquireParams, local_affines, reacquire
from .skin_tracking import SkinTrackingParams, SkinTracks, track_skin
from .stabilized import ImageTracker, StabilizedVideo, Stabilizer
from .tracking import (
    TrackerParams,
    contrast_gain,
    flow_texture,
    frame_texture,
    from_tracking,
    to_tracking,
    track_points,
    tracking_image,
)

REFERENCE_SEARCH = 10  # first frames `register_reference` looks for the reference in


def texture_skin_reacquirer(
    model: FaceModel,
    surfaces: list[Surface | None],
    intrinsics: PinholeIntrinsics,
    textures: list[np.ndarray | None],
    params: ReacquireParams,
) -> SkinReacquirer:
    """The skin re-acquirer of a video with texture images seen by `intrinsics`."""
    tracker = TrackerParams()
    edges = mesh_laplacian(len(model.coarse_vertices), model.coarse_faces)
    rings = [np.setdiff1d(edges[i].indices, [i]) for i in range(edges.shape[0])]
    images: dict[int, np.ndarray] = {}
    gains: dict[int, float] = {}

    def image(t: int, ref: int) -> np.ndarray:  # LK's image of frame t, in the reference's gain
        if ref not in gains:
            gains[ref] = contrast_gain(textures[ref])
        if t not in images:
            images[t] = tracking_image(textures[t], gains[ref], tracker)
        return images[t]

    def again(
        t: int, reference: np.ndarray, ref: int, guess: np.ndarray, candidates: np.ndarray
    ) -> np.ndarray:
        out = np.full(reference.shape, np.nan)
        if not len(candidates) or textures[t] is None:
            return out
        at_ref = to_tracking(intrinsics.project(reference), tracker).astype(np.float64)
        at_guess = to_tracking(intrinsics.project(guess), tracker).astype(np.float64)
        affines = local_affines(at_ref, at_guess, candidates, [rings[v] for v in candidates])
        found = reacquire(
            image(ref, ref), image(t, ref), at_ref[candidates], at_guess[candidates], affines,
            params,
        )  # fmt: skip
        ok = np.isfinite(found).all(axis=1)
        lifted = surfaces[t].point_at(from_tracking(found[ok], tracker).astype(np.float64))
        out[candidates[ok]] = lifted
        return out

    return again


def texture_opening_finder(
    model: FaceModel, intrinsics: PinholeIntrinsics, textures: list[np.ndarray | None]
) -> OpeningFinder:
    """The mouth-opening finder of a video with texture images seen by `intrinsics`."""
    pairs = np.asarray(model.coarse_lip_pairs)

    def find(t: int, vertices: np.ndarray, up: np.ndarray, along: np.ndarray) -> LipEdges | None:
        if textures[t] is None:
            return None
        return opening_edges(textures[t], intrinsics, vertices, pairs, up, along)

    return find


def in_regions(model: FaceModel, names: tuple[str, ...]) -> np.ndarray:
    """(V,) bool: the coarse vertices in any of the regions `names` ("features" names none)."""
    chosen = [v for k in names if k != "features" for v in model.coarse_regions[k]]
    return np.isin(np.arange(len(model.coarse_vertices)), chosen)


def texture_skin_tracker(
    model: FaceModel,
    surfaces: list[Surface | None],
    intrinsics: PinholeIntrinsics,
    textures: list[np.ndarray | None],
    track: ImageTracker,
    flow: ImageTracker | None = None,
    slip_mm: float = np.inf,
    fill: tuple[str, ...] = FILL,
    untracked: np.ndarray | None = None,
    stabilized: tuple[str, ...] = ("lk",),
    by_appearance: bool = False,
    sighted: tuple[str, ...] = (),
    steady_fill: tuple[str, ...] = (),
    flow_textures: list[np.ndarray | None] | None = None,
    steady_textures: list[np.ndarray | None] | None = None,
) -> SkinTracker:
    """The skin tracker of a video's texture images seen by `intrinsics`: `track(images, p)`
    follows pixels (m, 2) of the first of `images` through the rest (len(images), m, 2), NaN
    where lost; where it lost the skin of the `fill` regions (`FlowParams.fill`; "features":
    the feature vertices, whose lost points are then followed as skin), or its track lies
    more than `slip_mm` from the flow's (LK's window slid on stretching skin: 12 mm at a
    laugh's apex where the flow's was within 1), `flow(images, p)` (the same, by dense optical
    flow) takes its place. The `untracked` vertices get no skin tracks. The trackers named
    in `stabilized` ("lk", "flow") run on the images seen from the reference's pose, the
    head's rigid motion undone (`gem3d.tools.register.stabilized`; by default LK only: with
    the flow stabilized as well, the development seeds' worst videos' mouths came out worse).
    The `sighted` regions' skin the surface missed at the reference is tracked too, by both,
    as points where it lands on a frame's surface and lines of sight where not
    (`SkinTracks.sights`); a track is lost where it has neither, and the slip check compares
    points only (an LK line of sight is kept whatever the flow says). The `steady_fill`
    regions' flow runs on the stabilized images too, and is taken where the flow on the
    images themselves still follows the skin (`skin_flow.STEADY`). Both flows run on
    `flow_textures` if given (`tracking.flow_texture`: the bands a motion between the fields
    left at the stripes refilled), the stabilized one on `steady_textures` instead if given,
    warped as LK's: a surprised jaw's chin
    moved in depth, the bands on it shifted sideways, and the flow on the lower lip and the
    chin slid up to 18 mm sideways with them (development quick seed 225's S01_surprise,
    coarse mouth p95 11.6 mm; 6.2 with the flow on the images themselves refilled, 5.5 with
    both, its chin 7.8 -> 6.2 -> 3.7 mm RMS).
    LK keeps the plain texture: it drops a window the bands cross, and on a refilled one it
    kept tracks that drifted on the weakly textured jaw (development paper seed 192's
    S01_anger, coarse RMS 1.38 -> 1.65 mm with LK on the refilled images too).

    The flow's tracks skip the check against their neighbours' motion: a flow field is smooth
    by construction, and where a laugh stretches the lips neighbours rightly differ by more
    than that check allows (it dropped 18 of the 28 flowed mouth tracks at the apex)."""
    n = len(model.coarse_vertices)
    laplacian = mesh_laplacian(n, model.coarse_faces)
    is_feature = np.isin(np.arange(n), model.coarse_features)
    skipped = np.isin(np.arange(n), [] if untracked is None else untracked)
    filled = np.where(is_feature, "features" in fill, in_regions(model, fill)) & ~skipped
    in_sight = in_regions(model, sighted)
    steady_flow = filled & in_regions(model, steady_fill) & (flow is not None)
    both_flows = "flow" not in stabilized and steady_flow.any()
    smooth = SkinTrackingParams(neighbour_px=np.inf)
    if unknown := set(stabilized) - {"lk", "flow"}:
        raise ValueError(f"stabilized: unknown trackers {sorted(unknown)} (lk, flow)")

    def skin(reference: np.ndarray, ref: int, motion: np.ndarray) -> SkinTracks:
        normals = vertex_normals(reference, model.coarse_faces)
        images = textures[ref:]
        flow_images = images if flow_textures is None else flow_textures[ref:]
        plain = steady = partial(_on_images, images)
        flow_plain = flow_steady = partial(_on_images, flow_images)
        stabilizer = None
        if (stabilized or both_flows) and images[0] is not None:  # (none: `track` says so)
            stabilizer = Stabilizer.at_reference(surfaces[ref], intrinsics, images[0].shape[:2])
        if stabilizer is not None:
            video = StabilizedVideo.of(images, stabilizer, motion[ref:])
            steady = flow_steady = video.track
            if flow_textures is not None or steady_textures is not None:
                steady_images = flow_images if steady_textures is None else steady_textures[ref:]
                flow_steady = video.of_others(steady_images, stabilizer).track
        lk_on = steady if "lk" in stabilized else plain
        lk = track_skin(
            partial(lk_on, track), surfaces, intrinsics, reference, normals, ref, laplacian,
            is_feature | skipped, sighted=in_sight,
        )  # fmt: skip
        if flow is None:
            return lk
        tracked, sights = lk
        flow_on = flow_steady if "flow" in stabilized else flow_plain
        flowed, flowed_sights = flowed_skin(flow_on, reference, ref, normals)
        if both_flows and stabilizer is not None:
            points, lines = flowed_skin(flow_steady, reference, ref, normals)
            # only where the flow on the images themselves still follows the skin: off the
            # reference's surface the warp is a guess (a chin opened below it, 35 mm off)
            take = steady_flow & (np.isfinite(flowed) | np.isfinite(flowed_sights)).all(axis=2)
            flowed[take], flowed_sights[take] = points[take], lines[take]
        with np.errstate(invalid="ignore"):
            slid = np.linalg.norm(tracked - flowed, axis=2) > slip_mm
        if by_appearance:
            slid &= ~looks_kept(reference, ref, tracked, flowed, slid)
        lost = ~(np.isfinite(tracked).all(axis=2) | np.isfinite(sights).all(axis=2)) | slid
        tracked[lost], sights[lost] = flowed[lost], flowed_sights[lost]
        return SkinTracks(tracked, sights)

    def flowed_skin(on, reference, ref, normals) -> SkinTracks:
        """The fill's skin followed by the flow on the images `on` gives."""
        return track_skin(
            partial(on, flow), surfaces, intrinsics, reference, normals, ref, laplacian,
            ~filled, smooth, in_sight,
        )  # fmt: skip

    def looks_kept(reference, ref, tracked, flowed, parted) -> np.ndarray:
        """Where the two tracks parted (T, V) bool, those whose LK track looks more like
        the reference's skin than the flow's (`patch_match`)."""
        keep = np.zeros(parted.shape, bool)
        if not parted.any() or textures[ref] is None:
            return keep
        tracker = TrackerParams()
        gain = contrast_gain(textures[ref])
        first = tracking_image(textures[ref], gain, tracker)
        at = to_tracking(intrinsics.project(reference), tracker)
        for t in np.flatnonzero(parted.any(axis=1)):
            if textures[t] is None:
                continue
            image = tracking_image(textures[t], gain, tracker)
            v = np.flatnonzero(parted[t])
            lk, fl = (to_tracking(intrinsics.project(x[t, v]), tracker) for x in (tracked, flowed))
            keep[t, v] = patch_correlation(first, at[v], image, lk) >= patch_correlation(
                first, at[v], image, fl
            )
        return keep

    return skin


def _on_images(
    images: list[np.ndarray | None], track: ImageTracker, pixels: np.ndarray
) -> np.ndarray:
    """`track` run on the images themselves."""
    return track(images, pixels)


def frame_messages(reason: np.ndarray) -> list[str]:
    """One line per flagged frame, for the build's summary."""
    names = current_schema().enums["frame_reason"]
    return [f"frame {t}: {names[c]}" for t, c in enumerate(reason) if c]


def _flowed(params: FlowParams, images: list[np.ndarray | None], pixels: np.ndarray) -> np.ndarray:
    """Pixels (m, 2) of the first image carried by optical flow through the rest."""
    return flow_tracks(images, pixels, params)


def range_surface(frame: DecodedFrame, intrinsics: PinholeIntrinsics) -> Surface | None:
    """A decoded frame's range points smoothed into a surface (None: no geometry)."""
    if not frame.ok:
        return None
    try:
        return fit_range_surface(frame.points, frame.pixels, intrinsics, boundary=frame.boundary)
    except ValueError:
        return None


def _starting_points(
    f: GemFile,
    video_id: str,
    params: RegistrationParams | None,
    annotations: Annotations | None,
    model: FaceModel,
) -> tuple[np.ndarray, tuple[np.ndarray | None, str], ShapeModel | None]:
    """What a video's fit starts from: its first frame's feature points (L, 2), the subject's
    neutral with its `neutral_source`, and the neutral shape model (None: the default)."""
    annotations = annotations or Annotations()
    annotation = annotations.feature_points.get(video_id)
    if annotation is None:
        annotation = first_frame_annotation(f, video_id, model)
    neutral = annotations.neutral_of(str(f.video(video_id).attrs.get("subject", "")))
    shape = annotations.shape_model((params or RegistrationParams()).shape_modes)
    return annotation, neutral, shape


def register_reference(
    f: GemFile,
    video_id: str,
    params: RegistrationParams | None = None,
    annotations: Annotations | None = None,
) -> np.ndarray | None:
    """The coarse fit (V, 3), camera frame, of a captured video's reference frame alone, as
    `register_video` fits it (the same inputs give the same mesh); None when the video has
    no usable first frame or no reference among its first `REFERENCE_SEARCH` frames. Only
    those frames are decoded: a subject's videos agree on its neutral from these fits
    (`consensus`) before any is registered."""
    model = generic_model()
    video = f.video(video_id)
    intrinsics = session_rig(f, video.attrs.get("session", "")).camera_field(0)
    annotation, (neutral, _), shape = _starting_points(f, video_id, params, annotations, model)
    textures: list[np.ndarray | None] = []
    surfaces: list[Surface | None] = []
    for x in islice(decode_video(f, video_id), REFERENCE_SEARCH):
        textures.append(frame_texture(x))
        surfaces.append(range_surface(x, intrinsics))
        if textures[0] is None:
            return None
        if surfaces[-1] is None:
            continue
        tracked = track_points(textures, annotation, predict=rigid_predictor(surfaces, intrinsics))
        lifted = surfaces[-1].point_at(tracked[0][-1])
        mesh = reference_alone(model, params, surfaces[-1], lifted, neutral, shape)
        if mesh is not None:
            return mesh
    return None


def register_video(
    f: GemFile,
    video_id: str,
    params: RegistrationParams | None = None,
    progress: Callable[[int], None] | None = None,
    annotations: Annotations | None = None,
    track_features: FeatureTracker | None = None,
) -> RegisteredVideo:
    """Register one video of an open captures file; raises GemFileError if it is unusable.
    `progress` is called with the number of frames just fitted; `annotations` may give the
    first frame's feature points (instead of the captures' annotation group), the subject's
    neutral mesh fitted by hand, and a population to learn the neutral shape model from;
    `track_features` replaces the feature tracker (default: Lucas-Kanade through the texture
    images, predicted from the range surfaces), e.g. to measure how much of the fit's error
    is the tracker's."""
    params = params or RegistrationParams()
    model = generic_model()
    video = f.video(video_id)
    intrinsics = session_rig(f, video.attrs.get("session", "")).camera_field(0)
    annotation, (neutral, neutral_source), shape = _starting_points(
        f, video_id, params, annotations, model
    )
    frames = list(decode_video(f, video_id))
    textures = [frame_texture(x) for x in frames]
    if textures[0] is None:
        raise GemFileError(f.path, "unusable video: no valid first frame", f"/videos/{video_id}")
    surfaces = [range_surface(x, intrinsics) for x in frames]
    if track_features is None:
        predict = rigid_predictor(surfaces, intrinsics)
        tracked = track_points(textures, annotation, predict=predict)[0]
    else:
        tracked = track_features(textures, annotation)
    lifted = np.stack(
        [
            s.point_at(p) if s is not None else np.full((len(p), 3), np.nan)
            for s, p in zip(surfaces, tracked, strict=True)
        ]
    )
    reason = np.array([x.reason_code for x in frames], np.uint8)
    flow = None if params.flow is None else partial(_flowed, params.flow)
    rims = None if params.inner_lip_skin else np.ravel(model.coarse_lip_pairs)  # inner rims
    skin = texture_skin_tracker(
        model, surfaces, intrinsics, textures, lambda images, p: track_points(images, p)[0],
        flow, params.lk_slip_mm, params.flow.fill if params.flow else (), rims,
        params.stabilized, params.slip_by_appearance, params.sight_regions,
        params.flow.steady if params.flow else (),
        [flow_texture(x, wide=True) for x in frames], [flow_texture(x) for x in frames],
    )  # fmt: skip
    again = texture_skin_reacquirer(model, surfaces, intrinsics, textures, params.reacquire)
    opening = texture_opening_finder(model, intrinsics, textures)
    try:
        seq = fit_sequence(
            model, surfaces, lifted, reason, params, progress, skin, neutral, shape, again,
            opening,
        )  # fmt: skip
    except ValueError as exc:
        raise GemFileError(f.path, str(exc), f"/videos/{video_id}") from None
    truth = None
    if "ground_truth" in video:  # copied along for evaluation, never read by any step above
        truth = {k: video[f"ground_truth/{k}"][()] for k in video["ground_truth"]}
    return registered_from_fit(
        video_id,
        video.attrs,
        seq,
        video_labels(video, seq.local, seq.reference),
        neutral_source=neutral_source,
        ground_truth=truth,
        messages=frame_messages(seq.reason),
        texture=np.stack([x.texture for x in frames]),
        range_points=[x.points for x in frames],
        range_pixels=[x.pixels for x in frames],
        feature_points=tracked.astype(np.float32),
    )


def registered_from_fit(
    video_id: str,
    attrs: dict,
    seq: SequenceFit,
    labels: tuple[np.ndarray, int, str],
    *,
    neutral_source: str = "first_frame",
    ground_truth: dict[str, np.ndarray] | None,
    messages: list[str],
    **frames: Any,
) -> RegisteredVideo:
    """A registered video from its fit and labels (intensity, apex, source); `frames` holds
    what the input gives per frame (texture, range points and pixels, tracked points);
    `neutral_source` says whether the fit started from an annotated neutral mesh."""
    intensity, apex, source = labels
    return RegisteredVideo(
        video_id=video_id,
        attrs=attrs,
        coarse=seq.coarse.astype(np.float32),
        dense=seq.dense.astype(np.float32),
        rotation=seq.rotation.astype(np.float32),
        translation=seq.translation.astype(np.float32),
        intensity=intensity,
        intensity_source=source,
        apex_frame=apex,
        neutral_source=neutral_source,
        valid=seq.reason == 0,
        reason=seq.reason,
        ground_truth=ground_truth,
        messages=messages,
        **frames,
    )
