"""Content id: a sha256 of a file's data arrays and meaningful attributes.

Creation times, software versions, the cached schema and evaluation-only ground truth are left
out (the schema marks them `identity: false`), so rebuilding the same data gives the same id,
and protocols and results can refer to a database by it. The id does not depend on chunking,
compression or the order objects were written in.
"""

from __future__ import annotations

import hashlib
import json

import h5py
import numpy as np

from .h5file import file_schema
from .schema import Schema

SLAB_BYTES = 64 << 20


def _canonical(value: object) -> bytes:
    if isinstance(value, bytes):
        value = value.decode("utf-8", "replace")
    if isinstance(value, np.ndarray):
        value = [_plain(v) for v in value.tolist()]
    return json.dumps(_plain(value), sort_keys=True).encode()


def _plain(value: object) -> object:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    return value


def _hash_dataset(h: hashlib._Hash, ds: h5py.Dataset) -> None:
    h.update(f"{ds.dtype.str if ds.dtype.kind != 'O' else 'str'}{ds.shape}".encode())
    if ds.shape is None or ds.size == 0:
        return
    if ds.ndim == 0:
        h.update(_canonical(ds[()]))
        return
    row = max(1, ds.dtype.itemsize * int(np.prod(ds.shape[1:], dtype=np.int64)))
    step = max(1, SLAB_BYTES // row)
    strings = h5py.check_string_dtype(ds.dtype) is not None
    for start in range(0, ds.shape[0], step):
        block = ds[start : start + step]
        if strings:
            for item in np.asarray(block).ravel():
                text = item if isinstance(item, bytes) else str(item).encode()
                h.update(len(text).to_bytes(8, "little") + text)
        else:
            h.update(np.ascontiguousarray(block).tobytes())


def compute_content_id(f: h5py.File, schema: Schema | None = None) -> str:
    """The content id of an open gem3d file, as 'sha256:<hex>' (by default with the schema of
    its version as shipped with gem3d: an edited cached copy cannot hide a member)."""
    schema = schema or file_schema(f)[0]
    h = hashlib.sha256()
    paths: list[str] = []
    f.visit(lambda name: paths.append(name))
    for path in sorted(["", *paths]):
        full = "/" + path
        if not schema.in_identity(full):
            continue
        obj = f[full]
        h.update(f"\0{full}\0{'D' if isinstance(obj, h5py.Dataset) else 'G'}".encode())
        for name in sorted(obj.attrs):
            spec = schema.attribute(full, name)
            if spec is not None and not spec.identity:
                continue
            h.update(f"@{name}=".encode() + _canonical(obj.attrs[name]))
        if isinstance(obj, h5py.Dataset):
            _hash_dataset(h, obj)
    return "sha256:" + h.hexdigest()
