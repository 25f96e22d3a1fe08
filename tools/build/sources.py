"""Where a build's videos come from: a `captures` file or a folder of per-frame scans.

A source is opened by path (`open_source`) in the building process, to plan and to assemble,
and in every worker, to register one video. It answers what the build needs besides the
registration itself: the videos and their frame counts, the subjects, the sessions to copy,
the provenance to record, and what the registration is handed (`handle`: the open `GemFile`
of a captures file, the `ScanFolder` of a scans folder).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Protocol

import h5py
import numpy as np

from gem3d.dataset.errors import GemFileError
from gem3d.dataset.reader import GemFile
from gem3d.dataset.writer import STR
from gem3d.tools.capture.scans import (
    ScanFolder,
    check_first_frame,
    check_video,
    read_camera,
    subject_sex,
)
from gem3d.tools.face.topology import generic_model

from .checks import check_captures


class Source(Protocol):
    """What a build reads from its input (see the module docstring)."""

    kind: str  # "captures" or "scans"
    path: Path
    handle: Any  # what the registration takes as its first argument

    @property
    def videos(self) -> list[str]: ...

    @property
    def subjects(self) -> list[str]: ...

    @property
    def sessions(self) -> list[str]: ...

    @property
    def neutral_subjects(self) -> list[str]: ...  # subjects with neutral scans of their own

    def n_frames(self, video_id: str) -> int: ...

    def subject_of(self, video_id: str) -> str: ...

    def sex(self, subject: str) -> str: ...

    def copy_session(self, session: str, group: h5py.Group) -> None: ...

    def provenance(self, output: Path) -> dict[str, Any]: ...

    def check(self, params: Any = None, annotated: set[str] = frozenset()) -> None: ...

    def identity(self) -> str: ...

    def close(self) -> None: ...

    def __enter__(self) -> Source: ...

    def __exit__(self, *exc: object) -> None: ...


class _Closing:
    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class CapturesSource(_Closing):
    """A captures file (structured-light raw fields, `gem3d capture simulate`)."""

    kind = "captures"

    def __init__(self, f: GemFile) -> None:
        self.handle, self.path = f, Path(f.path)

    @property
    def videos(self) -> list[str]:
        return list(self.handle.videos)

    @property
    def subjects(self) -> list[str]:
        return list(self.handle.subjects)

    @property
    def sessions(self) -> list[str]:
        return list(self.handle.sessions)

    @property
    def neutral_subjects(self) -> list[str]:
        return []  # captures hold videos only

    def n_frames(self, video_id: str) -> int:
        return self.handle.video(video_id).n_frames

    def subject_of(self, video_id: str) -> str:
        return self.handle.video(video_id).subject

    def sex(self, subject: str) -> str:
        node = self.handle.subjects.get(subject)
        return (node.attrs.get("sex") if node is not None else None) or "unknown"

    def copy_session(self, session: str, group: h5py.Group) -> None:
        self.handle.h5.copy(self.handle.h5[f"sessions/{session}"], group, name=session)

    def provenance(self, output: Path) -> dict[str, Any]:
        """source_ids (the captures and the files they were made from), and the raw
        companion when the captures sit beside the database."""
        cid = self.handle.content_id
        if not cid:
            return {}
        sources = [cid, *self.handle.attrs.get("source_ids", [])]
        out: dict[str, Any] = {"source_ids": np.array(sources, dtype=STR)}
        if os.path.abspath(self.path.parent) == os.path.abspath(Path(output).parent):
            out |= {"raw_companion": self.path.name, "raw_companion_id": cid}
        return out

    def check(self, params: Any = None, annotated: set[str] = frozenset()) -> None:
        """Refuse, before any work, a captures file that fails validation (structure,
        dtypes, checksums, finite values: `gem3d.tools.build.checks`); GemFileError, one line
        naming the file and the HDF5 path. The `annotated` videos' first-frame annotation
        may be missing: an annotations folder gives it."""
        check_captures(self.path, {f"/videos/{v}/annotation" for v in annotated})

    def identity(self) -> str:
        """The captures file's content id (what a database records in source_ids)."""
        cid = self.handle.content_id
        if not cid:
            raise GemFileError(self.path, "has no content id (not written by gem3d?)", "/")
        return str(cid)

    def close(self) -> None:
        self.handle.close()


class ScansSource(_Closing):
    """A folder of per-frame scans of another scanner (`gem3d.tools.capture.scans`)."""

    kind = "scans"

    def __init__(self, folder: ScanFolder) -> None:
        self.handle, self.path = folder, folder.path

    @property
    def videos(self) -> list[str]:
        return self.handle.videos

    @property
    def subjects(self) -> list[str]:
        return self.handle.subjects

    @property
    def sessions(self) -> list[str]:
        return []  # scanned videos have no capture session

    @property
    def neutral_subjects(self) -> list[str]:
        """The subjects with a Neutral folder (`gem3d.tools.build.neutral_scans`)."""
        return self.handle.neutral_subjects

    def n_frames(self, video_id: str) -> int:
        return self.handle.video(video_id).n_frames

    def subject_of(self, video_id: str) -> str:
        return self.handle.subject_of(video_id)

    def sex(self, subject: str) -> str:
        return subject_sex(subject)

    def copy_session(self, session: str, group: h5py.Group) -> None:
        raise GemFileError(self.path, f"a scans folder has no capture session {session!r}")

    def provenance(self, output: Path) -> dict[str, Any]:
        return {}  # a folder has no content id; the database's description names it

    def identity(self) -> str:
        """The folder's fingerprint (`ScanFolder.fingerprint`: names, sizes, times)."""
        return self.handle.fingerprint()

    def check(self, params: Any = None, annotated: set[str] = frozenset()) -> None:
        """Refuse, before any work, a video or Neutral folder whose own files are damaged or
        hold non-finite values (`gem3d.tools.capture.scans.check_video`: camera, annotation,
        ground truth), textured ones whose cameras differ in image size: a database's texture
        images share one size (the schema's Hf x Wf), and a first video whose first scan or
        landmarks are not in mm once read with `params`' units and landmark convention
        (`check_first_frame`; every frame is checked again as it is registered).
        GemFileError, one line naming the file."""
        names = generic_model().feature_names
        first: tuple[tuple[int, int], str] | None = None
        units, landmarks = getattr(params, "units", None), getattr(params, "landmarks", "auto")
        folders = [self.handle.video(vid) for vid in self.videos]
        folders += [self.handle.neutral(s) for s in self.neutral_subjects]
        for n, video in enumerate(folders):
            check_video(video, names)
            if n == 0:
                check_first_frame(video, names, units, landmarks)
            if video.camera is None:
                continue
            k = read_camera(video.camera).intrinsics
            size = (k.width, k.height)
            if first is None:
                first = size, video.relative
            elif size != first[0]:
                (w, h), where = first
                raise GemFileError(
                    video.camera,
                    f"images of {k.width}x{k.height} px, but {where}/camera.json has {w}x{h}: "
                    "a database holds images of one size (build these videos into separate "
                    "databases)",
                )

    def close(self) -> None:
        self.handle.close()


def open_source(path: str | os.PathLike) -> CapturesSource | ScansSource:
    """The source at `path`: a folder of scans, or a captures file."""
    path = Path(path)
    if path.is_dir():
        return ScansSource(ScanFolder(path))
    if not path.exists():
        raise GemFileError(path, "no such file or folder (expected a captures file or scans)")
    return CapturesSource(GemFile(path, ("captures",)))


def as_source(obj: Any) -> CapturesSource | ScansSource:
    """A source for an open captures `GemFile`, a `ScanFolder` or a source."""
    if isinstance(obj, GemFile):
        return CapturesSource(obj)
    if isinstance(obj, ScanFolder):
        return ScansSource(obj)
    return obj
