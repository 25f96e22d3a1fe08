"""A folder of per-frame range scans from another scanner: its layout, its file formats, reading.

Layout (BU-4DFE ships per-frame VRML like this)::

    SCANS/
      scans.json                      optional: {"fps": 25.0, "scanner": "...", ...}
      F001/                           one folder per subject (F.../M...: sex, as in BU-4DFE)
        Neutral/                      optional: the subject's neutral face, one frame or
                                      more in any layout (not a video: see below)
        Angry/                        one folder per expression (EXPRESSION_FOLDERS)
          0000.wrl 0001.wrl ...       one mesh per frame: .ply, .obj or .wrl (read by pymeshlab)
          0000.png ...                textured layout: the scanner's image of each frame
          camera.json                 textured layout: the camera of those images
          annotation.json             textured layout: the first frame's 22 points, by hand
          0000.landmarks.txt ...      landmarks layout: 3D feature points of each frame
          ground_truth.npz            simulated scans only: the truth, for scoring (never read
                                      by registration, only copied into the database)

A video's layout follows from what its folder holds: `camera.json` makes it *textured*, else
landmark files make it *landmarks*, else its meshes must be in the generic model's topology
(*registered*: 268 coarse or 4856 dense vertices, in the model's vertex order). Frames are
numbered by their file names (digits); the first number is frame 0 and a number missing in
between is a missing frame, as is a frame without its image (textured) or its landmark file
(landmarks). Files of other names are ignored.

A subject's ``Neutral`` folder (`NEUTRAL_FOLDER`, any case) is laid out as a video and told
apart the same way, but is no video of the database: it is the subject's neutral, which every
one of its videos starts from (`gem3d.tools.build.neutral_scans`); `ScanFolder.neutral` lists
it. A subject needs an expression folder beside it.

Formats
-------
``camera.json``: ``{"width": W, "height": H, "fx": .., "fy": .., "cx": .., "cy": ..,
"distortion": [k1, k2, p1, p2, k3] (optional), "rotation": 3x3, "translation": 3 (optional:
``X_camera = rotation @ X_scan + translation``, identity when absent), "fps": (optional)}``;
pixels are OpenCV's (integer values at pixel centres), mm.

``annotation.json``: ``{"frame": N, "source": "hand", "points": {"right_eye_outer": [x, y],
...}}``, the 22 feature points of the generic model by name, pixels of frame N's image (the
first frame).

``NNNN.landmarks.txt``: plain text; ``#`` starts a comment; one feature point per line,
``name x y z`` (the scan's coordinates), ``nan nan nan`` where not found. Names the model
does not know are ignored; names it knows but the file lacks are missing. Or a standard set
as ``x y z`` lines in its order: 68 lines iBUG-68, 83 lines BU-4DFE's 83 points. Or
``NNNN.ljson`` (also ``NNNN.landmarks.ljson``): menpo's LJSON of the iBUG-68 points, read by
its group labels. Standard sets give the 22 points by the tables of `landmark_sets`.

Units: scans and landmarks are in mm unless the build is told otherwise (``--units m|cm``);
each frame's scan and landmarks are checked against a face's size (`scan_units`).

``ground_truth.npz`` (numpy, no pickles): ``coarse`` (T, 268, 3) and ``dense`` (T, 4856, 3)
local deformation in the head frame, ``rotation`` (T, 3, 3) and ``translation`` (T, 3) head to
the scan's coordinates, ``intensity`` (T,), optionally ``feature_points`` (T, 22, 2) pixels.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gem3d.dataset.errors import GemFileError, first_line
from gem3d.dataset.schema import EXPRESSIONS, current_schema

from . import landmark_sets
from .rig import PinholeIntrinsics
from .scan_units import FACTORS, check_scan_units

#: Folder name of each expression, as BU-4DFE names them.
EXPRESSION_FOLDERS: dict[str, str] = {
    "anger": "Angry",
    "disgust": "Disgust",
    "fear": "Fear",
    "sadness": "Sad",
    "happiness": "Happy",
    "surprise": "Surprise",
}
#: Other folder names read as an expression (compared case-insensitively).
EXPRESSION_ALIASES: dict[str, str] = {
    "angry": "anger",
    "disgusted": "disgust",
    "afraid": "fear",
    "scared": "fear",
    "sad": "sadness",
    "happy": "happiness",
    "smile": "happiness",
    "surprised": "surprise",
} | {e: e for e in EXPRESSIONS}
MESH_SUFFIXES = (".ply", ".obj", ".wrl")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp")
LANDMARKS_SUFFIX = ".landmarks.txt"  # what gem3d writes (`gem3d synth scans`)
LANDMARKS_SUFFIXES = (".landmarks.txt", ".landmarks.ljson", ".ljson")
FOLDER_FILE = "scans.json"
CAMERA_FILE = "camera.json"
ANNOTATION_FILE = "annotation.json"
TRUTH_FILE = "ground_truth.npz"
LAYOUTS = ("textured", "landmarks", "registered")
DEFAULT_FPS = 25.0  # BU-4DFE's frame rate
TRUTH_KEYS = ("coarse", "dense", "rotation", "translation", "intensity", "feature_points")
LAYOUT_HINT = "expected SUBJECT/EXPRESSION/NNNN.ply|.obj|.wrl, e.g. F001/Angry/0000.wrl"
NEUTRAL_FOLDER = "Neutral"  # a subject's neutral scans, beside its expression folders
_FRAME = re.compile(r"^(\d+)(\..+)$")


class ScanUnreadable(ValueError):
    """One frame's file did not parse (the frame is flagged `scan_unreadable`)."""


def expression_of(folder_name: str) -> str | None:
    """The expression an expression folder stands for (Angry -> anger), or None."""
    return EXPRESSION_ALIASES.get(folder_name.casefold())


def subject_sex(name: str) -> str:
    """A subject's sex from its folder name, as BU-4DFE names them (F001, M012), else unknown."""
    if re.match(r"^F\d+$", name):
        return "female"
    if re.match(r"^M\d+$", name):
        return "male"
    return "unknown"


def video_id(subject: str, expression: str) -> str:
    """The database id of one subject's video of one expression: F001_anger."""
    return f"{subject}_{expression}"


# ------------------------------------------------------------------------------ camera


@dataclass(frozen=True)
class ScanCamera:
    """The camera of a video's images, and where the scan's coordinates sit in its frame."""

    intrinsics: PinholeIntrinsics
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))  # scan -> camera
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    fps: float | None = None

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """Points (n, 3) in the scan's coordinates, in the camera frame."""
        return np.asarray(points, np.float64) @ self.rotation.T + self.translation

    def pose_to_camera(
        self, rotation: np.ndarray, translation: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Poses (T, 3, 3), (T, 3) into the scan's coordinates, as poses into the camera's."""
        return self.rotation @ rotation, translation @ self.rotation.T + self.translation

    def to_json(self) -> dict[str, Any]:
        k = self.intrinsics
        out: dict[str, Any] = {
            "width": k.width, "height": k.height, "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy,
        }  # fmt: skip
        if k.has_distortion:
            out["distortion"] = k.dist_coeffs.tolist()
        if not np.allclose(self.rotation, np.eye(3)) or np.any(self.translation != 0):
            out["rotation"] = np.asarray(self.rotation).tolist()
            out["translation"] = np.asarray(self.translation).tolist()
        if self.fps is not None:
            out["fps"] = float(self.fps)
        return out

    @classmethod
    def from_json(cls, data: Any) -> ScanCamera:
        """From the parsed camera.json; ValueError (saying what) if it is not one."""
        if not isinstance(data, dict):
            raise ValueError("expected a JSON object")
        missing = [k for k in ("width", "height", "fx", "fy", "cx", "cy") if k not in data]
        if missing:
            raise ValueError(f"missing {', '.join(missing)}")
        try:
            K = [[float(data["fx"]), 0.0, float(data["cx"])], [0.0, float(data["fy"])]]
            K = np.array([K[0], [*K[1], float(data["cy"])], [0.0, 0.0, 1.0]])
            intrinsics = PinholeIntrinsics.from_matrix(
                K, int(data["width"]), int(data["height"]), data.get("distortion")
            )
            R = np.asarray(data.get("rotation", np.eye(3)), np.float64)
            t = np.asarray(data.get("translation", np.zeros(3)), np.float64)
            fps = float(data["fps"]) if "fps" in data else None
        except (TypeError, ValueError) as exc:
            raise ValueError(f"bad value ({exc})") from None
        if R.shape != (3, 3) or t.shape != (3,):
            raise ValueError("rotation must be 3x3 and translation 3 numbers")
        finite = np.isfinite(K).all() and np.isfinite(intrinsics.dist_coeffs).all()
        if not (finite and np.isfinite(R).all() and np.isfinite(t).all()):
            raise ValueError("a value is NaN or infinite (all must be finite numbers)")
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise ValueError("rotation is not a rotation matrix")
        if min(intrinsics.fx, intrinsics.fy, intrinsics.width, intrinsics.height) <= 0:
            raise ValueError("focal lengths and image size must be positive")
        if fps is not None and not (np.isfinite(fps) and fps > 0):
            raise ValueError("fps must be a positive number")
        return cls(intrinsics, R, t, fps)


def read_camera(path: Path) -> ScanCamera:
    """A video's camera.json; GemFileError (one line) if it is not one."""
    try:
        return ScanCamera.from_json(json.loads(Path(path).read_text("utf-8")))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, ValueError) as exc:
        raise GemFileError(path, f"not a scan camera file: {first_line(exc)}") from None


def read_annotation(path: Path, names: tuple[str, ...]) -> tuple[int, np.ndarray, str]:
    """annotation.json: (annotated file number, points (L, 2) in the order of `names`, source)."""
    try:
        data = json.loads(Path(path).read_text("utf-8"))
        points = data["points"]
        missing = [n for n in names if n not in points]
        if missing:
            raise ValueError(f"no {', '.join(missing[:3])}{' ...' if len(missing) > 3 else ''}")
        xy = np.array([[float(v) for v in points[n]] for n in names], np.float64)
        frame = int(data.get("frame", 0))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise GemFileError(path, f"not an annotation file: {first_line(exc)}") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise GemFileError(path, f"not an annotation of the 22 feature points: {exc}") from None
    if xy.shape != (len(names), 2) or not np.isfinite(xy).all():
        raise GemFileError(path, "annotated points must be finite (x, y) pairs")
    return frame, xy, str(data.get("source", "hand"))


# ------------------------------------------------------------------------------ frames


def read_mesh(path: Path, *, faces: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """A scan mesh through pymeshlab: V (n, 3) float64, F (m, 3) int32 triangles.

    Raises ScanUnreadable (with meshlab's reason) when the file does not parse, has no
    vertices, non-finite ones, or (``faces=True``) no faces.
    """
    import pymeshlab  # heavy: loaded on first use

    ms = pymeshlab.MeshSet()
    cwd = os.getcwd()  # meshlab changes into the file's folder and, when it fails, stays there
    try:
        ms.load_new_mesh(os.fspath(Path(path).absolute()))
    except pymeshlab.PyMeshLabException as exc:
        detail = " ".join(str(exc).split()).rpartition("Error details:")[2].strip()
        detail = detail[:120] or "meshlab gives no reason"
        raise ScanUnreadable(f"{Path(path).name}: does not parse ({detail})") from None
    finally:
        os.chdir(cwd)
    mesh = ms.current_mesh()
    V = np.asarray(mesh.vertex_matrix(), np.float64)
    F = np.asarray(mesh.face_matrix(), np.int32).reshape(-1, 3)
    if len(V) == 0 or not np.isfinite(V).all():
        raise ScanUnreadable(f"{Path(path).name}: no vertices, or non-finite ones")
    if faces and len(F) == 0:
        raise ScanUnreadable(f"{Path(path).name}: a point cloud, no faces")
    return V, F


def read_texture(path: Path) -> np.ndarray:
    """A frame's image as (H, W, 3) uint8; ScanUnreadable if it does not decode."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as image:
            return np.asarray(image.convert("RGB"))
    except (OSError, UnidentifiedImageError, ValueError) as exc:
        raise ScanUnreadable(f"{Path(path).name}: image does not decode ({exc})") from None


def read_landmarks(path: Path, names: tuple[str, ...], convention: str = "auto") -> np.ndarray:
    """A frame's landmark file as the feature points (L, 3) in the order of `names`, NaN
    where missing: menpo LJSON (iBUG-68 by its labels), ``x y z`` lines of a standard set
    (68: iBUG, 83: BU-4DFE) or ``name x y z`` lines (gem3d's names), mapped by
    `landmark_sets`; `convention` (``auto``: told from the file) must match what it holds.

    ScanUnreadable for a file that does not parse, a line that is not ``name x y z`` or
    ``x y z``, or holds inf or a partial NaN; GemFileError when it is not of `convention`."""
    if Path(path).suffix.lower() == ".ljson":
        found, points = "ibug68", _ljson_points(path)
    else:
        found, points = _text_points(path, names)
    if convention not in ("auto", found):
        raise GemFileError(path, f"holds {found} landmarks, not {convention} (--landmarks)")
    return points if found == "gem3d22" else landmark_sets.to_features(points, found, names)


def _ljson_points(path: Path) -> np.ndarray:
    try:
        data = json.loads(Path(path).read_text("utf-8"))
        return landmark_sets.ibug_from_ljson(data)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, ValueError) as exc:
        raise ScanUnreadable(f"{Path(path).name}: not menpo LJSON ({first_line(exc)})") from None


def _text_points(path: Path, names: tuple[str, ...]) -> tuple[str, np.ndarray]:
    """A text landmark file: (convention, points): ``name x y z`` lines are gem3d22 (in the
    order of `names`), ``x y z`` lines a numbered standard set told by their count."""
    try:
        lines = Path(path).read_text("utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ScanUnreadable(f"{Path(path).name}: unreadable ({exc})") from None
    named: dict[str, list[float]] = {}
    numbered: list[list[float]] = []
    for number, line in enumerate(lines, 1):
        text = line.split("#", 1)[0].split()
        if not text:
            continue
        try:
            if len(text) not in (3, 4) or (numbered if len(text) == 4 else named):
                raise ValueError
            xyz = [float(v) for v in text[-3:]]
        except ValueError:
            raise ScanUnreadable(
                f"{Path(path).name}: line {number} is not 'name x y z' (or, for a standard "
                "set, 'x y z' on every line)"
            ) from None
        if any(np.isinf(xyz)) or (np.isnan(xyz).any() and not np.isnan(xyz).all()):
            raise ScanUnreadable(
                f"{Path(path).name}: line {number} is not finite ('nan nan nan' marks a point "
                "not found)"
            )
        if len(text) == 4:
            named[text[0]] = xyz
        else:
            numbered.append(xyz)
    if numbered:
        sizes = {n: c for c, n in landmark_sets.SIZES.items()}
        if len(numbered) not in sizes:
            known = " or ".join(f"{n} ({c})" for c, n in landmark_sets.SIZES.items())
            raise GemFileError(
                path, f"{len(numbered)} 'x y z' lines: not a standard landmark set ({known})"
            )
        return sizes[len(numbered)], np.array(numbered, np.float64)
    out = np.full((len(names), 3), np.nan)
    for k, name in enumerate(names):
        if name in named:
            out[k] = named[name]
    return "gem3d22", out


def read_truth(path: Path) -> dict[str, np.ndarray]:
    """ground_truth.npz (evaluation only: registration never calls this)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: np.asarray(data[k]) for k in TRUTH_KEYS if k in data.files}
    except (OSError, ValueError, EOFError) as exc:
        raise GemFileError(path, f"not a ground truth file: {first_line(exc)}") from None


#: ground_truth.npz arrays and the shape of one frame of each (None: any), all but the
#: feature points (NaN where not visible) finite
TRUTH_FRAME_SHAPES: dict[str, tuple[int | None, ...]] = {
    "coarse": (None, 3), "dense": (None, 3), "rotation": (3, 3), "translation": (3,),
    "intensity": (), "feature_points": (None, 2),
}  # fmt: skip


def check_truth(path: Path, n_frames: int) -> dict[str, np.ndarray]:
    """ground_truth.npz read and checked: each array a frame per scan frame, of its shape,
    finite (but the feature points); GemFileError (one line) naming the array otherwise."""
    truth = read_truth(path)
    for key, value in truth.items():
        want = TRUTH_FRAME_SHAPES[key]
        frame = value.shape[1:]
        if len(value) != n_frames:
            raise GemFileError(path, f"{key} has {len(value)} frames, the scans {n_frames}")
        fits = len(frame) == len(want)
        if not fits or any(w not in (None, n) for w, n in zip(want, frame, strict=True)):
            raise GemFileError(path, f"{key} has frames of shape {frame}, expected {want}")
        if value.dtype.kind not in "fiu":
            raise GemFileError(path, f"{key} is of dtype {value.dtype}, expected numbers")
        if key != "feature_points" and not np.isfinite(value).all():
            first = int(np.argwhere(~np.isfinite(value))[0][0])
            raise GemFileError(path, f"{key} holds NaN or inf (first in frame {first})")
    return truth


def check_video(video: ScanVideo, feature_names: tuple[str, ...]) -> None:
    """Read and check a video's own files before any work: GemFileError (one line, naming
    the file) for a camera.json, annotation.json or ground_truth.npz that is not one or
    holds non-finite values, a textured video without its annotation or annotating another
    frame than the first, and a video without frames. (Frame files are checked as they are
    read: a frame whose file is damaged is flagged, not the build stopped.)"""
    if video.n_frames == 0:
        raise GemFileError(video.folder, f"no frames ({LAYOUT_HINT})")
    if video.layout == "textured":
        read_camera(video.camera)
        if video.annotation is None:
            raise GemFileError(video.folder, "no annotation.json (the first frame's 22 points)")
        number, _, _ = read_annotation(video.annotation, feature_names)
        if number != video.numbers[0]:
            raise GemFileError(
                video.annotation, f"annotates frame {number}, not the first ({video.numbers[0]})"
            )
    if video.truth is not None:
        check_truth(video.truth, video.n_frames)


def check_first_frame(
    video: ScanVideo, feature_names: tuple[str, ...], units: str | None, landmarks: str
) -> None:
    """Read a video's first frame as a build would (`ScanVideo.read_frames`): GemFileError
    (one line, naming the file) when its scan or landmarks are not in millimetres once
    converted from `units`, or its landmark file is not of the convention `landmarks`.
    A frame that does not parse is left to the build to flag."""
    if video.n_frames:
        next(video.read_frames(feature_names, units=units, landmarks=landmarks))


@dataclass
class ScanFrame:
    """What one frame of a scanned video holds once read (coordinates as in the files)."""

    number: int  # the file number
    vertices: np.ndarray | None = None  # (n, 3) float64
    triangles: np.ndarray | None = None  # (m, 3) int32
    texture: np.ndarray | None = None  # (H, W, 3) uint8
    landmarks: np.ndarray | None = None  # (L, 3), NaN where missing
    reason: str = "ok"  # ok, missing_frame or scan_unreadable
    why: str = ""  # what was wrong, for the build's messages

    @property
    def has_mesh(self) -> bool:
        return self.vertices is not None


# ------------------------------------------------------------------------------ the folder


@dataclass(frozen=True)
class ScanVideo:
    """One video of a scans folder: its files, frame by frame (None where absent)."""

    id: str
    subject: str
    expression: str
    folder: Path
    relative: str  # e.g. "F001/Angry"
    layout: str
    numbers: tuple[int, ...]  # file number of each frame, first to last
    meshes: tuple[Path | None, ...]
    textures: tuple[Path | None, ...]
    landmarks: tuple[Path | None, ...]
    camera: Path | None
    annotation: Path | None
    truth: Path | None

    @property
    def n_frames(self) -> int:
        return len(self.numbers)

    def read_frames(
        self,
        feature_names: tuple[str, ...],
        *,
        faces: bool = True,
        progress: Callable[[int], None] | None = None,
        units: str | None = None,
        landmarks: str = "auto",
    ) -> Iterator[ScanFrame]:
        """Read the frames one by one, in millimetres.

        A frame lacking one of its layout's files (its mesh; its image, textured; its
        landmark file, landmarks) is ``missing_frame``, one whose file does not parse
        ``scan_unreadable`` (which wins when both); `ScanFrame.why` says which file. What
        was read is kept either way (a frame without its image still has its mesh).

        `units` (mm, cm, m; None: mm) converts the scans and landmarks on read; each frame's
        scan and landmarks are then checked to be of a face's size in mm (`scan_units`:
        GemFileError naming the file and the unit it looks like). `landmarks` is the
        landmark files' convention (`landmark_sets`; ``auto``: told from each file).
        """
        factor = FACTORS[units or "mm"]
        for t, number in enumerate(self.numbers):
            frame = ScanFrame(number)
            mesh, image, marks = self.meshes[t], self.textures[t], self.landmarks[t]
            missing, problems = [], []
            if mesh is None:
                missing.append(f"no scan numbered {number}")
            else:
                try:
                    frame.vertices, frame.triangles = read_mesh(mesh, faces=faces)
                except ScanUnreadable as exc:
                    problems.append(str(exc))
            if self.layout == "textured":
                if image is None:
                    if mesh is not None:  # else the missing scan says it all
                        missing.append(f"no image numbered {number}")
                else:
                    try:
                        frame.texture = read_texture(image)
                    except ScanUnreadable as exc:
                        problems.append(str(exc))
            if self.layout == "landmarks":
                if marks is None:
                    if mesh is not None:
                        missing.append(f"no landmark file numbered {number}")
                else:
                    try:
                        frame.landmarks = read_landmarks(marks, feature_names, landmarks)
                        frame.landmarks *= factor
                    except ScanUnreadable as exc:
                        problems.append(str(exc))
            if frame.vertices is not None:
                frame.vertices *= factor
                check_scan_units(mesh, frame.vertices, marks, frame.landmarks)
            if problems or missing:
                frame.reason = "scan_unreadable" if problems else "missing_frame"
                frame.why = "; ".join(problems + missing)
            if progress:
                progress(1)
            yield frame


def _frame_files(folder: Path) -> dict[str, dict[int, Path]]:
    """The numbered files of a video folder by kind: mesh, texture, landmarks."""
    found: dict[str, dict[int, Path]] = {"mesh": {}, "texture": {}, "landmarks": {}}
    for entry in sorted(folder.iterdir()):
        match = _FRAME.match(entry.name)
        if match is None or not entry.is_file():
            continue
        number, rest = int(match.group(1)), match.group(2).lower()
        kind = (
            "mesh" if rest in MESH_SUFFIXES
            else "texture" if rest in IMAGE_SUFFIXES
            else "landmarks" if rest in LANDMARKS_SUFFIXES
            else None
        )  # fmt: skip
        if kind is None:
            continue
        if number in found[kind]:
            other = found[kind][number].name
            raise GemFileError(entry, f"frame {number} has two files ({other} and {entry.name})")
        found[kind][number] = entry
    return found


class ScanFolder:
    """A folder of per-frame scans: its videos, found by walking SUBJECT/EXPRESSION folders.

    Opening lists only the folders (and checks their names); a video's files are listed when
    the video is first asked for. Use as a context manager, like a `GemFile`.

    Raises
    ------
    GemFileError
        one line, when the path is not a folder of scans or an expression folder has a name
        that is not an expression.
    """

    kind = "scans"
    content_id = None  # not a gem3d file: its database's description names it instead

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self._root = self.path.absolute()  # files are found from here, whatever the cwd
        if not self.path.exists():
            raise GemFileError(self.path, "no such file or folder")
        if not self.path.is_dir():
            raise GemFileError(self.path, f"not a folder of scans ({LAYOUT_HINT})")
        self.info = self._read_info()
        self._folders: dict[str, tuple[str, str, Path]] = {}
        self._neutral_folders: dict[str, Path] = {}
        self._videos: dict[str, ScanVideo] = {}
        self._discover()

    def __enter__(self) -> ScanFolder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._videos.clear()

    def __repr__(self) -> str:
        return f"<ScanFolder {self.path} ({len(self._folders)} videos)>"

    def _read_info(self) -> dict[str, Any]:
        path = self._root / FOLDER_FILE
        if not path.exists():
            return {}
        try:
            info = json.loads(path.read_text("utf-8"))
            if not isinstance(info, dict):
                raise ValueError("expected a JSON object")
            if "fps" in info and not 0 < float(info["fps"]) < float("inf"):
                raise ValueError("fps must be positive")
        except (OSError, UnicodeDecodeError, ValueError, TypeError) as exc:
            raise GemFileError(path, f"not a scans description: {first_line(exc)}") from None
        return info

    def _discover(self) -> None:
        subjects = [d for d in sorted(self._root.iterdir()) if d.is_dir() and d.name[0] != "."]
        order = {e: i for i, e in enumerate(EXPRESSIONS)}
        for subject in subjects:
            inner = [d for d in sorted(subject.iterdir()) if d.is_dir() and d.name[0] != "."]
            if not inner:
                continue
            problem = current_schema().id_problem(subject.name)  # the schema's one id grammar
            if problem is not None:
                raise GemFileError(subject, f"a subject folder's name must be an id: {problem}")
            found = []
            for folder in inner:
                if folder.name.casefold() == NEUTRAL_FOLDER.casefold():
                    if subject.name in self._neutral_folders:
                        other = self._neutral_folders[subject.name].name
                        raise GemFileError(folder, f"a second neutral folder (besides {other})")
                    self._neutral_folders[subject.name] = folder
                    continue
                expression = expression_of(folder.name)
                if expression is None:
                    known = ", ".join(EXPRESSION_FOLDERS[e] for e in EXPRESSIONS)
                    raise GemFileError(
                        folder,
                        f"unknown expression folder {folder.name!r} (expected {known}, "
                        f"or {NEUTRAL_FOLDER})",
                    )
                found.append((order[expression], expression, folder))
            if not found and subject.name in self._neutral_folders:
                raise GemFileError(
                    subject, f"a {NEUTRAL_FOLDER} folder but no expression folder beside it"
                )
            for _, expression, folder in sorted(found):
                vid = video_id(subject.name, expression)
                if vid in self._folders:
                    other = self._folders[vid][2].name
                    raise GemFileError(folder, f"a second folder of {expression} (besides {other})")
                self._folders[vid] = (subject.name, expression, folder)
        if not self._folders:
            hint = LAYOUT_HINT
            if any(expression_of(d.name) for d in subjects):
                hint += "; this looks like one subject's folder: give the folder above it"
            raise GemFileError(self.path, f"not a scan layout ({hint})")

    # -- what a build asks of a source -----------------------------------------------------
    @property
    def videos(self) -> list[str]:
        """Video ids, by subject folder, then in the fixed expression order."""
        return list(self._folders)

    @property
    def subjects(self) -> list[str]:
        return list(dict.fromkeys(s for s, _, _ in self._folders.values()))

    @property
    def fps(self) -> float:
        return float(self.info.get("fps", DEFAULT_FPS))

    @property
    def description(self) -> str:
        return str(self.info.get("scanner", "scans"))

    def subject_of(self, vid: str) -> str:
        return self._entry(vid)[0]

    @property
    def neutral_subjects(self) -> list[str]:
        """The subjects with a Neutral folder, in folder order."""
        return list(self._neutral_folders)

    def fingerprint(self) -> str:
        """'sha256:<hex>' of every file the build reads (scans.json and each video's and
        Neutral folder's files: relative name, size, modification time), to tell whether the
        folder changed; its contents are not read (a lab's scans run to hundreds of GB)."""
        h = hashlib.sha256()
        info = self._root / FOLDER_FILE
        files = [info] if info.exists() else []
        neutrals = [self.neutral(s) for s in self.neutral_subjects]
        for v in [self.video(vid) for vid in self.videos] + neutrals:
            files += [p for p in (*v.meshes, *v.textures, *v.landmarks) if p is not None]
            files += [p for p in (v.camera, v.annotation, v.truth) if p is not None]
        for path in sorted(files):
            stat = path.stat()
            name = path.relative_to(self._root).as_posix()
            h.update(f"\0{name}\0{stat.st_size}\0{stat.st_mtime_ns}".encode())
        return "sha256:" + h.hexdigest()

    def _entry(self, vid: str) -> tuple[str, str, Path]:
        if vid not in self._folders:
            raise GemFileError(self.path, f"no video {vid!r} (no such SUBJECT/EXPRESSION folder)")
        return self._folders[vid]

    def video(self, vid: str) -> ScanVideo:
        """One video's files (listed on first use)."""
        if vid not in self._videos:
            self._videos[vid] = self._list(vid)
        return self._videos[vid]

    def neutral(self, subject: str) -> ScanVideo:
        """A subject's Neutral folder's files, listed as a video's (expression "neutral")."""
        if subject not in self._neutral_folders:
            raise GemFileError(self.path, f"subject {subject!r} has no {NEUTRAL_FOLDER} folder")
        key = f"{subject}/{NEUTRAL_FOLDER}"  # never a video id
        if key not in self._videos:
            entry = (subject, "neutral", self._neutral_folders[subject])
            self._videos[key] = self._list(video_id(subject, "neutral"), entry)
        return self._videos[key]

    def _list(self, vid: str, entry: tuple[str, str, Path] | None = None) -> ScanVideo:
        subject, expression, folder = entry or self._entry(vid)
        files = _frame_files(folder)
        meshes = files["mesh"]
        numbers_seen = set(meshes) | set(files["texture"]) | set(files["landmarks"])
        first, last = (min(numbers_seen), max(numbers_seen)) if numbers_seen else (0, -1)
        numbers = tuple(range(first, last + 1))
        camera, annotation = folder / CAMERA_FILE, folder / ANNOTATION_FILE
        layout = (
            "textured" if camera.exists()
            else "landmarks" if files["landmarks"]
            else "registered"
        )  # fmt: skip
        truth = folder / TRUTH_FILE
        return ScanVideo(
            id=vid,
            subject=subject,
            expression=expression,
            folder=folder,
            relative=f"{subject}/{folder.name}",
            layout=layout,
            numbers=numbers,
            meshes=tuple(meshes.get(n) for n in numbers),
            textures=tuple(files["texture"].get(n) for n in numbers),
            landmarks=tuple(files["landmarks"].get(n) for n in numbers),
            camera=camera if camera.exists() else None,
            annotation=annotation if annotation.exists() else None,
            truth=truth if truth.exists() else None,
        )
