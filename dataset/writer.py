"""Writing gem3d files: datasets laid out as the schema says, videos streamed frame by frame.

A `FileWriter` writes into a temporary file beside the destination and renames it into place
only when closed without error, after writing the cached schema and the content id. On any
failure (an exception, a full disk, an interrupt) the temporary file is removed and the error
names the destination; a file whose write failed is never closed (see `h5failures`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from . import atomic, h5failures
from .content_id import compute_content_id
from .errors import GemFileError
from .h5file import LIBVER
from .schema import EXPRESSIONS, SPEC_GROUP, DatasetSpec, current_schema

CHUNK_BYTES = 64 << 10
STR = h5py.string_dtype()


def software_version() -> str:
    try:
        return metadata.version("gem3d")
    except metadata.PackageNotFoundError:
        return "unknown"


def attr_value(value: Any) -> Any:
    """A Python value as the HDF5 attribute the schema expects (str, int64, float64, bool)."""
    if isinstance(value, bool | np.bool_):
        return np.bool_(value)
    if isinstance(value, int | np.integer):
        return np.int64(value)
    if isinstance(value, float | np.floating):
        return np.float64(value)
    if isinstance(value, list | tuple) or (
        isinstance(value, np.ndarray) and value.dtype.kind in "OUS"
    ):
        return np.array([str(v) for v in value], dtype=STR)
    return value


def set_attrs(obj: h5py.Group | h5py.Dataset, attrs: Mapping[str, Any]) -> None:
    for name, value in attrs.items():
        if value is not None:
            obj.attrs[name] = attr_value(value)


def dataset_spec(path: str) -> DatasetSpec | None:
    found = current_schema().lookup(path)
    if found is None or not isinstance(found[0][-1], DatasetSpec):
        return None
    return found[0][-1]


def growable(spec: DatasetSpec | None) -> bool:
    """Datasets whose leading dimension grows with the video (T, N) are resizable."""
    if spec is None or not spec.shape or not isinstance(spec.shape[0], str):
        return False
    dim = current_schema().dimensions.get(spec.shape[0].removesuffix("+1"))
    return dim is not None and dim.scope == "video"


def create_dataset(
    parent: h5py.Group, name: str, data: Any = None, *, shape: tuple | None = None
) -> h5py.Dataset:
    """Create `parent/name` with the dtype and storage the schema gives that path.

    `data=None` with `shape` makes an empty growable dataset for streaming.
    """
    path = f"{parent.name.rstrip('/')}/{name}"
    if name in parent:
        raise GemFileError(parent.file.filename, "already exists", path)
    spec = dataset_spec(path)
    if spec is not None and spec.dtype == "str":
        values = np.asarray(data, dtype=object)
        arr = np.array([str(v) for v in values.ravel()], dtype=object).reshape(values.shape)
        return parent.create_dataset(name, data=arr, dtype=STR)
    dtype = np.dtype(spec.dtype) if spec is not None else None
    arr = None if data is None else np.asarray(data, dtype=dtype)
    full = arr.shape if arr is not None else tuple(shape)
    kwargs: dict[str, Any] = {}
    if spec is not None and spec.storage.chunk != "none" and len(full) >= 1 and all(full[1:]):
        row = max(1, (dtype or arr.dtype).itemsize * int(np.prod(full[1:], dtype=np.int64)))
        heavy = spec.storage.chunk == "frame" and row >= CHUNK_BYTES // 4
        rows = 1 if heavy else max(1, CHUNK_BYTES // row)  # heavy arrays: one frame per chunk
        if growable(spec):
            kwargs["maxshape"] = (None, *full[1:])
        else:
            rows = min(rows, max(full[0], 1))
        kwargs["chunks"] = (rows, *full[1:])
        kwargs["fletcher32"] = spec.storage.fletcher32
        if spec.storage.compression == "gzip":
            kwargs.update(compression="gzip", compression_opts=4, shuffle=True)
    if arr is None:
        return parent.create_dataset(name, shape=full, dtype=dtype, **kwargs)
    return parent.create_dataset(name, data=arr, **kwargs)


class VideoWriter:
    """Streams one video into its group, frame by frame, without holding it in memory."""

    def __init__(self, group: h5py.Group) -> None:
        self.group = group
        self.filename = group.file.filename
        self.n_frames = 0
        self._rows: dict[str, h5py.Dataset] = {}  # open handles: reopening flushes a chunk

    @property
    def id(self) -> str:
        return self.group.name.rsplit("/", 1)[-1]

    def append(self, frame: Mapping[str, Any]) -> None:
        """Add one frame: keys are paths inside the video ('texture', 'pose/rotation', ...).

        A ragged group ('range') takes a mapping of its row arrays ({'points': (n, 3), ...});
        its offsets are kept by the writer.
        """
        for key, value in frame.items():
            if isinstance(value, Mapping):
                self._append_ragged(key, value)
            else:
                self._append_row(key, np.asarray(value))
        self.n_frames += 1
        h5failures.check(self.filename)  # a full disk h5py could only print: stop here

    def _append_row(self, key: str, value: np.ndarray) -> None:
        ds = self._rows.get(key) or self.group.get(key)
        if ds is None:
            parent, name = self._parent(key)
            ds = create_dataset(parent, name, shape=(0, *value.shape))
        self._rows[key] = ds
        if ds.shape[0] != self.n_frames:
            raise ValueError(
                f"{ds.name}: has {ds.shape[0]} frames, appending frame {self.n_frames}"
            )
        ds.resize(self.n_frames + 1, axis=0)
        ds[self.n_frames] = value

    def _append_ragged(self, key: str, rows: Mapping[str, Any]) -> None:
        group = self.group.require_group(key)
        if "offsets" not in group:
            create_dataset(group, "offsets", np.zeros(1, dtype=np.int64))
        offsets = group["offsets"]
        start = int(offsets[-1])
        n = None
        for name, value in rows.items():
            value = np.asarray(value)
            n = value.shape[0] if n is None else n
            if value.shape[0] != n:
                raise ValueError(f"{group.name}: ragged rows of unequal length")
            ds = group.get(name) or create_dataset(group, name, shape=(0, *value.shape[1:]))
            if ds.shape[0] != start:
                raise ValueError(f"{ds.name}: has {ds.shape[0]} rows, offsets say {start}")
            ds.resize(start + n, axis=0)
            ds[start:] = value
        offsets.resize(offsets.shape[0] + 1, axis=0)
        offsets[-1] = start + (n or 0)

    def _parent(self, key: str) -> tuple[h5py.Group, str]:
        head, _, name = key.rpartition("/")
        return (self.group.require_group(head) if head else self.group), name

    def write(self, key: str, data: Any, **attrs: Any) -> h5py.Dataset:
        """Write a whole array inside the video (e.g. 'labels/intensity')."""
        parent, name = self._parent(key)
        ds = create_dataset(parent, name, data)
        set_attrs(ds, attrs)
        h5failures.check(self.filename)
        return ds

    def set_attrs(self, key: str = "", **attrs: Any) -> None:
        set_attrs(self.group.require_group(key) if key else self.group, attrs)


class FileWriter:
    """Writes one gem3d file of a given kind; use as a context manager.

    Nothing appears at `path` until the writer closes without error.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        kind: str,
        *,
        overwrite: bool = False,
        description: str | None = None,
    ) -> None:
        schema = current_schema()
        if kind not in schema.kinds:
            raise ValueError(f"unknown file kind {kind!r} (one of {', '.join(schema.kinds)})")
        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise GemFileError(self.path, "already exists (choose another output or remove it)")
        self.kind, self.description = kind, description
        self.tmp = atomic.reserve(self.path)
        try:
            self.h5 = h5py.File(self.tmp, "w", libver=LIBVER)
        except BaseException as exc:
            atomic.discard(self.tmp)
            if isinstance(exc, OSError):
                raise atomic.output_error(self.path, exc) from None
            raise
        self.content_id: str | None = None
        self._videos: list[VideoWriter] = []  # their open datasets, kept with a failed file

    # -- lifecycle -------------------------------------------------------------------------
    def __enter__(self) -> FileWriter:
        return self

    def __exit__(self, exc_type: object, exc: BaseException | None, tb: object) -> None:
        if exc is None:
            self.close()
            return
        self.abort(exc)
        if self._is_output_failure(exc):
            raise atomic.output_error(self.path, exc) from None

    def _is_output_failure(self, exc: BaseException) -> bool:
        """Whether `exc` is a failure to write this file (not, say, a bad input)."""
        return isinstance(exc, OSError | RuntimeError) and (
            h5failures.is_write_failure(exc)
            or h5failures.failure(self.tmp) is not None
            or atomic.concerns(exc, self.tmp)
        )

    def abort(self, exc: BaseException | None = None) -> None:
        """Drop everything written; the destination stays as it was.

        The HDF5 file is closed only if no write to it failed: after a failed write HDF5
        crashes closing it, so it is kept open (never flushed) and its temporary removed.
        """
        try:
            sound = h5failures.failure(self.tmp) is None and not (
                exc is not None and h5failures.is_write_failure(exc)
            )
            if self.h5.id.valid:
                if sound:
                    try:
                        self.h5.close()
                    except Exception:  # closing failed: HDF5's state is unknown, keep it
                        h5failures.keep(self)
                else:
                    h5failures.keep(self)
        finally:
            atomic.discard(self.tmp)

    def close(self) -> str:
        """Finish the file (root attributes, cached schema, content id), move it into place."""
        try:
            h5failures.check(self.tmp)
            schema = current_schema()
            set_attrs(
                self.h5,
                {
                    "gem3d_kind": self.kind,
                    "gem3d_schema_version": schema.version,
                    "gem3d_version": software_version(),
                    "created": datetime.now(UTC).isoformat(timespec="seconds"),
                    "description": self.description,
                },
            )
            spec_name = f"{SPEC_GROUP}/{schema.version}"
            if spec_name not in self.h5:
                self.h5.require_group(SPEC_GROUP).create_dataset(
                    schema.version, data=schema.to_json(), dtype=STR
                )
            self.content_id = compute_content_id(self.h5, schema)
            self.h5.attrs["content_id"] = self.content_id
            self.h5.close()
            h5failures.check(self.tmp)
        except BaseException as exc:
            self.abort(exc)
            if self._is_output_failure(exc):
                raise atomic.output_error(self.path, exc) from None
            raise
        atomic.publish(self.tmp, self.path)
        return self.content_id

    # -- generic ---------------------------------------------------------------------------
    def write(self, path: str, data: Any, **attrs: Any) -> h5py.Dataset:
        """Write an array at an absolute path, laid out as the schema says."""
        head, _, name = path.rpartition("/")
        ds = create_dataset(self.h5.require_group(head or "/"), name, data)
        set_attrs(ds, attrs)
        h5failures.check(self.tmp)
        return ds

    def set_attrs(self, path: str, **attrs: Any) -> None:
        set_attrs(self.h5.require_group(path), attrs)

    def write_tree(self, path: str, arrays: Mapping[str, Any]) -> None:
        """Write nested mappings of arrays under `path` (e.g. a model or a calibration)."""
        for name, value in arrays.items():
            if isinstance(value, Mapping):
                self.write_tree(f"{path}/{name}", value)
            else:
                self.write(f"{path}/{name}", value)

    def _new_group(self, path: str, what: str) -> h5py.Group:
        if path in self.h5:
            raise GemFileError(self.path, f"duplicate {what} id", path)
        return self.h5.require_group(path)

    # -- the pieces of a file ----------------------------------------------------------------
    def set_model(self, model: Mapping[str, Any], *, name: str) -> None:
        """The generic model: {'coarse': {...}, 'dense': {...}, 'correspondence': ..., ...}."""
        self._new_group("/model", "model")
        self.write_tree("/model", model)
        self.set_attrs("/model", name=name)

    def add_session(
        self,
        session_id: str,
        calibration: Mapping[str, Any],
        *,
        date: str,
        rig: str,
        simulated: bool,
        code: Mapping[str, Any],
        field_rows: str = "field f row r = frame row 2r+f",
        description: str | None = None,
    ) -> None:
        """A capture session with its rig calibration (camera, projector, transform, code)."""
        path = f"/sessions/{session_id}"
        self._new_group(path, "session")
        self.write_tree(f"{path}/calibration", calibration)
        self.set_attrs(path, date=date, rig=rig, simulated=simulated, description=description)
        self.set_attrs(f"{path}/calibration/code", **code)
        self.set_attrs(f"{path}/calibration/camera", field_rows=field_rows)

    def add_subject(self, subject_id: str, **attrs: Any) -> h5py.Group:
        group = self._new_group(f"/subjects/{subject_id}", "subject")
        set_attrs(group, attrs)
        return group

    def add_video(
        self,
        video_id: str,
        *,
        subject: str,
        expression: str | None,
        kind: str = "basic",
        fps: float = 30.0,
        **attrs: Any,
    ) -> VideoWriter:
        """A new video of `subject`; stream its frames with `VideoWriter.append`."""
        if f"/subjects/{subject}" not in self.h5:
            raise GemFileError(
                self.path, f"unknown subject {subject!r}; add it first", f"/videos/{video_id}"
            )
        if expression is not None and expression not in EXPRESSIONS:
            raise GemFileError(
                self.path,
                f"unknown expression name {expression!r} (one of {', '.join(EXPRESSIONS)})",
                f"/videos/{video_id}",
            )
        group = self._new_group(f"/videos/{video_id}", "video")
        set_attrs(
            group,
            {"subject": subject, "expression": expression, "kind": kind, "fps": float(fps)} | attrs,
        )
        self._videos.append(VideoWriter(group))
        return self._videos[-1]

    def add_split(
        self, name: str, split_type: str, folds: Mapping[str, tuple], **attrs: Any
    ) -> None:
        """A named split: folds maps a fold name to (train subject ids, test subject ids)."""
        path = f"/splits/{name}"
        self._new_group(path, "split")
        self.h5.require_group("/splits")
        for fold, (train, test) in folds.items():
            self.write(f"{path}/{fold}/train", list(train))
            self.write(f"{path}/{fold}/test", list(test))
        self.set_attrs(path, type=split_type, **attrs)

    def require_splits(self) -> None:
        self.h5.require_group("/splits")


def create(
    path: str | os.PathLike, kind: str, *, overwrite: bool = False, description: str | None = None
) -> FileWriter:
    """Start writing a gem3d file of `kind` ('subjects', 'captures', 'database')."""
    return FileWriter(path, kind, overwrite=overwrite, description=description)
