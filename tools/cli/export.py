"""`gem3d export`: a frame's mesh as PLY/OBJ, a texture or raw field as PNG, a registered
frame's fit drawn over its texture as PNG, a file's annotations as an annotations folder."""

from __future__ import annotations

from typing import NamedTuple

import click
import numpy as np

from gem3d.dataset.errors import GemFileError
from gem3d.dataset.export import write_mesh, write_png
from gem3d.dataset.reader import GemFile
from gem3d.dataset.schema import current_schema
from gem3d.tools.capture.scan_units import FACTORS
from gem3d.tools.capture.video_camera import video_intrinsics, video_view
from gem3d.tools.face.overlay import SQUARE, facing_camera, fit_overlay
from gem3d.tools.face.render import Camera
from gem3d.tools.face.splat import splat_image
from gem3d.tools.register.annotations import annotations_in, write_annotations

from .options import message, output_option


@click.group()
def export() -> None:
    """Export meshes and images for looking at."""


def _faces(f: GemFile, resolution: str, n_vertices: int) -> np.ndarray:
    """The generic model's faces at `resolution`, checked to index the `n_vertices` given."""
    path = f"/model/{resolution}/faces"
    faces = f.checked(path)
    if faces.size and (faces.min() < 0 or faces.max() >= n_vertices):
        span = f"{faces.min()}..{faces.max()}"
        raise GemFileError(f.path, f"faces index vertices {span}, not 0..{n_vertices - 1}", path)
    return faces


def _frame(f: GemFile, video: str, frame: int) -> int:
    n = f.video(video).n_frames
    if not 0 <= frame < n:
        raise GemFileError(f.path, f"no frame {frame} (video {video} has {n})", f"/videos/{video}")
    return frame


COORDS = ("camera", "head", "scan")


def scan_frame(f: GemFile, video: str, V: np.ndarray) -> np.ndarray:
    """Camera-frame vertices (n, 3) of a scanned database video in its scans' own frame: the
    coordinates and unit of the scan files, so that a fit lies over its scan in a viewer.

    A textured video's scans were moved into its camera (``X_camera = R X_scan + t``, the
    camera's scan_rotation and scan_translation); the other layouts' scans are the frame
    the build read. Either way the build's unit conversion (``scan_units``) is undone.
    """
    v = f.video(video)
    if not v.attrs.get("scanned"):
        raise GemFileError(f.path, "not a scanned video: it has no scan frame", f"/videos/{video}")
    if v.attrs.get("scan_layout") == "textured":
        if "camera/scan_rotation" not in v:
            raise GemFileError(
                f.path, "the camera does not record the scans' frame (camera/scan_rotation, "
                "schema 1.4.0): build the scans again", f"/videos/{video}/camera",
            )  # fmt: skip
        R = f.checked(f"videos/{video}/camera/scan_rotation", finite=True)
        t = f.checked(f"videos/{video}/camera/scan_translation", finite=True)
        V = (np.asarray(V, np.float64) - t) @ R  # X_scan = R^T (X_camera - t)
    return np.asarray(V, np.float64) / FACTORS[v.attrs.get("scan_units", "mm")]


def in_coords(f: GemFile, video: str, t: int, V: np.ndarray, coords: str) -> np.ndarray:
    """Frame t's camera-frame vertices (n, 3) of a database video in `coords`: ``camera`` as
    stored, ``head`` with the head pose removed (the subject's head frame), ``scan`` in the
    scans' own frame (`scan_frame`)."""
    if coords == "head":
        R = f.checked(f"videos/{video}/pose/rotation", t, finite=True)
        T = f.checked(f"videos/{video}/pose/translation", t, finite=True)
        return (V - T) @ R  # X_head = R^T (X - t)
    if coords == "scan":
        return scan_frame(f, video, V)
    return V


def _local_alias(ctx: click.Context, param: click.Parameter, value: bool) -> bool:
    if value:
        message("--local is deprecated: use --coords head")
    return value


@export.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--video", help="Video id (with --frame).")
@click.option("--frame", type=int, default=0, show_default=True, help="Frame index.")
@click.option("--subject", help="Export this subject's neutral mesh instead.")
@click.option("--model", "generic", is_flag=True, help="Export the generic model instead.")
@click.option(
    "--resolution", type=click.Choice(["coarse", "dense"]), default="dense", show_default=True
)
@click.option(
    "--coords",
    type=click.Choice(COORDS),
    help="Database video: its frame's coordinates: camera (as stored), head (head pose "
    "removed) or scan (a scanned video's scan files' own frame and unit, to lay the fit over "
    "its scan).  [default: camera]",
)
@click.option("--local", is_flag=True, callback=_local_alias, help="Deprecated: --coords head.")
@output_option
def mesh(
    file: str,
    video: str | None,
    frame: int,
    subject: str | None,
    generic: bool,
    resolution: str,
    coords: str | None,
    local: bool,
    output: str,
) -> None:
    """Write a mesh of FILE as PLY or OBJ (by the output's suffix)."""
    if sum([video is not None, subject is not None, generic]) != 1:
        raise click.UsageError("give exactly one of --video V [--frame T] / --subject S / --model")
    if local and coords not in (None, "head"):
        raise click.UsageError(f"--local is --coords head, not --coords {coords}")
    coords = "head" if local else coords or "camera"
    if coords != "camera" and video is None:
        raise click.UsageError("--coords is a database video's: give --video V")
    with GemFile(file, ("subjects", "database")) as f:
        if generic:
            V = f.checked(f"model/{resolution}/vertices", finite=True)
        elif subject is not None:
            if subject not in f.subjects:
                raise GemFileError(file, f"no subject {subject!r}", "/subjects")
            V = f.checked(f"subjects/{subject}/neutral/{resolution}", finite=True)
        else:
            f.video(video)
            t = _frame(f, video, frame)
            V = f.checked(f"videos/{video}/{resolution}", t, finite=True)
            if f.kind == "database":
                V = in_coords(f, video, t, V, coords)
            elif coords == "scan":
                raise GemFileError(file, "--coords scan: only a database has scanned videos")
        faces = _faces(f, resolution, len(V))
    try:
        write_mesh(output, V, faces)
    except ValueError as exc:
        raise click.ClickException(str(exc)) from None
    message(f"wrote {output} ({len(V)} vertices, {len(faces)} quads)")


@export.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--video", help="Video id (with --frame).")
@click.option("--frame", type=int, default=0, show_default=True, help="Frame index.")
@click.option("--subject", help="This subject's neutral texture (database) or albedo (subjects).")
@click.option(
    "--field", type=click.Choice(["pattern", "complement"]), help="Captures: a raw field instead."
)
@output_option
def texture(
    file: str, video: str | None, frame: int, subject: str | None, field: str | None, output: str
) -> None:
    """Write a texture image (or a raw camera field) of FILE as PNG."""
    if (video is None) == (subject is None):
        raise click.UsageError("give exactly one of --video V [--frame T] / --subject S")
    with GemFile(file) as f:
        if subject is not None:
            if subject not in f.subjects:
                raise GemFileError(file, f"no subject {subject!r}", "/subjects")
            key = "texture/albedo" if f.kind == "subjects" else "neutral/texture"
            image = f.checked(f"subjects/{subject}/{key}")
        else:
            v = f.video(video)
            t = _frame(f, video, frame)
            if f.kind == "captures" or field is not None:
                if "raw_fields" not in v:
                    raise GemFileError(file, "no raw fields in this file", f"/videos/{video}")
                fields = f.checked(f"videos/{video}/raw_fields", t)
                image = fields[0 if field != "complement" else 1]
            elif "texture" in v:
                image = f.checked(f"videos/{video}/texture", t)
            else:
                raise GemFileError(file, "no per-frame texture in this file", f"/videos/{video}")
    write_png(output, np.ascontiguousarray(image))
    message(f"wrote {output} ({image.shape[1]}x{image.shape[0]})")


class FitPicture(NamedTuple):
    """A drawn fit: the image (RGB uint8), the frame's reason code, and what it is drawn on
    when not the video's texture ("" for the texture)."""

    image: np.ndarray
    reason: int
    backdrop: str


def fit_picture(
    f: GemFile, video: str, t: int, resolution: str = "coarse", scale: int = 2
) -> FitPicture:
    """A database frame's fitted mesh and tracked feature points over its texture; a scan
    without one (the `landmarks` and `registered` layouts) over its range points rendered
    as a shaded splat, from the video's view (`video_view`: the default camera)."""
    v, at = f.video(video), f"videos/{video}"
    reason = int(f.checked(f"{at}/flags/reason", t))
    found = video_intrinsics(f, video)
    if found is None or "texture" not in v:
        return FitPicture(*_over_scan(f, video, t, resolution, scale, reason))
    camera, geometry = found
    vertices = f.checked(f"{at}/{resolution}", t, finite=True).astype(np.float64)
    faces = _faces(f, resolution, len(vertices))
    features = f.checked(f"{at}/feature_points", t) if "feature_points" in v else np.zeros((0, 2))
    image = fit_overlay(
        f.checked(f"{at}/texture", t), camera.project(vertices), faces,
        facing_camera(vertices, faces), features, geometry=geometry, scale=scale,
    )  # fmt: skip
    return FitPicture(image, reason, "")


def _over_scan(
    f: GemFile, video: str, t: int, resolution: str, scale: int, reason: int
) -> tuple[np.ndarray, int, str]:
    """A scanned frame's fit (its feature vertices as crosses, the given landmarks as
    circles) over its range points splatted and shaded, seen from the video's view at
    `scale` x its size."""
    v, at = f.video(video), f"videos/{video}"
    if not v.attrs.get("scanned") or "range" not in v:
        raise GemFileError(
            f.path, "no camera, texture or scan: nothing to draw on", f"/videos/{video}"
        )
    view = video_view(f, video)
    c = view.camera
    camera = Camera(fx=c.fx * scale, fy=c.fy * scale * view.row_scale,
                    cx=(c.cx + 0.5) * scale - 0.5, cy=(c.cy + 0.5) * scale * view.row_scale - 0.5,
                    width=c.width * scale, height=c.height * scale * view.row_scale)  # fmt: skip
    points = np.asarray(v.range(t)["points"], np.float64)
    points = view(points[np.isfinite(points).all(axis=1)])
    backdrop, _ = splat_image(points, camera)
    vertices = view(f.checked(f"{at}/{resolution}", t, finite=True).astype(np.float64))
    faces = _faces(f, resolution, len(vertices))
    index = f.checked(f"model/feature_points/{resolution}_index")
    landmarks = None
    if "landmarks" in v:
        landmarks = camera.project(view(f.checked(f"{at}/landmarks", t).astype(np.float64)))
    image = fit_overlay(
        backdrop, camera.project(vertices), faces, facing_camera(vertices, faces),
        camera.project(vertices[index]), geometry=SQUARE, scale=1, landmarks=landmarks,
        marker=scale,
    )  # fmt: skip
    where = "the default camera" if view.default else "the video's camera"
    return image, reason, f"drawn from {where} over the shaded scan (its range points splatted)"


@export.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--video", required=True, help="Video id.")
@click.option("--frame", type=int, default=0, show_default=True, help="Frame index.")
@click.option(
    "--resolution", type=click.Choice(["coarse", "dense"]), default="coarse", show_default=True
)
@click.option("--scale", type=click.IntRange(1, 8), default=2, show_default=True)
@output_option
def fit(file: str, video: str, frame: int, resolution: str, scale: int, output: str) -> None:
    """Draw a registered frame of database FILE as PNG: its fitted mesh (the quads facing
    the camera) and its tracked feature points over the texture (the paper's Fig. 4, 5a).
    A scan without texture or camera is drawn over its range points, shaded, from the
    default camera, with its feature vertices and given landmarks."""
    with GemFile(file, ("database",)) as f:
        t = _frame(f, video, frame)
        image, reason, backdrop = fit_picture(f, video, t, resolution, scale)
    write_png(output, image)
    note = "" if reason == 0 else f", flagged {current_schema().enums['frame_reason'][reason]}"
    note += f"; {backdrop}" if backdrop else ""
    message(f"wrote {output} ({image.shape[1]}x{image.shape[0]}, frame {t}{note})")


@export.command("annotations")
@click.argument("file", type=click.Path(dir_okay=False))
@click.option(
    "-o", "--output", required=True, type=click.Path(file_okay=False), help="Folder to write."
)
def annotations(file: str, output: str) -> None:
    """Write FILE's annotations as a folder `gem3d build --annotations` reads.

    Captures: each video's first-frame feature points (VIDEO.json). A database: each captured
    video's frame-0 points and each subject's neutral coarse mesh (SUBJECT.obj), to correct by
    hand and build again. Subjects: the generator's neutral meshes (a perfect hand fit).
    """
    with GemFile(file, ("captures", "database", "subjects")) as f:
        points, neutrals = annotations_in(f)
    written = write_annotations(output, points, neutrals)
    message(
        f"wrote {len(written)} files to {output} "
        f"(first-frame points of {len(points)} videos, {len(neutrals)} neutral meshes)"
    )
