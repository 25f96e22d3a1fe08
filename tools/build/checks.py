"""A build's checks of what it reads and writes: its source before any work, and the
database before it is renamed into place.

A captures file is checked by the validator (`gem3d.dataset.validate`), all of it, before the
first video: structure, dtypes and shapes against the schema (a missing or mistyped raw-fields
dataset), every chunk read through its checksum (damaged or truncated raw fields), and the
values the schema says are finite, among them all the build reads or copies (calibration,
first-frame annotation, ground truth). That is one read of the file at disk speed, far less
than registering a single video. A scans folder's per-video files are checked by its source
(`gem3d.tools.capture.scans.check_video`).

The database is assembled into a hidden temporary file beside the output, validated in full
there and renamed into place only when valid (`validated_output`): a database that would
fail `gem3d validate` never appears at the output.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from gem3d.dataset.errors import GemFileError, Issue, Severity
from gem3d.dataset.validate import validate


def errors_of(path: str | os.PathLike) -> list[Issue]:
    """The validator's errors for a file (warnings left out: they do not fail `validate`)."""
    return [issue for issue in validate(path) if issue.severity == Severity.ERROR]


def _more(issues: list[Issue], hint: str = "") -> str:
    """ " (and N more problems[HINT])" after the first of `issues`, or nothing."""
    extra = len(issues) - 1
    return f" (and {extra} more problem{'s' if extra > 1 else ''}{hint})" if extra > 0 else ""


def check_captures(path: str | os.PathLike, given: set[str] = frozenset()) -> None:
    """Refuse a captures file that fails validation: GemFileError, one line naming the file,
    the HDF5 path of its first problem and what it is. Groups at the paths `given` may be
    missing (the build is given them otherwise, e.g. annotations from a folder)."""
    issues = [
        i for i in errors_of(path) if not (i.path in given and i.reason.startswith("missing"))
    ]
    if issues:
        first = issues[0]
        more = _more(issues, ": gem3d validate lists all")
        raise GemFileError(path, f"{first.reason}; nothing built{more}", first.path)


def staging_path(output: Path) -> Path:
    """A fresh hidden temporary path beside `output` (`.NAME.<random>.partial`)."""
    return output.with_name(f".{output.name}.{secrets.token_hex(6)}.partial")


@contextmanager
def validated_output(output: Path, shards: Path) -> Iterator[Path]:
    """Yield a temporary path to write the database to; when the block ends, validate it and
    rename it onto `output` if valid, else raise GemFileError (one line naming the output and
    the HDF5 path; the shards are kept). The temporary file is removed on every failure."""
    staging = staging_path(output)
    try:
        yield staging
        issues = errors_of(staging)
        if issues:
            first = issues[0]
            raise GemFileError(
                output,
                f"the assembled database would fail validation ({first.reason}{_more(issues)}); "
                f"not written, the shards are kept in {shards}",
                first.path,
            )
        if output.exists():  # made meanwhile by someone else: never replaced
            raise GemFileError(output, "already exists (choose another output or remove it)")
        os.replace(staging, output)
    finally:
        staging.unlink(missing_ok=True)
