"""What a build's shards were made from, so that `--resume` finishes only that same build.

The shards folder holds `build.json`, written (atomically) before the first shard: the source
(its path as given, for messages, and its identity: a captures file's content id, a scans
folder's fingerprint) and every parameter that changes what a shard holds: the
registration, its parameters, the hand annotations (a digest of the folder's files), whether
the subjects start from their consensus neutrals, and the gem3d version. A resume whose
record differs is refused with one line naming the recorded and the current value; shards
without a record (an older gem3d, or not a build's) are not resumed either. Worker count,
scheduler and --keep-shards change nothing in the result and are not recorded.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from gem3d.dataset.atomic import atomic_path
from gem3d.dataset.errors import GemFileError
from gem3d.dataset.writer import software_version

FILE = "build.json"
SHORT = 19  # characters of an id shown in messages: "sha256:" and 12 hex digits
DIGEST = re.compile(r"sha256:[0-9a-f]{13,}")


@dataclass(frozen=True)
class BuildRecord:
    """A build's source and the parameters its shards depend on (values as text)."""

    source: str  # the source's path as given (for messages)
    source_id: str  # content id of a captures file, fingerprint of a scans folder
    parameters: dict[str, str] = field(default_factory=dict)  # in a fixed order

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=1)

    @classmethod
    def from_json(cls, text: str) -> BuildRecord:
        data = json.loads(text)
        if not isinstance(data, dict) or not isinstance(data.get("parameters"), dict):
            raise ValueError("expected a JSON object with source, source_id and parameters")
        return cls(str(data["source"]), str(data["source_id"]), dict(data["parameters"]))


def registration_name(register: Any) -> str:
    """A registration by its function's qualified name ("default" for the source's own);
    a `functools.partial` by the function it wraps."""
    if register is None:
        return "default"
    while isinstance(register, functools.partial):
        register = register.func
    module = getattr(register, "__module__", None) or type(register).__module__
    name = getattr(register, "__qualname__", None) or type(register).__qualname__
    return f"{module}.{name}"


def folder_digest(folder: str | os.PathLike) -> str:
    """sha256 of a folder's visible files (relative names and contents), as 'sha256:<hex>'."""
    root = Path(folder)
    h = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        relative = path.relative_to(root)
        if any(part.startswith(".") for part in relative.parts):
            continue
        h.update(f"\0{relative.as_posix()}\0".encode())
        h.update(hashlib.sha256(path.read_bytes()).digest())
    return "sha256:" + h.hexdigest()


def record_of(
    source_path: str | os.PathLike,
    source_id: str,
    *,
    register: Any,
    params: Any,
    annotations: str | os.PathLike | None,
    consensus: bool,
) -> BuildRecord:
    """The record of a build about to run (`consensus`: whether the subjects' consensus
    neutrals are fitted, as the build decided)."""
    notes = "none" if annotations is None else f"{annotations} ({folder_digest(annotations)})"
    return BuildRecord(
        source=str(source_path),
        source_id=source_id,
        parameters={
            "registration": registration_name(register),
            "registration parameters": "defaults" if params is None else repr(params),
            "annotations": notes,
            "consensus": "on" if consensus else "off",
            "gem3d version": software_version(),
        },
    )


def write_record(folder: Path, record: BuildRecord) -> None:
    """Write `build.json` into the shards folder (atomically)."""
    with atomic_path(folder / FILE, overwrite=True) as tmp:
        tmp.write_text(record.to_json(), "utf-8")


def read_record(folder: Path) -> BuildRecord | None:
    """The shards folder's record, None when it has none; GemFileError if it is unreadable."""
    path = folder / FILE
    if not path.exists():
        return None
    try:
        return BuildRecord.from_json(path.read_text("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, KeyError) as exc:
        raise GemFileError(path, f"not a build record ({exc}): remove {folder}") from None


def _short(value: str) -> str:
    """A value with its sha256 ids cut to their first digits, for a message."""
    return DIGEST.sub(lambda m: m.group(0)[:SHORT], value)


def check_resume(folder: Path, current: BuildRecord) -> None:
    """Refuse (GemFileError, one line) to resume shards made from another source or with
    other parameters than `current`, naming the recorded and the current value."""
    recorded = read_record(folder)
    if recorded is None:
        raise GemFileError(
            folder,
            "these shards do not record the source and parameters they were built from "
            f"(an older gem3d): remove {folder} and build again",
        )
    if recorded.source_id != current.source_id and recorded.source == current.source:
        raise GemFileError(
            folder,
            f"{current.source} has changed since these shards were built from it "
            f"({_short(recorded.source_id)} then, {_short(current.source_id)} now): "
            f"remove {folder} and build again",
        )
    if recorded.source_id != current.source_id:
        raise GemFileError(
            folder,
            f"shards of a build of {recorded.source} ({_short(recorded.source_id)}), not of "
            f"{current.source} ({_short(current.source_id)}): resume with that source, or "
            f"remove {folder}",
        )
    for name, value in current.parameters.items():
        then = recorded.parameters.get(name, "unrecorded")
        if then != value:
            raise GemFileError(
                folder,
                f"shards built with {name} {_short(then)}, not {_short(value)}: resume "
                f"with the same options, or remove {folder}",
            )
