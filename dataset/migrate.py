"""Schema migrations: a registry of functions that rewrite a file of an older major version.

A migration for major version M takes the old file (open, read-only) and a `FileWriter` of the
current schema and copies what it keeps, converted. `upgrade` applies it atomically.
"""

from __future__ import annotations

import os
from collections.abc import Callable

import h5py

from .errors import GemFileError
from .h5file import file_kind, open_h5
from .schema import current_schema, parse_version
from .writer import FileWriter, create

Migration = Callable[[h5py.File, FileWriter], None]
MIGRATIONS: dict[int, Migration] = {}


def register(from_major: int) -> Callable[[Migration], Migration]:
    """Decorator: register the migration from schema major version `from_major` to the next."""

    def decorate(fn: Migration) -> Migration:
        MIGRATIONS[from_major] = fn
        return fn

    return decorate


def upgrade(src: str | os.PathLike, dst: str | os.PathLike) -> str:
    """Write `src`, migrated to the current schema, to `dst`; returns the new content id."""
    with open_h5(src) as f:
        kind, version = file_kind(f)
        major = parse_version(version)[0]
        target = current_schema().major
        if major >= target:
            raise GemFileError(src, f"already at schema {version}; nothing to migrate", "/")
        if major not in MIGRATIONS or major + 1 != target:
            raise GemFileError(
                src, f"no migration from schema {version} to {current_schema().version}", "/"
            )
        with create(dst, kind) as out:
            MIGRATIONS[major](f, out)
        return out.content_id
