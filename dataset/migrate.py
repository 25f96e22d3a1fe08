"""Schema migrations: a registry of functions that rewrite a file of an older version.

A migration for major version M takes the old file (open, read-only) and a `FileWriter` of the
current schema and copies what it keeps, converted. `upgrade` applies it atomically.

A minor version only adds (a member, an enum value such as 1.4.0's frame reason
`implausible_landmarks` or 1.5.0's neutral source `neutral_scan`), so a file of an older minor
version of the current major stays readable and valid against its own shipped schema; its
migration (`MINOR_MIGRATIONS`, by the version it starts from) copies it whole into a file of
the current version, with the current schema cached and a new content id.
"""

from __future__ import annotations

import os
from collections.abc import Callable

import h5py

from .curate import copy_tree
from .errors import GemFileError
from .h5file import file_kind, open_h5
from .schema import current_schema, parse_version
from .writer import FileWriter, create

Migration = Callable[[h5py.File, FileWriter], None]
MIGRATIONS: dict[int, Migration] = {}


def copy_whole(old: h5py.File, out: FileWriter) -> None:
    """A minor version's migration: everything as it is (the newer minor only adds)."""
    copy_tree(old, out.h5)


#: Minor versions of the current major a file migrates from (each to the current version).
MINOR_MIGRATIONS: dict[str, Migration] = {
    "1.3.0": copy_whole,  # 1.4.0 adds the frame reason implausible_landmarks (10)
    "1.4.0": copy_whole,  # 1.5.0 adds the neutral source neutral_scan
}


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
        if major == target and version in MINOR_MIGRATIONS:
            with create(dst, kind) as out:
                MINOR_MIGRATIONS[version](f, out)
            return out.content_id
        if major >= target:
            raise GemFileError(src, f"already at schema {version}; nothing to migrate", "/")
        if major not in MIGRATIONS or major + 1 != target:
            raise GemFileError(
                src, f"no migration from schema {version} to {current_schema().version}", "/"
            )
        with create(dst, kind) as out:
            MIGRATIONS[major](f, out)
        return out.content_id
