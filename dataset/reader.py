"""Reading gem3d files lazily: the file as a mapping, a video's arrays as sliceable arrays.

Nothing is read until indexed: `db["videos/S01_anger"]["coarse"][10:20]` reads ten frames.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import h5py
import numpy as np

from .errors import GemFileError
from .h5file import dtype_matches, file_kind, file_schema, open_gem3d
from .schema import DatasetSpec

if TYPE_CHECKING:
    import pandas as pd


def _decode(value: Any) -> Any:
    if isinstance(value, bytes | np.bytes_):
        return value.decode("utf-8")
    if isinstance(value, np.ndarray) and value.dtype.kind in "OS":
        return [_decode(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        return value.item()
    return value


class LazyArray:
    """A dataset read only where sliced; checksum failures become GemFileError."""

    def __init__(self, ds: h5py.Dataset) -> None:
        self._ds = ds
        self._strings = h5py.check_string_dtype(ds.dtype) is not None

    shape = property(lambda self: self._ds.shape)
    dtype = property(lambda self: self._ds.dtype)
    ndim = property(lambda self: self._ds.ndim)
    name = property(lambda self: self._ds.name)

    def __len__(self) -> int:
        return self._ds.shape[0] if self._ds.ndim else 1

    def __getitem__(self, key: Any) -> Any:
        try:
            data = self._ds.asstr()[key] if self._strings else self._ds[key]
        except OSError as exc:
            raise GemFileError(
                self._ds.file.filename,
                f"unreadable data: checksum mismatch or corrupt ({exc})",
                self._ds.name,
            ) from exc
        return data

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        data = np.asarray(self[()])
        return data.astype(dtype) if dtype is not None else data

    def read(self) -> np.ndarray:
        return np.asarray(self[()])

    def __repr__(self) -> str:
        return f"<LazyArray {self.name} shape={self.shape} dtype={self.dtype}>"


class Node(Mapping):
    """A group of a gem3d file: members by name, attributes decoded to Python values."""

    def __init__(self, group: h5py.Group) -> None:
        self._g = group

    @property
    def id(self) -> str:
        return self._g.name.rsplit("/", 1)[-1]

    @property
    def path(self) -> str:
        return self._g.name

    @property
    def attrs(self) -> dict[str, Any]:
        return {k: _decode(v) for k, v in self._g.attrs.items()}

    def __getitem__(self, key: str) -> Any:
        link = self._g.get(key, getlink=True)
        if link is None:
            raise KeyError(f"{self._g.name.rstrip('/')}/{key}")
        if not isinstance(link, h5py.HardLink):
            raise GemFileError(
                self._g.file.filename, "refusing to follow a link", f"{self._g.name}/{key}"
            )
        obj = self._g[key]
        if isinstance(obj, h5py.Dataset):
            return LazyArray(obj)
        return Node(obj)

    def __iter__(self) -> Iterator[str]:
        return iter(self._g)

    def __len__(self) -> int:
        return len(self._g)

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self._g.name} ({len(self)} members)>"

    def array(self, key: str) -> np.ndarray:
        return self[key].read()


class Video(Node):
    """One video: per-frame arrays sliceable lazily, and `frame(t)` for everything at t."""

    @property
    def n_frames(self) -> int:
        for key in ("coarse", "texture", "raw_fields", "labels/intensity"):
            if key in self._g:
                return int(self._g[key].shape[0])
        return 0

    @property
    def subject(self) -> str:
        return self.attrs["subject"]

    @property
    def expression(self) -> str | None:
        return self.attrs.get("expression")

    def range(self, t: int) -> dict[str, np.ndarray]:
        """Range data of frame t: {'points': (n, 3), 'pixels': (n, 2)} (no 'pixels' where the
        range group is ``no_camera``: a scanned video's scans without a camera)."""
        offsets = self["range/offsets"]
        start, stop = (int(x) for x in offsets[t : t + 2])
        names = [n for n in ("points", "pixels") if n in self._g["range"]]
        return {name: self[f"range/{name}"][start:stop] for name in names}

    def frame(self, t: int, *, ground_truth: bool = False) -> dict[str, Any]:
        """Every per-frame value of frame t, keyed by path inside the video."""
        n = self.n_frames
        if not -n <= t < n:
            raise GemFileError(self._g.file.filename, f"no frame {t} (video has {n})", self._g.name)
        t = t % n
        out: dict[str, Any] = {}

        def visit(name: str, obj: Any) -> None:
            if not isinstance(obj, h5py.Dataset) or name.startswith("range/"):
                return
            if name.startswith("ground_truth/") and not ground_truth:
                return
            if obj.ndim and obj.shape[0] == n:
                out[name] = LazyArray(obj)[t]

        self._g.visititems(visit)
        if "range" in self._g:
            out["range"] = self.range(t)
        return out


class GemFile(Mapping):
    """An open gem3d file of any kind, as a read-only mapping of its top-level members.

    `f["subjects/S01"]` is a `Node`, `f["videos/V"]` a `Video`; `f.subjects` and `f.videos`
    map ids to them. Use as a context manager or call `close()`.
    """

    def __init__(self, path: str | os.PathLike, kinds: tuple[str, ...] | None = None) -> None:
        self.path = Path(path)
        self._f = open_gem3d(path, kinds)
        self.kind, self.schema_version = file_kind(self._f)

    def __enter__(self) -> GemFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._f.id.valid:
            self._f.close()

    @property
    def h5(self) -> h5py.File:
        """The underlying h5py file, for code that needs HDF5 directly."""
        return self._f

    @property
    def attrs(self) -> dict[str, Any]:
        return {k: _decode(v) for k, v in self._f.attrs.items()}

    @property
    def content_id(self) -> str | None:
        return self.attrs.get("content_id")

    def __getitem__(self, key: str) -> Any:
        key = key.strip("/")
        parts = key.split("/")
        if len(parts) == 2 and parts[0] == "videos" and parts[1] in self._group("videos"):
            return Video(self._f[key])
        return Node(self._f)[key]

    def __iter__(self) -> Iterator[str]:
        return (k for k in self._f if k != "specifications")

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def _group(self, name: str) -> h5py.Group:
        g = self._f.get(name)
        return g if isinstance(g, h5py.Group) else {}

    @property
    def subjects(self) -> dict[str, Node]:
        return {k: Node(v) for k, v in self._group("subjects").items()}

    @property
    def videos(self) -> dict[str, Video]:
        return {k: Video(v) for k, v in self._group("videos").items()}

    @property
    def sessions(self) -> dict[str, Node]:
        return {k: Node(v) for k, v in self._group("sessions").items()}

    def checked(self, path: str, index: Any = (), *, finite: bool = False) -> np.ndarray:
        """Dataset `path` (or `index` of it) read and checked against the schema of the file's
        version: present, of its dtype and rank, and finite where the schema (or `finite`)
        asks. Whatever fails is a GemFileError naming this file and the HDF5 path, so a
        damaged input is never taken for a problem of the output written from it."""
        full = "/" + path.strip("/")
        link = self._f.get(full, getlink=True)
        if link is None:
            raise GemFileError(self.path, "missing dataset", full)
        if not isinstance(link, h5py.HardLink):
            raise GemFileError(self.path, "refusing to follow a link", full)
        ds = self._f[full]
        if not isinstance(ds, h5py.Dataset):
            raise GemFileError(self.path, "is a group, expected a dataset", full)
        found = file_schema(self._f)[0].lookup(full)
        spec = found[0][-1] if found else None
        if isinstance(spec, DatasetSpec):
            _check_layout(self.path, full, ds, spec)
            finite = finite or spec.finite
        try:
            data = np.asarray(LazyArray(ds)[index])
        except (IndexError, ValueError) as exc:
            raise GemFileError(self.path, f"no item {index!r} ({exc})", full) from None
        if finite and data.dtype.kind == "f" and not np.isfinite(data).all():
            at = f" at frame {index}" if isinstance(index, int) else ""
            raise GemFileError(self.path, f"contains NaN or inf{at}", full)
        return data

    def video(self, video_id: str) -> Video:
        if video_id not in self._group("videos"):
            raise GemFileError(self.path, f"no video {video_id!r}", "/videos")
        return Video(self._f[f"videos/{video_id}"])

    def videos_frame(self) -> pd.DataFrame:
        """One row per video with its metadata, frame counts and validity."""
        import pandas as pd  # only here: keeps the validator's child process light

        rows = []
        for vid, video in self.videos.items():
            a = video.attrs
            row = {
                "video": vid,
                "subject": a.get("subject"),
                "session": a.get("session"),
                "expression": a.get("expression"),
                "kind": a.get("kind"),
                "style": a.get("style"),
                "fps": a.get("fps"),
                "frames": video.n_frames,
            }
            if "flags/valid" in video._g:
                row["valid_frames"] = int(np.count_nonzero(video["flags/valid"][()]))
            rows.append(row)
        columns = ["video", "subject", "session", "expression", "kind", "style", "fps", "frames"]
        return pd.DataFrame(
            rows, columns=columns + (["valid_frames"] if rows and "valid_frames" in rows[0] else [])
        )


def _check_layout(file: Path, path: str, ds: h5py.Dataset, spec: DatasetSpec) -> None:
    """A dataset's dtype and shape against its spec (fixed sizes; named ones are not bound)."""
    if not dtype_matches(spec.dtype, ds.dtype):
        raise GemFileError(file, f"dtype {ds.dtype}, expected {spec.dtype}", path)
    shape = ds.shape or ()
    fixed = [d if isinstance(d, int) else None for d in spec.shape]
    wrong = len(shape) != len(fixed) or any(
        d is not None and n != d for n, d in zip(shape, fixed, strict=True)
    )
    if wrong:
        want = "(" + ", ".join(str(d) for d in spec.shape) + ")"
        raise GemFileError(file, f"shape {shape}, expected {want}", path)


def open_file(path: str | os.PathLike, kinds: tuple[str, ...] | None = None) -> GemFile:
    """Open a gem3d file for reading, optionally requiring one of `kinds`."""
    return GemFile(path, kinds)
