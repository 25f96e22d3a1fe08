"""Simulated scans from other scanners: per-frame meshes of the synthetic subjects' videos.

`simulate_scans` writes a folder in the layout `gem3d.tools.capture.scans` reads, for one of three
kinds of scanner output:

- ``textured``: what a camera-based scanner gives. Per frame, the posed dense face is rendered
  from the scanner's camera into a depth map (the numba rasteriser) with noise along the rays
  (``depth_noise_mm``), holes where the camera does not see the face (occlusion, grazing
  surfaces steeper than ``max_slope_deg``, a few random drop-outs), triangulated as a grid mesh
  every ``grid_step`` pixels with the triangles across depth jumps cut; an image per frame
  (the face under even light, with sensor noise); a camera file per video; and the first
  frame's 22 feature points as a hand annotation (``annotation_sd_px`` per axis, ~2.5 px).
- ``landmarks``: the same meshes without image or camera, and per frame the 22 feature points
  in 3D, noisy like a landmark detector (``landmark_sd_mm`` per axis, ~1 mm in 3D), a few
  missed.
- ``registered``: meshes already in the generic model's topology (``topology``: its dense or
  coarse vertices in order, with ``registered_sd_mm`` of noise), posed; nothing to fit.

The scans are in the scanner's frame, which here is the generator's world frame (y up, z
toward the camera, origin at the head's rest position); the camera file says where the camera
is. Beside each video's scans goes ``ground_truth.npz``, the truth for scoring only.
Subjects get BU-4DFE-like folder names (F001, M002: sex and number), expressions BU-4DFE's
(Angry, Disgust, Fear, Happy, Sad, Surprise). Only basic videos are written (probe videos have
no expression folder). Every random step draws from the seed.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gem3d.dataset.atomic import atomic_dir
from gem3d.dataset.errors import GemFileError
from gem3d.dataset.reader import GemFile
from gem3d.tools.capture.rig import PinholeIntrinsics
from gem3d.tools.capture.scan_writers import (
    write_annotation,
    write_image,
    write_json,
    write_landmarks,
    write_scan_mesh,
    write_truth,
)
from gem3d.tools.capture.scans import (
    ANNOTATION_FILE,
    CAMERA_FILE,
    EXPRESSION_FOLDERS,
    FOLDER_FILE,
    LANDMARKS_SUFFIX,
    LAYOUTS,
    MESH_SUFFIXES,
    TRUTH_FILE,
    ScanCamera,
)
from gem3d.tools.face import scene
from gem3d.tools.face.render import Camera, rasterize, render, triangulate
from gem3d.tools.face.topology import FaceModel, generic_model

FORMATS = tuple(s.lstrip(".") for s in MESH_SUFFIXES)
SCANNER = "gem3d scan simulator"


@dataclass(frozen=True)
class ScanParams:
    """The simulated scanner: its camera, its mesh, its noise."""

    width: int = 640
    height: int = 480
    focal_px: float = 1000.0  # square pixels: 1.33 px per mm at the working distance
    grid_step: int = 2  # a mesh vertex every this many pixels (~1.5 mm)
    depth_noise_mm: float = 0.2  # along the rays
    max_slope_deg: float = 75.0  # surfaces seen more obliquely are not measured
    jump_mm: float = 6.0  # triangles spanning a larger depth difference are cut
    dropouts_per_frame: float = 1.0  # mean number of random holes per frame
    dropout_radius_mm: tuple[float, float] = (2.0, 5.0)
    image_noise: float = 2.0  # grey levels (of 255), per pixel and channel
    annotation_sd_px: float = 1.8  # per axis: ~2.5 px RMS, as careful hand annotation
    landmark_sd_mm: float = 0.58  # per axis: ~1 mm RMS in 3D, as a landmark detector
    landmark_miss_rate: float = 0.02  # share of landmarks the detector does not find
    registered_sd_mm: float = 0.1
    topology: str = "dense"  # registered layout: "dense" or "coarse" vertices

    def camera(self) -> Camera:
        return Camera(
            fx=self.focal_px, fy=self.focal_px, cx=(self.width - 1) / 2.0,
            cy=(self.height - 1) / 2.0, width=self.width, height=self.height,
        )  # fmt: skip


def scan_camera(params: ScanParams) -> ScanCamera:
    """The simulated scanner's camera file: its intrinsics and the world-to-camera pose."""
    c = params.camera()
    intrinsics = PinholeIntrinsics(c.fx, c.fy, c.cx, c.cy, c.width, c.height)
    translation = scene.world_to_camera(np.zeros(3))
    return ScanCamera(intrinsics, scene.WORLD_TO_CAMERA_ROTATION.copy(), translation)


@dataclass
class SimulatedScans:
    """What `simulate_scans` wrote."""

    folder: Path
    layout: str
    format: str
    videos: dict[str, str] = field(default_factory=dict)  # subjects-file video -> SUBJECT/EXPR
    frames: int = 0


def subject_folders(src: GemFile) -> dict[str, str]:
    """BU-4DFE-like folder names of the subjects: F001, M002 (sex letter, number)."""
    out = {}
    for i, (sid, node) in enumerate(src.subjects.items(), 1):
        letter = {"female": "F", "male": "M"}.get(node.attrs.get("sex", ""), "S")
        out[sid] = f"{letter}{i:03d}"
    return out


def depth_scan(
    vertices: np.ndarray,
    model: FaceModel,
    camera: Camera,
    params: ScanParams,
    rng: np.random.Generator,
    *,
    albedo: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """One frame's range mesh (and image) of a camera-frame dense face (Vd, 3).

    Returns
    -------
    V : (n, 3) float64 camera-frame mesh vertices, mm
    F : (m, 3) int32 triangles facing the camera
    image : (H, W, 3) uint8, or None without `albedo`
    """
    if albedo is not None:
        r = render(vertices, model.dense_faces, camera, uv=model.dense_texcoords, texture=albedo)
    else:
        r = rasterize(vertices, model.dense_faces, camera)
    depth = np.where(r.mask, r.depth.astype(np.float64), np.nan)
    rays = camera.rays(camera.pixel_centres().reshape(-1, 2)).reshape(*depth.shape, 3)
    # grazing surfaces: the visible triangle's normal against the ray
    tri = r.triangles
    v = np.asarray(vertices, np.float64)
    normal = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    seen = r.mask.copy()
    n = normal[np.where(seen, r.triangle, 0)]
    cos = np.abs((n * rays).sum(axis=2)) / np.linalg.norm(rays, axis=2)
    seen &= cos >= np.cos(np.radians(params.max_slope_deg))
    # random drop-outs (specularities, hair, ...)
    for _ in range(rng.poisson(params.dropouts_per_frame)):
        rows, cols = np.nonzero(seen)
        if not len(rows):
            break
        k = rng.integers(len(rows))
        radius = rng.uniform(*params.dropout_radius_mm) * camera.fx / depth[rows[k], cols[k]]
        ii, jj = np.ogrid[: depth.shape[0], : depth.shape[1]]
        seen &= (ii - rows[k]) ** 2 + (jj - cols[k]) ** 2 > radius**2
    depth = np.where(seen, depth + rng.normal(0.0, params.depth_noise_mm, depth.shape), np.nan)
    s = params.grid_step
    grid = depth[::s, ::s]
    points = grid[..., None] * rays[::s, ::s]
    V, F = grid_mesh(points, grid, params.jump_mm)
    image = None
    if albedo is not None:
        noisy = r.image * 255.0 + rng.normal(0.0, params.image_noise, r.image.shape)
        image = np.clip(np.round(noisy), 0, 255).astype(np.uint8)
    return V, F, image


def grid_mesh(points: np.ndarray, depth: np.ndarray, jump: float) -> tuple[np.ndarray, np.ndarray]:
    """A grid of points (h, w, 3) (NaN depth (h, w) where none) as a triangle mesh: two
    triangles per cell whose corners are all measured and within `jump` mm in depth, facing
    the camera (y down, +z into the scene); unused points dropped."""
    h, w = depth.shape
    ok = np.isfinite(depth)
    index = np.arange(h * w).reshape(h, w)
    a, b = index[:-1, :-1], index[:-1, 1:]
    c, d = index[1:, 1:], index[1:, :-1]
    z = depth.ravel()
    tris = []
    for tri in (np.stack([a, d, c], -1), np.stack([a, c, b], -1)):
        tri = tri.reshape(-1, 3)
        tri = tri[ok.ravel()[tri].all(axis=1)]
        corners = z[tri]
        tris.append(tri[corners.max(axis=1) - corners.min(axis=1) <= jump])
    F = np.concatenate(tris)
    used, F = np.unique(F, return_inverse=True)
    return points.reshape(-1, 3)[used], F.reshape(-1, 3).astype(np.int32)


def to_world(points_camera: np.ndarray, camera: ScanCamera) -> np.ndarray:
    """Camera-frame points (n, 3) in the scanner's (world) frame."""
    return (np.asarray(points_camera, np.float64) - camera.translation) @ camera.rotation


def _truth(video, model: FaceModel) -> dict[str, np.ndarray]:
    return {
        "coarse": video["coarse"][()].astype(np.float32),
        "dense": video["dense"][()].astype(np.float32),
        "rotation": video["pose/rotation"][()].astype(np.float32),
        "translation": video["pose/translation"][()].astype(np.float32),
        "intensity": video["labels/intensity"][()].astype(np.float32),
    }


def _write_video(
    folder: Path,
    video,
    albedo: np.ndarray,
    model: FaceModel,
    layout: str,
    suffix: str,
    params: ScanParams,
    rng: np.random.Generator,
) -> int:
    """One video's scans (and truth) into `folder`; returns its frame count."""
    folder.mkdir(parents=True)
    camera = params.camera()
    cam = scan_camera(params)
    names = model.feature_names
    features = np.asarray(model.dense_features)
    R, t = video["pose/rotation"][()], video["pose/translation"][()]
    dense = video["dense"]
    truth = _truth(video, model)
    projected = []
    for k in range(video.n_frames):
        world = scene.posed(dense[k : k + 1].astype(np.float64), R[k : k + 1], t[k : k + 1])[0]
        stem = folder / f"{k:04d}"
        if layout == "registered":
            if params.topology == "coarse":
                V, F = world[model.coarse_to_dense], triangulate(model.coarse_faces)[0]
            else:
                V, F = world, triangulate(model.dense_faces)[0]
            V = V + rng.normal(0.0, params.registered_sd_mm, V.shape)
            write_scan_mesh(stem.with_suffix(suffix), V, F)
            continue
        in_camera = cam.to_camera(world)
        textured = layout == "textured"
        V, F, image = depth_scan(
            in_camera, model, camera, params, rng, albedo=albedo if textured else None
        )
        write_scan_mesh(stem.with_suffix(suffix), to_world(V, cam), F)
        if textured:
            write_image(stem.with_suffix(".png"), image)
            pixels = camera.project(in_camera[features])
            projected.append(pixels)
            if k == 0:
                noisy = pixels + rng.normal(0.0, params.annotation_sd_px, pixels.shape)
                write_annotation(
                    folder / ANNOTATION_FILE, names, noisy, 0, "simulated hand annotation"
                )
        else:
            marks = world[features] + rng.normal(0.0, params.landmark_sd_mm, (len(names), 3))
            marks[rng.random(len(names)) < params.landmark_miss_rate] = np.nan
            write_landmarks(Path(f"{stem}{LANDMARKS_SUFFIX}"), names, marks)
    if layout == "textured":
        write_json(folder / CAMERA_FILE, cam.to_json())
        truth["feature_points"] = np.stack(projected).astype(np.float32)
    write_truth(folder / TRUTH_FILE, truth)
    return video.n_frames


def simulate_scans(
    subjects_path: str | os.PathLike,
    out_folder: str | os.PathLike,
    *,
    layout: str = "textured",
    fmt: str = "ply",
    videos: list[str] | None = None,
    params: ScanParams | None = None,
    seed: int = 0,
    truth: bool = True,
    progress: Callable[[int], None] | None = None,
) -> SimulatedScans:
    """Write per-frame scans of a subjects file's basic videos into a new folder.

    Parameters
    ----------
    subjects_path : a `subjects` file
    out_folder : the folder to write (must not exist, or be empty); it appears complete or
        not at all
    layout : "textured", "landmarks" or "registered" (see the module docstring)
    fmt : mesh format, "ply", "obj" or "wrl"
    videos : subjects-file video ids (default: every basic video)
    params : the simulated scanner
    seed : seed of every random step
    truth : write ``ground_truth.npz`` beside each video's scans
    progress : called with 1 after each video
    """
    params = params or ScanParams()
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {', '.join(LAYOUTS)}, not {layout!r}")
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {', '.join(FORMATS)}, not {fmt!r}")
    if params.topology not in ("dense", "coarse"):
        raise ValueError(f"topology must be dense or coarse, not {params.topology!r}")
    model = generic_model()
    out_folder = Path(out_folder)
    result = SimulatedScans(out_folder, layout, fmt)
    with GemFile(subjects_path, ("subjects",)) as src:
        chosen = [v for v, node in src.videos.items() if node.attrs.get("kind") == "basic"]
        if videos is not None:
            for vid in videos:
                if vid not in src.videos:
                    raise GemFileError(subjects_path, f"no video {vid!r}", "/videos")
                if src.video(vid).attrs.get("kind") != "basic":
                    raise GemFileError(
                        subjects_path,
                        f"{vid} is a {src.video(vid).attrs.get('kind')} video: scans folders "
                        "hold basic videos only (one expression folder each)",
                        f"/videos/{vid}",
                    )
            chosen = list(videos)
        folders = subject_folders(src)
        seqs = np.random.SeedSequence(seed).spawn(len(chosen))
        try:
            with atomic_dir(out_folder) as tmp:
                for vid, seq in zip(chosen, seqs, strict=True):
                    video = src.video(vid)
                    relative = f"{folders[video.subject]}/{EXPRESSION_FOLDERS[video.expression]}"
                    albedo = src[f"subjects/{video.subject}/texture/albedo"].read()
                    n = _write_video(
                        tmp / relative, video, albedo, model, layout, f".{fmt}", params,
                        np.random.default_rng(seq),
                    )  # fmt: skip
                    if not truth:
                        (tmp / relative / TRUTH_FILE).unlink()
                    result.videos[vid] = relative
                    result.frames += n
                    if progress:
                        progress(1)
                write_json(
                    tmp / FOLDER_FILE,
                    {
                        "scanner": SCANNER,
                        "fps": float(src.video(chosen[0]).attrs["fps"]) if chosen else 30.0,
                        "layout": layout,
                        "seed": seed,
                        "source": Path(subjects_path).name,
                        "subjects": {folders[s]: s for s in folders},
                    },
                )
        except FileExistsError:
            raise GemFileError(out_folder, "exists and is not empty (choose another)") from None
    return result
