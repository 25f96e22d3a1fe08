"""Opening gem3d HDF5 files safely: kind and version checks, and no data from outside the file.

No gem3d writer makes external storage, virtual datasets or external links, so a file that has
them was made by hand (or by an attacker): external storage and virtual datasets reading another
file are refused wherever they point (HDF5 resolves a relative name against prefixes, the
file's folder and, failing those, the working directory), and links are never followed.
"""

from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np

from .errors import GemFileError, Issue, Severity, first_line
from .schema import SPEC_GROUP, Schema, current_schema, parse_version, shipped_schema

# Written files stay readable by the HDF5 1.10 tools (h5ls, h5dump of Debian's hdf5-tools).
LIBVER = ("earliest", "v110")


def open_h5(path: str | os.PathLike, mode: str = "r") -> h5py.File:
    """Open an HDF5 file, turning libhdf5's errors into one clear GemFileError."""
    path = Path(path)
    if not path.exists():
        raise GemFileError(path, "no such file")
    if path.is_dir():
        raise GemFileError(path, "is a folder, not an HDF5 file")
    try:
        if not h5py.is_hdf5(path):
            raise GemFileError(path, "not an HDF5 file")
        return h5py.File(path, mode, libver=LIBVER if mode != "r" else None)
    except OSError as exc:
        raise GemFileError(path, f"cannot open: truncated or corrupt ({first_line(exc)})") from exc


def dtype_matches(spec_dtype: str, dtype: np.dtype) -> bool:
    """Whether an HDF5 dataset's dtype is the schema's `spec_dtype` ('str', 'bool', numpy's)."""
    if spec_dtype == "str":
        return h5py.check_string_dtype(dtype) is not None
    if spec_dtype == "bool":
        return dtype == np.bool_
    return dtype == np.dtype(spec_dtype)


def file_kind(f: h5py.File) -> tuple[str, str]:
    """The (kind, schema version) a file declares; GemFileError if it declares none."""
    kind = f.attrs.get("gem3d_kind")
    version = f.attrs.get("gem3d_schema_version")
    if kind is None or version is None:
        raise GemFileError(f.filename, "not a gem3d file (no gem3d_kind/gem3d_schema_version)", "/")
    try:
        parse_version(version)
    except ValueError as exc:
        raise GemFileError(f.filename, str(exc), "/") from exc
    return str(kind), str(version)


def check_version(filename: str, version: str) -> None:
    """Refuse a file of a newer major schema version, and one that needs migrating."""
    have = parse_version(version)[0]
    ours = current_schema().major
    if have > ours:
        raise GemFileError(
            filename,
            f"written with schema {version}, newer than this gem3d reads (major {ours}); "
            "upgrade gem3d",
            "/",
        )
    if have < ours:
        raise GemFileError(
            filename,
            f"written with schema {version}; migrate it first "
            "(gem3d.dataset.migrate.upgrade, or gem3d curate migrate)",
            "/",
        )


def cached_schema(f: h5py.File) -> Schema:
    """The schema document cached in the file when it was written."""
    _, version = file_kind(f)
    name = f"{SPEC_GROUP}/{version}"
    link = f.get(name, getlink=True)
    if not isinstance(link, h5py.HardLink):
        raise GemFileError(f.filename, "the cached schema document is missing", name)
    try:
        return Schema.from_json(f[name][()].decode("utf-8"))
    except (ValueError, KeyError, TypeError, OSError) as exc:
        raise GemFileError(f.filename, f"cached schema unreadable ({exc})", name) from exc


def file_schema(f: h5py.File) -> tuple[Schema, str | None]:
    """The schema to read and check a file with, and a note when it is not gem3d's own copy.

    The document of the file's version as shipped with gem3d; the copy cached in the file only
    for a version gem3d does not ship (the note says so)."""
    _, version = file_kind(f)
    shipped = shipped_schema(version)
    if shipped is not None:
        return shipped, None
    return cached_schema(f), (
        f"schema {version} is not shipped with this gem3d ({current_schema().version}): "
        "checked against the copy cached in the file"
    )


def _text(name: str | bytes) -> str:
    return name.decode("utf-8", "replace") if isinstance(name, bytes) else str(name)


def foreign_data(ds: h5py.Dataset) -> str | None:
    """Why a dataset's data would be read from another file (None: they are all inside)."""
    if ds.is_virtual:
        others = sorted({_text(s.file_name) for s in ds.virtual_sources()} - {"."})
        if others:
            return f"virtual dataset reads {others[0]!r}"
    external = ds.external
    if external:
        return f"external storage in {_text(external[0][0])!r}"
    return None


def plain_name_problem(name: str) -> str | None:
    """Why `name` is not a plain file name (one that stays in its folder); None if it is."""
    if not name or name in (".", "..") or name != Path(name).name or "\\" in name or "\0" in name:
        return "is not a plain file name in the database's folder"
    return None


def _resolves_outside(folder: Path, name: str) -> bool:
    """Whether HDF5 may open an external link's target outside `folder`: anything but a plain
    name of a file that is there (HDF5 falls back to the working directory otherwise)."""
    if plain_name_problem(name) is not None:
        return True
    target = folder / name
    return target.is_symlink() or not target.is_file()


def link_issues(f: h5py.File) -> list[Issue]:
    """Data from another file = error (never read); links are never followed.

    Virtual datasets reading another file and external storage are errors wherever they point;
    an external link is an error unless it names a file in the same folder (a warning then,
    with soft links: a published database should be one self-contained file)."""
    folder = Path(f.filename).resolve().parent
    issues: list[Issue] = []

    def visit(name: str, link: h5py.HardLink | h5py.SoftLink | h5py.ExternalLink) -> None:
        path = "/" + name
        if isinstance(link, h5py.ExternalLink):
            target = _text(link.filename)
            sev = Severity.ERROR if _resolves_outside(folder, target) else Severity.WARNING
            issues.append(Issue(path, f"external link to {target}:{link.path}", sev))
        elif isinstance(link, h5py.SoftLink):
            issues.append(Issue(path, f"soft link to {link.path}", Severity.WARNING))
        else:
            obj = f.get(name)
            foreign = foreign_data(obj) if isinstance(obj, h5py.Dataset) else None
            if foreign:
                issues.append(Issue(path, f"{foreign}: data outside the file, not read"))

    f.visititems_links(visit)
    return issues


def open_gem3d(
    path: str | os.PathLike, kinds: tuple[str, ...] | None = None, mode: str = "r"
) -> h5py.File:
    """Open a gem3d file of one of `kinds`, checking its version and that it stays in its folder."""
    f = open_h5(path, mode)
    try:
        kind, version = file_kind(f)
        if kinds is not None and kind not in kinds:
            want = " or ".join(repr(k) for k in kinds)
            raise GemFileError(path, f"is a {kind!r} file; this needs a {want} file", "/")
        check_version(str(path), version)
        bad = [i for i in link_issues(f) if i.severity is Severity.ERROR]
        if bad:
            raise GemFileError(
                path, f"refusing to read outside the file: {bad[0].reason}", bad[0].path
            )
    except BaseException:
        f.close()
        raise
    return f
