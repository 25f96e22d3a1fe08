"""Registration of one scanned video (a folder of per-frame scans of another scanner).

What is fitted depends on what the scanner gave (`gem3d.tools.capture.scans` tells the layouts
apart):

- ``textured`` (images and a camera): the 22 feature points are tracked through the images
  from the first frame's annotation (`track_points`), lifted onto the scan along the camera's
  rays, and the generic model is fitted to every frame with `fit_sequence`; the scan is
  queried along camera rays (`RaySurface`: the scan mesh rasterised into the camera, so
  square-pixel cameras and any mesh work alike).
- ``landmarks`` (3D feature points per frame, no images): the landmarks are the feature
  targets and the scan is queried by closest point (`ClosestPointSurface`: KD-tree and
  point-to-plane, no match beyond a distance or on the scan's border, so holes stay holes).
  The scans' vertices are the video's range points, in the scanner's frame and without
  pixels (there is no camera).
- ``registered`` (meshes already in the generic model's topology): the meshes are the fit
  (dense from coarse by the model's upsampling, coarse from dense by the shared vertices);
  only the head pose (`head_pose`) and the labels (`intensity.video_labels`) are computed.

A subject's neutral given to the registration (`Annotations.neutral_of`: by hand, from its
Neutral scans folder or agreed by its videos) is where the fit starts (registered scans are
not fitted). With one from the Neutral folder, the derived intensity is measured against the
folder's neutral as the subject's fits see it (`Annotations.neutral_scans`), not against the
video's first frame, which need not be neutral.

A landmarks-layout frame whose landmarks are not a face's feature points in the model's order
(their similarity residual to the generic model's, or a scale that jumps from the neighbour
frames': `plausibility`) is flagged ``implausible_landmarks`` and bridged from its neighbours;
when no frame is plausible, all are fitted as they are, flagged. Scans and landmarks are read
in mm (`ScanOptions.units` converts; a scan that looks like metres or centimetres is refused,
`gem3d.tools.capture.scan_units`), landmarks of any standard convention
(`gem3d.tools.capture.landmark_sets`).

A frame whose file does not parse is flagged ``scan_unreadable``, as is a textured frame
whose image is not of the camera's size (it cannot be tracked in; the rest of the video is);
a gap in the numbering, or a frame without its image (textured) or landmark file (landmarks),
is ``missing_frame``. All are bridged from their neighbours, and the tracker carries the
points over a frame without an image. A video without a usable first frame raises an error
saying "no valid first frame" (the build skips it).

Textured and landmarks fits weigh the scan's dense surface more than a capture's stripes
(`scan_fit`), and keep their residuals against their own scans and landmarks, per frame
(`scan_residuals.frame_residuals`): fit quality without ground truth.

The simulator's ``ground_truth.npz`` is read only at the very end, to be copied along for
scoring (its pose expressed in the database's frame, like the scans); no step above reads it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import islice
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from gem3d.dataset.errors import GemFileError
from gem3d.tools.capture.rig import PinholeIntrinsics
from gem3d.tools.capture.scans import (
    ScanCamera,
    ScanFolder,
    ScanFrame,
    ScanVideo,
    read_annotation,
    read_camera,
    read_truth,
)
from gem3d.tools.face.render import Camera, rasterize, vertex_normals
from gem3d.tools.face.topology import FaceModel, generic_model

from .annotations import Annotations
from .captured_video import frame_messages, registered_from_fit
from .intensity import video_labels
from .params import RegistrationParams
from .plausibility import implausible_frames
from .registered import RegisteredVideo
from .rigid_prediction import rigid_predictor
from .scan_fit import scan_params
from .scan_residuals import ScanSurface, frame_residuals, scan_border
from .scan_residuals import border_vertices as border_vertices  # re-exported
from .sequence_fit import REASON, SequenceFit, bridge, fit_sequence, head_pose, reference_alone
from .shape_model import ShapeModel
from .tracking import Predictor, TrackerParams, track_points

Progress = Callable[[int], None]
MAX_JUMP_MM = 10.0  # RaySurface: a depth step larger than this inside a pixel is an edge
MAX_DISTANCE_MM = 10.0  # ClosestPointSurface: farther than this from the scan is no match
#: The tracker's field-pixel convention puts texture row r at y = r + 0.25; a scanner's
#: images have square pixels with row r at y = r.
TRACKER = TrackerParams(upsample=False)
ROW_OFFSET = 0.25


class RaySurface:
    """A scan queried along a camera's rays: its mesh rasterised into the camera's depth.

    Parameters
    ----------
    vertices : (n, 3) camera-frame vertices, mm
    triangles : (m, 3) int
    intrinsics : the camera (distortion allowed: rays are undistorted first)
    """

    along_rays = True  # its points are matched along camera rays

    def __init__(
        self, vertices: np.ndarray, triangles: np.ndarray, intrinsics: PinholeIntrinsics
    ) -> None:
        k = intrinsics
        self.intrinsics = k
        self.camera = Camera(fx=k.fx, fy=k.fy, cx=k.cx, cy=k.cy, width=k.width, height=k.height)
        r = rasterize(vertices, triangles, self.camera)
        self.depth = np.where(r.mask, r.depth.astype(np.float64), np.nan)

    def depth_on_rays(self, uv: np.ndarray) -> np.ndarray:
        """Depth (m,) on rays (m, 2) ``(X/Z, Y/Z)``: bilinear between the four nearest pixel
        centres, NaN off the scan, at its holes and across depth jumps."""
        uv = np.asarray(uv, np.float64).reshape(-1, 2)
        x = uv[:, 0] * self.camera.fx + self.camera.cx
        y = uv[:, 1] * self.camera.fy + self.camera.cy
        h, w = self.depth.shape
        ok = np.isfinite(x) & np.isfinite(y) & (x >= 0) & (y >= 0) & (x < w - 1) & (y < h - 1)
        z = np.full(len(uv), np.nan)
        j, i = np.floor(x[ok]).astype(np.int64), np.floor(y[ok]).astype(np.int64)
        a, b = x[ok] - j, y[ok] - i
        d = self.depth
        corners = np.stack([d[i, j], d[i, j + 1], d[i + 1, j], d[i + 1, j + 1]], axis=1)
        weights = np.stack([(1 - a) * (1 - b), a * (1 - b), (1 - a) * b, a * b], axis=1)
        with np.errstate(invalid="ignore"):
            smooth = np.ptp(corners, axis=1) <= MAX_JUMP_MM
        z[np.flatnonzero(ok)[smooth]] = (corners * weights).sum(axis=1)[smooth]
        return z

    def point_at(self, pixels: np.ndarray) -> np.ndarray:
        """Scan points (m, 3) seen through image pixels (m, 2); NaN rows where none."""
        uv = self.intrinsics.undistort_points(np.asarray(pixels, np.float64).reshape(-1, 2))
        z = self.depth_on_rays(uv)
        return np.column_stack([uv * z[:, None], z])

    def project_onto(self, points: np.ndarray) -> np.ndarray:
        """The scan point on each point's camera ray (m, 3); NaN rows where none."""
        p = np.asarray(points, np.float64).reshape(-1, 3)
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = p[:, :2] / np.where(p[:, 2:] > 0, p[:, 2:], np.nan)
        z = self.depth_on_rays(uv)
        return np.column_stack([uv * z[:, None], z])


class CameraScan:
    """A textured scan: image points are lifted onto it along the camera's rays (`RaySurface`),
    mesh vertices are matched to it by closest point (`ClosestPointSurface`), since drawing a
    vertex along its ray slides it sideways on slanted skin (nose flanks, cheeks).

    Parameters
    ----------
    vertices : (n, 3) camera-frame vertices, mm
    triangles : (m, 3) int
    intrinsics : the camera of the images
    """

    along_rays = False  # vertices are matched by closest point

    def __init__(
        self, vertices: np.ndarray, triangles: np.ndarray, intrinsics: PinholeIntrinsics
    ) -> None:
        self.rays = RaySurface(vertices, triangles, intrinsics)
        self.closest = ClosestPointSurface(vertices, triangles)

    def point_at(self, pixels: np.ndarray) -> np.ndarray:
        return self.rays.point_at(pixels)

    def project_onto(self, points: np.ndarray) -> np.ndarray:
        return self.closest.project_onto(points)


class ClosestPointSurface:
    """A scan queried by closest point: the nearest scan vertex's tangent plane (point to
    plane), no match farther than `max_distance` mm or at a vertex on the scan's border (a
    point over a hole would otherwise be pulled to the hole's edge).

    Parameters
    ----------
    vertices : (n, 3), mm
    triangles : (m, 3) int
    """

    along_rays = False

    def __init__(
        self, vertices: np.ndarray, triangles: np.ndarray, max_distance: float = MAX_DISTANCE_MM
    ) -> None:
        self.vertices = np.asarray(vertices, np.float64)
        tris = np.asarray(triangles, np.int32)
        normals = vertex_normals(self.vertices, tris)
        self.normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        self.border = scan_border(len(self.vertices), tris)
        self.max_distance = max_distance
        self.tree = cKDTree(self.vertices)

    def project_onto(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, np.float64).reshape(-1, 3)
        out = np.full(p.shape, np.nan)
        finite = np.isfinite(p).all(axis=1)
        d, idx = self.tree.query(p[finite], distance_upper_bound=self.max_distance)
        rows = np.flatnonzero(finite)
        found = np.isfinite(d)
        rows, idx = rows[found], idx[found]
        keep = ~self.border[idx]
        rows, idx = rows[keep], idx[keep]
        n = self.normals[idx]
        offset = ((p[rows] - self.vertices[idx]) * n).sum(axis=1)
        out[rows] = p[rows] - offset[:, None] * n
        return out


def track_square_pixels(
    textures: list[np.ndarray | None],
    annotation: np.ndarray,
    predict: Predictor | None = None,
) -> np.ndarray:
    """The feature points (T, L, 2) tracked through square-pixel images (NaN where lost);
    `predict` (image pixels in and out) says where lost points are."""
    shift = np.array([0.0, ROW_OFFSET])
    shifted = None
    if predict is not None:

        def shifted(history: list[np.ndarray], now: np.ndarray) -> np.ndarray:
            return predict([h - shift for h in history], now - shift) + shift

    tracked, _ = track_points(textures, np.asarray(annotation) + shift, TRACKER, shifted)
    return (tracked - shift).astype(np.float32)


def _reasons(frames: list[ScanFrame]) -> np.ndarray:
    return np.array([REASON[f.reason] for f in frames], np.uint8)


def _messages(frames: list[ScanFrame], reason: np.ndarray) -> list[str]:
    """frame_messages, with what was wrong with each unreadable or missing file."""
    why = {t: f.why for t, f in enumerate(frames) if f.why}
    lines = frame_messages(reason)
    return [
        f"{line} ({why[t]})" if t in why else line
        for t, line in zip(np.flatnonzero(reason), lines, strict=True)
    ]


def _attrs(scans: ScanFolder, video: ScanVideo, fps: float | None = None) -> dict:
    return {
        "subject": video.subject,
        "expression": video.expression,
        "kind": "basic",
        "fps": float(fps or scans.fps),
        "scanned": True,
        "scan_layout": video.layout,
        "scan_folder": video.relative,
    }


def _units_attr(reading: ScanOptions) -> dict:
    """The unit the scan files were read in (the database is in mm): what undoes the
    conversion when a fit is exported in the scan's own frame."""
    return {"scan_units": reading.units or "mm"}


def _unusable(video: ScanVideo, why: str) -> GemFileError:
    return GemFileError(video.folder, f"unusable video: no valid first frame ({why})")


def _truth(
    video: ScanVideo, n_frames: int, camera: ScanCamera | None
) -> dict[str, np.ndarray] | None:
    """The simulator's truth, copied along for scoring (pose in the database's frame)."""
    if video.truth is None:
        return None
    truth = read_truth(video.truth)
    for key, value in truth.items():
        if len(value) != n_frames:
            raise GemFileError(video.truth, f"{key} has {len(value)} frames, the scans {n_frames}")
    if camera is not None and "rotation" in truth and "translation" in truth:
        R, t = camera.pose_to_camera(
            truth["rotation"].astype(np.float64), truth["translation"].astype(np.float64)
        )
        truth["rotation"], truth["translation"] = R, t
    return {k: np.asarray(v, np.float32) for k, v in truth.items()}


@dataclass(frozen=True)
class ScanOptions:
    """How a scans folder is read and fitted: the unit of its scans and landmarks (`--units`:
    mm, cm, m; None: mm, checked), its landmark files' convention (`--landmarks`:
    ``ibug68``, ``bu4dfe83``, ``gem3d22``; ``auto``: told from each file) and the fit's
    weights (None: the scans' own, `scan_fit.scan_params`). Recorded with a build's shards like
    any registration parameter."""

    units: str | None = None
    landmarks: str = "auto"
    fit: RegistrationParams | None = None


def scan_options(params: RegistrationParams | ScanOptions | None) -> ScanOptions:
    """`params` as ScanOptions (the fit's weights alone read the folder by its defaults)."""
    return params if isinstance(params, ScanOptions) else ScanOptions(fit=params)


@dataclass
class _Job:
    """One scanned video being registered: what every layout starts from (the folder, the
    video, the fit's weights, the progress callback, the generic model) and how each ends."""

    scans: ScanFolder
    video: ScanVideo
    reading: ScanOptions
    progress: Progress | None
    neutral: np.ndarray | None = None  # the subject's neutral coarse mesh to start from
    neutral_source: str = "first_frame"  # where that neutral comes from (none: first_frame)
    shape: ShapeModel | None = None  # the neutral shape model, when not the default one
    against: np.ndarray | None = None  # the neutral the labels are measured against (None:
    # the reference frame)
    model: FaceModel = field(default_factory=generic_model)

    @property
    def params(self) -> RegistrationParams:
        """The fit's weights: those given, else the scans' (`scan_fit.scan_params`)."""
        return self.reading.fit or scan_params(self.video.layout)

    def read_frames(self, faces: bool = True, first_only: bool = False) -> list[ScanFrame]:
        frames = self.video.read_frames(
            self.model.feature_names, faces=faces, progress=self.progress,
            units=self.reading.units, landmarks=self.reading.landmarks,
        )  # fmt: skip
        return list(islice(frames, 1 if first_only else None))

    def fit(self, surfaces: list, targets: np.ndarray, frames: list[ScanFrame]) -> SequenceFit:
        try:
            return fit_sequence(
                self.model,
                surfaces,
                targets,
                _reasons(frames),
                self.params,
                neutral=self.neutral,
                shape=self.shape,
            )
        except ValueError as exc:  # "unusable video: no valid first frame (...)"
            raise GemFileError(self.video.folder, str(exc)) from None

    def result(
        self,
        seq: SequenceFit,
        frames: list[ScanFrame],
        scan_camera: ScanCamera | None = None,
        **extra: Any,
    ) -> RegisteredVideo:
        """The registered video: the fit, its labels, the frames' messages and the truth (in
        the scanner camera's frame, when it has one); texture, range and the rest as `extra`
        (none by default)."""
        return registered_from_fit(
            self.video.id,
            _attrs(self.scans, self.video, scan_camera.fps if scan_camera else None)
            | _units_attr(self.reading),
            seq,
            video_labels(None, seq.local, seq.reference, self.against),
            neutral_source=self.neutral_source,
            ground_truth=_truth(self.video, len(frames), scan_camera),
            messages=_messages(frames, seq.reason),
            **({"texture": None, "range_points": None, "range_pixels": None,
                "feature_points": None} | extra),
        )  # fmt: skip


def _textured_frames(job: _Job, first_only: bool = False) -> tuple[ScanCamera, list, np.ndarray]:
    """The camera, the frames (an image not of the camera's size unreadable) and the first
    frame's annotated points (L, 2)."""
    video, model = job.video, job.model
    camera = read_camera(video.camera)
    k = camera.intrinsics
    if video.annotation is None:
        raise GemFileError(video.folder, "no annotation.json (the first frame's 22 points)")
    number, annotation, _ = read_annotation(video.annotation, model.feature_names)
    if number != video.numbers[0]:
        raise GemFileError(
            video.annotation, f"annotates frame {number}, not the first ({video.numbers[0]})"
        )
    frames = job.read_frames(first_only=first_only)
    shape = (k.height, k.width, 3)
    for t, f in enumerate(frames):
        if f.texture is not None and f.texture.shape != shape:
            h, w = f.texture.shape[:2]
            why = f"{video.textures[t].name}: {w}x{h} px, the camera's are {k.width}x{k.height}"
            f.texture, f.reason, f.why = (
                None,
                "scan_unreadable",
                "; ".join(filter(None, [f.why, why])),
            )
    if frames[0].texture is None:
        why = frames[0].why or "no readable image"
        raise _unusable(video, f"the annotated frame {video.numbers[0]}: {why}")
    return camera, frames, annotation


def _textured_targets(
    camera: ScanCamera, frames: list[ScanFrame], annotation: np.ndarray
) -> tuple[list, list, list, np.ndarray, np.ndarray]:
    """Per frame the scan as a surface along the camera's rays, its points and pixels in
    front of the camera, the tracked feature points (T, L, 2) and them lifted (T, L, 3)."""
    k = camera.intrinsics
    surfaces, points, pixels = [], [], []
    for f in frames:
        if f.has_mesh:
            V = camera.to_camera(f.vertices)
            in_front = V[:, 2] > 0
            surfaces.append(CameraScan(V, f.triangles, k))
            points.append(V[in_front].astype(np.float32))
            pixels.append(k.project(V[in_front]).astype(np.float32))
        else:
            surfaces.append(None)
            points.append(np.zeros((0, 3), np.float32))
            pixels.append(np.zeros((0, 2), np.float32))
    textures = [f.texture for f in frames]
    tracked = track_square_pixels(textures, annotation, rigid_predictor(surfaces, k))
    lifted = np.stack(
        [
            s.point_at(p) if s is not None else np.full((len(p), 3), np.nan)
            for s, p in zip(surfaces, tracked, strict=True)
        ]
    )
    return surfaces, points, pixels, tracked, lifted


def register_textured(job: _Job) -> RegisteredVideo:
    camera, frames, annotation = _textured_frames(job)
    k = camera.intrinsics
    shape = (k.height, k.width, 3)
    surfaces, points, pixels, tracked, lifted = _textured_targets(camera, frames, annotation)
    seq = job.fit(surfaces, lifted, frames)
    scans = (ScanSurface(camera.to_camera(f.vertices), f.triangles) if f.has_mesh else None
             for f in frames)  # fmt: skip
    texture = np.stack([f.texture if f.texture is not None else np.zeros(shape, np.uint8)
                        for f in frames])  # fmt: skip
    return job.result(
        seq, frames, camera,
        texture=texture, range_points=points, range_pixels=pixels, feature_points=tracked,
        residuals=frame_residuals(scans, seq.coarse, seq.dense),
        camera={
            "matrix": k.matrix, "distortion": k.dist_coeffs,
            "resolution": np.array([k.width, k.height], np.int32),
            "scan_rotation": camera.rotation, "scan_translation": camera.translation,
        },
    )  # fmt: skip


def flag_implausible(frames: list[ScanFrame], model: FaceModel, files: tuple) -> None:
    """Flag ``implausible_landmarks`` the read frames whose landmarks are not a face's
    feature points in the model's order (`plausibility`), saying why and naming the frame's
    landmark file (`files`, one per frame)."""
    marks = np.stack(
        [
            f.landmarks if f.landmarks is not None and f.reason == "ok"
            else np.full((len(model.feature_names), 3), np.nan)
            for f in frames
        ]
    )  # fmt: skip
    for t, why in implausible_frames(marks, model).items():
        frames[t].reason, frames[t].why = "implausible_landmarks", f"{files[t].name}: {why}"


def _landmark_targets(
    frames: list[ScanFrame], model: FaceModel, files: tuple
) -> tuple[list, np.ndarray, np.ndarray]:
    """Per frame the scan as a closest-point surface, its landmarks as fit targets (T, L, 3)
    and as read (T, L, 3), NaN where none. A frame not read whole has neither; a frame of
    implausible landmarks is left to be bridged, unless no frame is plausible (then all are
    fitted as they are, flagged)."""
    flag_implausible(frames, model, files)
    usable = {"ok"} if any(f.reason == "ok" for f in frames) else {"ok", "implausible_landmarks"}
    n_points = len(model.feature_names)
    surfaces = [
        ClosestPointSurface(f.vertices, f.triangles) if f.has_mesh and f.reason in usable
        else None
        for f in frames
    ]  # fmt: skip
    read = np.stack(
        [
            f.landmarks if f.landmarks is not None and f.reason in ("ok", "implausible_landmarks")
            else np.full((n_points, 3), np.nan)
            for f in frames
        ]
    )  # fmt: skip
    fitted = read.copy()
    fitted[[f.reason not in usable for f in frames]] = np.nan
    return surfaces, fitted, read


def register_landmarks(job: _Job) -> RegisteredVideo:
    frames = job.read_frames()
    surfaces, landmarks, read = _landmark_targets(frames, job.model, job.video.landmarks)
    seq = job.fit(surfaces, landmarks, frames)
    points = [
        f.vertices.astype(np.float32) if f.has_mesh else np.zeros((0, 3), np.float32)
        for f in frames
    ]  # no camera: no range pixels
    scans = (ScanSurface(f.vertices, f.triangles) if f.has_mesh else None for f in frames)
    residuals = frame_residuals(scans, seq.coarse, seq.dense, read, job.model.dense_features)
    return job.result(
        seq, frames, landmarks=read.astype(np.float32), range_points=points, residuals=residuals
    )


def register_registered(job: _Job) -> RegisteredVideo:
    video, model = job.video, job.model
    n_coarse, n_dense = len(model.coarse_vertices), len(model.dense_vertices)
    upsample = model.upsample_matrix()
    frames = job.read_frames(faces=False)
    coarse = np.zeros((len(frames), n_coarse, 3))
    dense = np.zeros((len(frames), n_dense, 3))
    for t, f in enumerate(frames):
        if f.reason != "ok":
            continue
        if len(f.vertices) == n_dense:
            dense[t] = f.vertices
            coarse[t] = f.vertices[model.coarse_to_dense]
        elif len(f.vertices) == n_coarse:
            coarse[t] = f.vertices
            dense[t] = upsample @ f.vertices
        else:
            f.reason = "scan_unreadable"
            f.why = (
                f"{video.meshes[t].name}: {len(f.vertices)} vertices, not the generic model's "
                f"topology ({n_coarse} coarse or {n_dense} dense)"
            )
    reason = _reasons(frames)
    good = reason == 0
    if not good.any() and any(f.has_mesh for f in frames):
        sizes = sorted({len(f.vertices) for f in frames if f.has_mesh})
        raise GemFileError(
            video.folder,
            f"no camera.json or landmark files, and the meshes ({sizes[0]} vertices) are not in "
            f"the generic model's topology ({n_coarse} or {n_dense}): give the images with a "
            "camera and an annotation, or per-frame landmarks",
        )
    if not good.any():
        raise _unusable(video, "no readable mesh")
    coarse, dense = bridge(coarse, good), bridge(dense, good)
    ref = int(np.flatnonzero(good)[0])
    rotation, translation = head_pose(model, coarse, ref)
    seq = SequenceFit(coarse, dense, rotation, translation, reason, ref)
    return job.result(seq, frames)


REGISTER = {
    "textured": register_textured,
    "landmarks": register_landmarks,
    "registered": register_registered,
}


def register_scan_video(
    scans: ScanFolder,
    video_id: str | ScanVideo,
    params: RegistrationParams | ScanOptions | None = None,
    *,
    progress: Progress | None = None,
    annotations: Annotations | None = None,
) -> RegisteredVideo:
    """Register one video of a scans folder (its layout decides how; module docstring).

    Parameters
    ----------
    scans : the open scans folder
    video_id : e.g. "F001_anger"; or the folder's `ScanVideo` (a subject's Neutral folder,
        `ScanFolder.neutral`)
    params : the fit's weights (textured and landmarks layouts), or `ScanOptions` (units and
        landmark convention too)
    progress : called with 1 after each frame is read
    annotations : may hold the subject's neutral mesh, fitted by hand, from its Neutral
        folder or agreed by its videos (textured and landmarks layouts start from it;
        registered scans need no fit), and a population to learn the neutral shape model from

    Raises
    ------
    GemFileError
        a bad camera, annotation or truth file; "no valid first frame" when the video is
        unusable (the build skips it)
    """
    video = video_id if isinstance(video_id, ScanVideo) else scans.video(video_id)
    if not any(m is not None for m in video.meshes):
        raise _unusable(video, "no scan files NNNN.ply|.obj|.wrl in its folder")
    return REGISTER[video.layout](_job(scans, video, params, progress, annotations))


def _job(
    scans: ScanFolder,
    video: ScanVideo,
    params: RegistrationParams | ScanOptions | None,
    progress: Progress | None,
    annotations: Annotations | None,
) -> _Job:
    reading = scan_options(params)
    annotations = annotations or Annotations()
    neutral, source = annotations.neutral_of(video.subject)
    shape = annotations.shape_model((reading.fit or scan_params(video.layout)).shape_modes)
    if video.layout == "registered":  # already in the model's topology: nothing is fitted
        shape = None
        if source != "neutral_scan":  # frame 0 is the neutral (a Neutral folder's is kept)
            neutral, source = None, "first_frame"
    against = annotations.neutral_scans[video.subject][1] if source == "neutral_scan" else None
    return _Job(scans, video, reading, progress, neutral, source, shape, against)


def register_scan_reference(
    scans: ScanFolder,
    video_id: str,
    params: RegistrationParams | ScanOptions | None = None,
    annotations: Annotations | None = None,
) -> np.ndarray | None:
    """The coarse fit (V, 3) of a scanned video's first frame alone, as `register_scan_video`
    fits it when that frame is the reference (only it is read); None for registered scans
    (nothing is fitted) and when the first frame has no usable scan or too few points, for
    the subjects' consensus neutrals (`consensus`)."""
    video = scans.video(video_id)
    if video.layout == "registered" or video.meshes[0] is None:
        return None
    job = _job(scans, video, params, None, annotations)
    if video.layout == "textured":
        camera, frames, annotation = _textured_frames(job, first_only=True)
        surfaces, *_, lifted = _textured_targets(camera, frames, annotation)
    else:
        first = job.read_frames(first_only=True)
        surfaces, lifted, _ = _landmark_targets(first, job.model, job.video.landmarks)
    return reference_alone(job.model, job.params, surfaces[0], lifted[0], job.neutral, job.shape)
