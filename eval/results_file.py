"""The `results` file: one method's per-frame posteriors on every held-out video of a
protocol, with everything needed to rescore it (schemas/results-1.json)."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

import numpy as np

from gem3d.dataset.atomic import atomic_path
from gem3d.dataset.json_schema import JsonDocumentError, read_checked
from gem3d.dataset.writer import software_version

from .protocols import Protocol

FORMAT = "gem3d-results/1"
SCHEMA = "results-1.json"
DECIMALS = 6  # posteriors are stored to a millionth
STORED_TOLERANCE = 1e-5  # how far a stored posterior's row may be from summing to 1


class ResultsError(ValueError):
    """A results file that cannot be read or does not conform (one line)."""


@dataclass
class Results:
    """A method's run of a protocol."""

    method: dict[str, Any]  # name, parameters (and the class it was loaded from)
    protocol: Protocol
    videos: dict[str, dict[str, Any]]  # id -> fold, subject, posterior (T, 6)
    timing: dict[str, dict[str, float]] = field(default_factory=dict)
    edits: dict[str, Any] | None = None  # mapping, folder, frames fired per video
    toolkit_version: str = field(default_factory=software_version)
    created: str = field(default_factory=lambda: datetime.now(UTC).isoformat(timespec="seconds"))

    @property
    def name(self) -> str:
        return self.method["name"]

    def posterior(self, video_id: str) -> np.ndarray:
        return np.asarray(self.videos[video_id]["posterior"], np.float64)

    def to_dict(self) -> dict[str, Any]:
        videos = {
            vid: {**v, "posterior": np.round(np.asarray(v["posterior"]), DECIMALS).tolist()}
            for vid, v in sorted(self.videos.items())
        }
        return {
            "format": FORMAT,
            "method": self.method,
            "protocol": self.protocol.to_dict(),
            "toolkit_version": self.toolkit_version,
            "created": self.created,
            "timing": self.timing,
            "videos": videos,
            **({"edits": self.edits} if self.edits is not None else {}),
        }


def write_results(path: str | os.PathLike, results: Results) -> None:
    """Write a results file atomically (an existing one is replaced)."""
    with atomic_path(path, overwrite=True) as tmp:
        tmp.write_text(json.dumps(results.to_dict(), separators=(",", ":")) + "\n", "utf-8")


def read_results(path: str | os.PathLike) -> Results:
    """A results file, checked against its schema."""
    try:
        doc = read_checked(path, SCHEMA, "a gem3d results file")
    except JsonDocumentError as exc:
        raise ResultsError(str(exc)) from None
    try:
        protocol = Protocol.from_dict(doc["protocol"])
    except ValueError as exc:
        raise ResultsError(f"{path}: protocol: {exc}") from None
    return Results(
        method=doc["method"],
        protocol=protocol,
        videos=doc["videos"],
        timing=doc.get("timing", {}),
        edits=doc.get("edits"),
        toolkit_version=doc["toolkit_version"],
        created=doc["created"],
    )
