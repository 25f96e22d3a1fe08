"""Validation of a gem3d file against the schema of its version as shipped with gem3d.

The copy of the schema cached in the file is used only for a version gem3d does not ship (an
issue says so), or when asked (`against="cached"`). `validate` returns a list of `Issue`
objects (HDF5 path, reason, severity) and raises only on API misuse. It reads every chunk of
every dataset (unless `check_data=False`), so HDF5's fletcher32 checksums catch changed bytes,
and recomputes the content id (`check_id`), so data edited after writing are caught too. Data
stored outside the file are never read. `validate_isolated` runs it in a child process so
that a crash inside libhdf5 on a hostile file becomes an issue, not a dead process.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from dataclasses import dataclass, field

import h5py
import numpy as np

from .content_id import compute_content_id
from .errors import GemFileError, Issue, Severity
from .h5file import (
    cached_schema,
    dtype_matches,
    file_kind,
    file_schema,
    foreign_data,
    link_issues,
    open_h5,
)
from .schema import (
    SPEC_GROUP,
    AttributeSpec,
    DatasetSpec,
    GroupSpec,
    Schema,
    current_schema,
    is_wildcard,
    parse_version,
)

AGAINST = ("shipped", "cached", "current")
SLAB_BYTES = 64 << 20


def _err(path: str, reason: str) -> Issue:
    return Issue(path, reason, Severity.ERROR)


def _warn(path: str, reason: str) -> Issue:
    return Issue(path, reason, Severity.WARNING)


def _unstored(ds: h5py.Dataset) -> str | None:
    """Why part of a dataset's data is not in the file (None: all of it is). Writers store
    every chunk; a chunk never stored reads as fill values, so a truncated file or a damaged
    shape (rows by the billion) would otherwise be scanned as data."""
    if ds.is_virtual:  # its data are in other files (checked as links)
        return None
    if ds.chunks is not None:
        expected = math.prod(-(-n // c) for n, c in zip(ds.shape, ds.chunks, strict=True))
        stored = ds.id.get_num_chunks()
        if stored < expected:
            return f"only {stored} of its {expected} chunks are stored (truncated or damaged)"
    elif ds.id.get_storage_size() < ds.nbytes:
        return f"only {ds.id.get_storage_size()} of its {ds.nbytes} bytes are stored"
    return None


def _join(path: str, name: str) -> str:
    return f"{path.rstrip('/')}/{name}"


def _is_str(value: object) -> bool:
    return isinstance(value, str | bytes | np.str_ | np.bytes_)


@dataclass
class _Validator:
    f: h5py.File
    schema: Schema
    kind: str
    check_data: bool
    issues: list[Issue] = field(default_factory=list)
    dims: dict[tuple[str, str | None], tuple[int, str]] = field(default_factory=dict)
    index_checks: list[tuple[str, tuple[str, str | None], int, int]] = field(default_factory=list)

    def run(self) -> list[Issue]:
        self.issues += link_issues(self.f)
        self.group(self.schema.root, self.f, "/", {})
        for path, key, lo, hi in self.index_checks:
            if key not in self.dims:
                self.issues.append(_err(path, f"indexes dimension {key[0]}, which nothing defines"))
            elif lo < 0 or hi >= self.dims[key][0]:
                n = self.dims[key][0]
                self.issues.append(_err(path, f"index out of range [0, {n}): min {lo}, max {hi}"))
        return self.issues

    # -- structure -------------------------------------------------------------------------
    def group(self, spec: GroupSpec, grp: h5py.Group, path: str, scope: dict[str, str]) -> None:
        self.attributes(spec.attributes, grp.attrs, path)
        names = set()
        for name in grp:
            names.add(name)
            member_path = _join(path, name)
            try:
                link = grp.get(name, getlink=True)
                if not isinstance(link, h5py.HardLink):
                    continue  # reported by link_issues, never followed
                obj = grp.get(name)
            except (OSError, KeyError, RuntimeError, ValueError) as exc:
                self.issues.append(_err(member_path, f"unreadable object ({exc})"))
                continue
            mspec = spec.member(name)
            if mspec is None:
                self.issues.append(_warn(member_path, "not in the schema"))
                continue
            if not mspec.applies_to(self.kind):
                self.issues.append(_warn(member_path, f"not part of a {self.kind!r} file"))
                continue
            inner = dict(scope)
            if is_wildcard(mspec.name):
                problem = self.schema.id_problem(name)
                if problem is not None:
                    self.issues.append(_err(member_path, f"bad id: {problem}"))
                inner[mspec.name[1:-1]] = name
            if isinstance(mspec, GroupSpec):
                if not isinstance(obj, h5py.Group):
                    self.issues.append(_err(member_path, "is a dataset, expected a group"))
                else:
                    self.group(mspec, obj, member_path, inner)
            elif not isinstance(obj, h5py.Dataset):
                self.issues.append(_err(member_path, "is a group, expected a dataset"))
            else:
                self.dataset(mspec, obj, member_path, inner)
        for mspec in (*spec.datasets, *spec.groups):
            if is_wildcard(mspec.name) or mspec.name in names:
                continue
            if mspec.is_required(self.kind, grp.attrs):
                what = "group" if isinstance(mspec, GroupSpec) else "dataset"
                self.issues.append(_err(_join(path, mspec.name), f"missing required {what}"))

    def attributes(
        self, specs: tuple[AttributeSpec, ...], attrs: h5py.AttributeManager, path: str
    ) -> None:
        known = {s.name: s for s in specs}
        try:
            present = list(attrs)
        except (OSError, RuntimeError, KeyError) as exc:
            self.issues.append(_err(path, f"attributes unreadable ({exc})"))
            return
        for name in present:
            where = f"{path}@{name}"
            spec = known.get(name)
            if spec is None:
                self.issues.append(_warn(where, "attribute not in the schema"))
                continue
            try:
                value = attrs[name]
            except (OSError, RuntimeError, KeyError, TypeError) as exc:
                self.issues.append(_err(where, f"attribute unreadable ({exc})"))
                continue
            self.attribute(spec, value, where)
        for spec in specs:
            if spec.name not in present and spec.is_required(self.kind, attrs):
                self.issues.append(_err(f"{path}@{spec.name}", "missing required attribute"))

    def attribute(self, spec: AttributeSpec, value: object, where: str) -> None:
        values: list = []
        if spec.shape is not None:
            arr = np.asarray(value)
            if arr.ndim != len(spec.shape):
                self.issues.append(_err(where, f"rank {arr.ndim}, expected {len(spec.shape)}"))
                return
            values = list(arr.ravel())
        else:
            if isinstance(value, np.ndarray) and value.ndim > 0:
                self.issues.append(_err(where, "an array, expected a scalar"))
                return
            values = [value]
        for v in values:
            if not self.scalar_ok(spec.dtype, v):
                self.issues.append(_err(where, f"value {v!r} is not of type {spec.dtype}"))
                return
        texts = [v.decode() if isinstance(v, bytes | np.bytes_) else str(v) for v in values]
        if spec.enum is not None:
            for text in texts:
                if text not in spec.enum:
                    self.issues.append(
                        _err(
                            where,
                            f"unknown value {text!r} (expected one of {', '.join(spec.enum)})",
                        )
                    )
        if spec.ref is not None:
            self.references(spec.ref, texts, where)

    @staticmethod
    def scalar_ok(dtype: str, v: object) -> bool:
        if dtype == "str":
            return _is_str(v)
        if dtype == "bool":
            return isinstance(v, bool | np.bool_)
        if dtype.startswith("int") or dtype.startswith("uint"):
            return isinstance(v, int | np.integer) and not isinstance(v, bool | np.bool_)
        if dtype.startswith("float"):
            return isinstance(v, float | np.floating | int | np.integer) and not isinstance(
                v, bool | np.bool_
            )
        return True

    def references(self, ref: str, texts: list[str], where: str) -> None:
        target = self.f.get(ref)
        members = set(target.keys()) if isinstance(target, h5py.Group) else set()
        for text in sorted(set(texts) - members):
            self.issues.append(_err(where, f"refers to {text!r}, which is not in {ref}"))

    # -- datasets --------------------------------------------------------------------------
    def bind(self, dim: str, value: int, path: str, scope: dict[str, str]) -> None:
        spec = self.schema.dimensions.get(dim)
        if spec is None:
            self.issues.append(_err(path, f"schema names an unknown dimension {dim!r}"))
            return
        key = (dim, None if spec.scope == "file" else scope.get(spec.scope, path))
        if key in self.dims:
            have, where = self.dims[key]
            if have != value:
                self.issues.append(
                    _err(path, f"dimension {dim} = {value} here but {have} at {where}")
                )
        else:
            self.dims[key] = (value, path)

    def dim_key(self, dim: str, path: str, scope: dict[str, str]) -> tuple[str, str | None]:
        spec = self.schema.dimensions[dim]
        return (dim, None if spec.scope == "file" else scope.get(spec.scope, path))

    def dataset(
        self, spec: DatasetSpec, ds: h5py.Dataset, path: str, scope: dict[str, str]
    ) -> None:
        self.attributes(spec.attributes, ds.attrs, path)
        if not dtype_matches(spec.dtype, ds.dtype):
            self.issues.append(_err(path, f"dtype {ds.dtype}, expected {spec.dtype}"))
            return
        shape = ds.shape or ()
        if len(shape) != len(spec.shape):
            want = "[" + ", ".join(str(s) for s in spec.shape) + "]"
            self.issues.append(_err(path, f"shape {shape}, expected {want}"))
            return
        for n, dim in zip(shape, spec.shape, strict=True):
            if isinstance(dim, int):
                if n != dim:
                    self.issues.append(
                        _err(path, f"shape {shape}: a dimension is {n}, expected {dim}")
                    )
            elif dim.endswith("+1"):
                self.bind(dim[:-2], n - 1, path, scope)
            elif dim != "*":
                self.bind(dim, n, path, scope)
        if spec.storage.fletcher32 and ds.chunks is not None and not ds.fletcher32:
            self.issues.append(_warn(path, "stored without the fletcher32 checksum"))
        if foreign_data(ds):  # reported by link_issues; its data are never read
            return
        strings = spec.dtype == "str"
        if strings and spec.ref is not None:
            texts = [
                v.decode() if isinstance(v, bytes) else str(v) for v in np.asarray(ds[()]).ravel()
            ]
            self.references(spec.ref, texts, path)
        if self.check_data or spec.offsets_of or spec.index_into:
            self.data(spec, ds, path, scope)

    def data(self, spec: DatasetSpec, ds: h5py.Dataset, path: str, scope: dict[str, str]) -> None:
        if ds.size == 0:
            if spec.offsets_of:
                self.issues.append(_err(path, "offsets are empty, expected T+1 values"))
            return
        if ds.ndim == 0:
            try:
                ds[()]
            except (OSError, RuntimeError) as exc:
                self.issues.append(_err(path, f"data unreadable ({exc})"))
            return
        missing = _unstored(ds)
        if missing:  # reading it would scan fill values (a damaged shape: for hours)
            self.issues.append(_err(path, missing))
            return
        row = max(1, ds.dtype.itemsize * int(np.prod(ds.shape[1:], dtype=np.int64)))
        step = max(1, SLAB_BYTES // row)
        lo, hi, prev = None, None, None
        for start in range(0, ds.shape[0], step):
            try:
                block = ds[start : start + step]
            except (OSError, RuntimeError) as exc:
                self.issues.append(
                    _err(path, f"data unreadable: checksum mismatch or corrupt chunk ({exc})")
                )
                return
            if spec.finite and block.dtype.kind == "f" and not np.isfinite(block).all():
                first = start + int(np.argwhere(~np.isfinite(block))[0][0])
                self.issues.append(_err(path, f"contains NaN or inf (first at index {first})"))
                return
            if block.dtype.kind in "iu" and block.size:
                lo = int(block.min()) if lo is None else min(lo, int(block.min()))
                hi = int(block.max()) if hi is None else max(hi, int(block.max()))
            if spec.offsets_of is not None:
                flat = block.ravel()
                if prev is not None and flat[0] < prev or np.any(np.diff(flat) < 0):
                    self.issues.append(_err(path, "offsets decrease"))
                    return
                prev = int(flat[-1])
        if spec.enum is not None and hi is not None and (lo < 0 or hi >= len(spec.enum)):
            self.issues.append(_err(path, f"code {hi} outside the {len(spec.enum)} known codes"))
        if spec.index_into is not None and lo is not None:
            self.index_checks.append((path, self.dim_key(spec.index_into, path, scope), lo, hi))
        if spec.offsets_of is not None:
            first = int(ds[0])
            target = ds.parent.get(spec.offsets_of)
            n = target.shape[0] if isinstance(target, h5py.Dataset) and target.ndim else None
            if first != 0:
                self.issues.append(_err(path, f"offsets start at {first}, expected 0"))
            if n is not None and prev != n:
                self.issues.append(
                    _err(path, f"offsets end at {prev}, but {spec.offsets_of} has {n} rows")
                )


def _schema_for(f: h5py.File, against: str, issues: list[Issue]) -> Schema:
    """The schema to check `f` against; issues note a fallback (shipped -> cached -> current)."""
    if against == "current":
        return current_schema()
    try:
        if against == "shipped":
            schema, note = file_schema(f)
            if note:
                issues.append(_warn(f"{SPEC_GROUP}/{file_kind(f)[1]}", note))
            return schema
        return cached_schema(f)
    except GemFileError as exc:
        issues.append(_err(exc.path or "/", exc.reason + "; checked against the current schema"))
        return current_schema()


def _content_id_issues(f: h5py.File, schema: Schema) -> list[Issue]:
    """The stored content id against the one the file's data give now."""
    stored = f.attrs.get("content_id")
    if stored is None:
        return []  # a missing required attribute: reported by the structure check
    stored = stored.decode() if isinstance(stored, bytes) else str(stored)
    try:
        now = compute_content_id(f, schema)
    except (OSError, RuntimeError, KeyError, ValueError, TypeError) as exc:
        return [_err("/@content_id", f"content id not recomputed: data unreadable ({exc})")]
    if now == stored:
        return []
    return [
        _err(
            "/@content_id",
            f"stored {stored}, but the data give {now}: the file changed after it was written",
        )
    ]


def validate(
    path: str | os.PathLike,
    *,
    against: str = "shipped",
    check_data: bool = True,
    check_id: bool = False,
) -> list[Issue]:
    """Check a file against the shipped schema of its version ('shipped'), its cached copy
    ('cached') or this gem3d's ('current'); with `check_id`, recompute its content id too.

    Returns every issue found; an empty list means the file is valid.
    """
    if against not in AGAINST:
        raise ValueError(f"against must be one of {', '.join(AGAINST)}, not {against!r}")
    try:
        f = open_h5(path)
    except GemFileError as exc:
        return [_err("/", exc.reason)]
    with f:
        try:
            kind, version = file_kind(f)
        except GemFileError as exc:
            return [_err("/", exc.reason)]
        issues: list[Issue] = []
        current = current_schema()
        if parse_version(version)[0] > current.major:
            issues.append(
                _err(
                    "/", f"schema {version} is newer than this gem3d reads (major {current.major})"
                )
            )
        schema = _schema_for(f, against, issues)
        if kind not in schema.kinds:
            return [*issues, _err("/@gem3d_kind", f"unknown file kind {kind!r}")]
        try:
            issues += _Validator(f, schema, kind, check_data).run()
        except (OSError, RuntimeError, KeyError, ValueError, TypeError) as exc:
            issues.append(_err("/", f"file unreadable ({type(exc).__name__}: {exc})"))
        if check_id and not any(i.severity is Severity.ERROR for i in issues):
            issues += _content_id_issues(f, schema)
        return issues


def validate_isolated(
    path: str | os.PathLike,
    *,
    against: str = "shipped",
    check_data: bool = True,
    check_id: bool = False,
    timeout: float = 600,
) -> list[Issue]:
    """`validate` in a child process: a libhdf5 crash or hang becomes an issue."""
    child = "import sys; from gem3d.dataset.validate import _main; _main(sys.argv[1:])"
    cmd = [sys.executable, "-c", child, os.fspath(path), against]
    if not check_data:
        cmd.append("--no-data")
    if check_id:
        cmd.append("--check-id")
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        return [_err("/", f"validation did not finish within {timeout:.0f} s")]
    if proc.returncode != 0:
        why = f"signal {-proc.returncode}" if proc.returncode < 0 else f"exit {proc.returncode}"
        tail = proc.stderr.strip().splitlines()[-1:] if proc.stderr.strip() else []
        return [
            _err("/", f"the HDF5 library crashed reading the file ({why}) {' '.join(tail)}".strip())
        ]
    return [Issue(d["path"], d["reason"], Severity(d["severity"])) for d in json.loads(proc.stdout)]


def _main(argv: list[str]) -> None:
    path, against = argv[0], argv[1]
    issues = validate(
        path, against=against, check_data="--no-data" not in argv, check_id="--check-id" in argv
    )
    sys.stdout.write(json.dumps([i.to_dict() for i in issues]))
