"""A lab's hand annotations of its captures, kept beside them in one folder.

Layout::

    ANNOTATIONS/
      S01_anger.json      a captured video's first-frame feature points, by hand: the scans'
                          annotation.json format (``{"frame": 0, "source": "hand", "points":
                          {"right_eye_outer": [x, y], ...}}``, field-0 pixels of frame 0); it
                          takes the place of the captures' own annotation group
      S01.obj | S01.ply   a subject's neutral coarse mesh fitted by hand (the paper fits the
                          first frame by hand): the generic model's coarse topology in its
                          vertex order, mm, in any rigid frame; registration starts every video
                          of the subject from it instead of the generic model
      population/NAME.obj|.ply
                          neutral coarse meshes of other faces (a lab's earlier hand fits or
                          registered neutrals), each in any rigid frame: registration learns
                          its neutral shape model from them (`shape_model`) instead of from
                          the synthetic population

Files of other names are ignored. Every file is read and checked when the folder is opened,
so a bad one stops a build before any work.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gem3d.dataset.errors import GemFileError
from gem3d.dataset.reader import GemFile
from gem3d.dataset.schema import current_schema
from gem3d.tools.capture.scan_writers import write_annotation, write_scan_mesh
from gem3d.tools.capture.scans import ScanUnreadable, read_annotation, read_mesh
from gem3d.tools.face.topology import FaceModel, generic_model

from .shape_model import ShapeModel, learn_shape_model

VIDEO_SUFFIX = ".json"
NEUTRAL_SUFFIXES = (".obj", ".ply")
POPULATION = "population"  # subfolder of neutral meshes the shape model is learned from


@dataclass
class Annotations:
    """Hand annotations: first-frame feature points (L, 2) by video, neutral coarse meshes
    (V, 3) by subject, neutral meshes of a population by name (none by default), and the
    folder they were read from; `neutral_scans` and `consensus` hold no hand work but the
    neutrals a build fitted from the subjects' Neutral scans folders
    (`gem3d.tools.build.neutral_scans`: by subject, the coarse mesh its videos start from and
    the one their derived intensity is measured against) and agreed on from each subject's
    videos (`gem3d.tools.build.consensus`), used in that order where a subject has no
    hand-fitted one."""

    feature_points: dict[str, np.ndarray] = field(default_factory=dict)
    neutrals: dict[str, np.ndarray] = field(default_factory=dict)
    population: dict[str, np.ndarray] = field(default_factory=dict)
    path: Path | None = None
    consensus: dict[str, np.ndarray] = field(default_factory=dict)
    neutral_scans: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)

    def neutral_of(self, subject: str) -> tuple[np.ndarray | None, str]:
        """The neutral coarse mesh a subject's videos start from, with its `neutral_source`:
        fitted by hand ("annotated"), else fitted from the subject's Neutral scans
        ("neutral_scan"), else agreed by its videos ("consensus"), else none (each video
        starts from its own first frame: "first_frame")."""
        if subject in self.neutrals:
            return self.neutrals[subject], "annotated"
        if subject in self.neutral_scans:
            return self.neutral_scans[subject][0], "neutral_scan"
        if subject in self.consensus:
            return self.consensus[subject], "consensus"
        return None, "first_frame"

    def shape_model(self, n_modes: int) -> ShapeModel | None:
        """The neutral shape model learned from the population (None without one): at most
        `n_modes` modes, the meshes rigidly aligned first."""
        if not self.population:
            return None
        self._check_population()
        return learn_shape_model(np.stack(list(self.population.values())), n_modes, align=True)

    def _check_population(self) -> None:
        if len(self.population) == 1:
            raise GemFileError(
                Path(self.path or ".") / POPULATION, "a shape model needs 2 or more meshes"
            )

    @classmethod
    def read(cls, path: str | os.PathLike, model: FaceModel | None = None) -> Annotations:
        """Read and check every annotation file of a folder (see the module docstring)."""
        path, model = Path(path), model or generic_model()
        if not path.is_dir():
            raise GemFileError(path, "is not an annotations folder")
        out = cls(path=path)
        for file in sorted(path.iterdir()):
            suffix = file.suffix.lower()
            if suffix in (VIDEO_SUFFIX, *NEUTRAL_SUFFIXES):  # named by a video or subject id
                problem = current_schema().id_problem(file.stem)
                if problem is not None:
                    raise GemFileError(file, f"an annotation file is named by an id: {problem}")
            if suffix == VIDEO_SUFFIX:
                out.feature_points[file.stem] = _first_frame_points(file, model)
            elif suffix in NEUTRAL_SUFFIXES:
                if file.stem in out.neutrals:
                    raise GemFileError(file, f"a second neutral mesh of subject {file.stem!r}")
                out.neutrals[file.stem] = _neutral_mesh(file, model)
        if (path / POPULATION).is_dir():
            out.population = {
                file.stem: _neutral_mesh(file, model)
                for file in sorted((path / POPULATION).iterdir())
                if file.suffix.lower() in NEUTRAL_SUFFIXES
            }
        return out

    def check(self, videos: Iterable[str], subjects: Iterable[str], kind: str) -> None:
        """Refuse annotations of videos or subjects the source does not have (a typo would
        otherwise go unnoticed), feature points for scans (they carry their own), and a
        population too small to learn a shape model from."""
        self._check_population()
        if self.feature_points and kind != "captures":
            name = next(iter(self.feature_points))
            raise GemFileError(
                Path(self.path or ".") / f"{name}{VIDEO_SUFFIX}",
                "scans carry their first-frame points in their own folder (annotation.json)",
            )
        for name, known, what in (
            (self.feature_points, set(videos), "video"),
            (self.neutrals, set(subjects), "subject"),
        ):
            unknown = sorted(set(name) - known)
            if unknown:
                raise GemFileError(
                    self.path or Path("."), f"annotates no {what} of the source: {unknown[0]}"
                )


def _first_frame_points(path: Path, model: FaceModel) -> np.ndarray:
    frame, points, _ = read_annotation(path, model.feature_names)
    if frame != 0:
        raise GemFileError(path, f"annotates frame {frame}: tracking starts at frame 0")
    return points


def _neutral_mesh(path: Path, model: FaceModel) -> np.ndarray:
    try:
        vertices, _ = read_mesh(path, faces=False)
    except ScanUnreadable as exc:
        raise GemFileError(path, str(exc)) from None
    if vertices.shape != model.coarse_vertices.shape:
        raise GemFileError(
            path,
            f"has {len(vertices)} vertices; a neutral coarse mesh has the generic model's "
            f"{len(model.coarse_vertices)}, in its order",
        )
    return vertices


def first_frame_annotation(f: GemFile, video_id: str, model: FaceModel) -> np.ndarray:
    """The captures' first-frame feature points of a video (L, 2), in the model's order."""
    video = f.video(video_id)
    if "annotation/feature_points" not in video:
        raise GemFileError(
            f.path, "no first-frame annotation of the feature points", f"/videos/{video_id}"
        )
    names = list(video["annotation/names"][()])
    if not set(model.feature_names) <= set(names):
        raise GemFileError(
            f.path,
            "annotation does not name the model's 22 feature points",
            f"/videos/{video_id}/annotation",
        )
    order = [names.index(n) for n in model.feature_names]
    return video["annotation/feature_points"][()][order].astype(np.float64)


def annotations_in(
    f: GemFile, model: FaceModel | None = None
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """What a file holds that an annotations folder can: first-frame points (L, 2) by video
    and neutral coarse meshes (V, 3) by subject. Captures: each video's annotation; a
    database: each captured video's frame-0 tracked points (where all are found) and each
    subject's neutral (head frame), to correct by hand and build again; subjects: the
    generator's neutrals, a perfect hand fit (to measure what one would give)."""
    model = model or generic_model()
    points: dict[str, np.ndarray] = {}
    neutrals: dict[str, np.ndarray] = {}
    for video_id in f.videos:
        video = f.video(video_id)
        if f.kind == "captures":
            points[video_id] = first_frame_annotation(f, video_id, model)
        elif f.kind == "database" and not video.attrs.get("scanned") and "feature_points" in video:
            first = np.asarray(video["feature_points"][0], np.float64)
            if np.isfinite(first).all():
                points[video_id] = first
    if f.kind in ("database", "subjects"):
        neutrals = {s: f[f"subjects/{s}/neutral/coarse"].read() for s in f.subjects}
    return points, neutrals


def write_annotations(
    folder: str | os.PathLike,
    feature_points: dict[str, np.ndarray],
    neutrals: dict[str, np.ndarray],
    model: FaceModel | None = None,
) -> list[Path]:
    """Write an annotations folder: first-frame points (L, 2) by video (model order), neutral
    coarse meshes (V, 3) by subject (as OBJ, with the model's quads), each file atomically."""
    model = model or generic_model()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = [
        write_annotation(folder / f"{v}{VIDEO_SUFFIX}", model.feature_names, p, 0, "hand")
        for v, p in feature_points.items()
    ]
    written += [
        write_scan_mesh(folder / f"{s}.obj", np.asarray(V, np.float64), model.coarse_faces)
        for s, V in neutrals.items()
    ]
    return written
