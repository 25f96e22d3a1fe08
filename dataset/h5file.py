"""Opening gem3d HDF5 files safely: kind and version checks, and no links out of the folder."""

from __future__ import annotations

import os
from pathlib import Path

import h5py

from .errors import GemFileError, Issue, Severity
from .schema import SPEC_GROUP, Schema, current_schema, parse_version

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
        raise GemFileError(path, f"cannot open: truncated or corrupt ({_first_line(exc)})") from exc


def _first_line(exc: BaseException) -> str:
    return str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__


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


def link_issues(f: h5py.File) -> list[Issue]:
    """External links, virtual datasets and external storage, outside the file's folder = error.

    Soft and in-folder external links are reported as warnings: a published database should
    be one self-contained file.
    """
    folder = Path(f.filename).resolve().parent
    issues: list[Issue] = []

    def outside(name: str | bytes) -> bool:
        name = name.decode() if isinstance(name, bytes) else name
        target = (folder / name).resolve()
        return folder != target.parent and folder not in target.parents

    def visit(name: str, link: h5py.HardLink | h5py.SoftLink | h5py.ExternalLink) -> None:
        path = "/" + name
        if isinstance(link, h5py.ExternalLink):
            sev = Severity.ERROR if outside(link.filename) else Severity.WARNING
            issues.append(Issue(path, f"external link to {link.filename}:{link.path}", sev))
        elif isinstance(link, h5py.SoftLink):
            issues.append(Issue(path, f"soft link to {link.path}", Severity.WARNING))
        else:
            obj = f.get(name)
            if isinstance(obj, h5py.Dataset):
                if obj.is_virtual:
                    for src in obj.virtual_sources():
                        sev = Severity.ERROR if outside(src.file_name) else Severity.WARNING
                        issues.append(Issue(path, f"virtual dataset reads {src.file_name}", sev))
                for ext in obj.external or ():
                    sev = Severity.ERROR if outside(ext[0]) else Severity.WARNING
                    issues.append(Issue(path, f"external storage in {ext[0]!r}", sev))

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
                path, f"refusing to follow out of the folder: {bad[0].reason}", bad[0].path
            )
    except BaseException:
        f.close()
        raise
    return f
