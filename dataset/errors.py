"""Errors and validation issues: every bad input ends as one clear line naming file and path."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from enum import StrEnum


class GemFileError(Exception):
    """A file can't be used as asked: wrong kind, corrupt, missing item, bad value.

    Raised by the library on bad input; the CLI prints it as one line and exits non-zero.
    """

    def __init__(self, file: str, reason: str, path: str | None = None) -> None:
        self.file, self.reason, self.path = str(file), reason, path
        where = f"{self.file}:{path}" if path else self.file
        super().__init__(f"{where}: {reason}")

    def __reduce__(self) -> tuple:
        """Pickled by its parts, so that one raised in a build's worker reaches the parent."""
        return type(self), (self.file, self.reason, self.path)


def first_line(exc: BaseException) -> str:
    """An exception's message as one line (its first), or its type's name when it has none."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


class Severity(StrEnum):
    ERROR = "error"
    WARNING = "warning"


@dataclass(frozen=True)
class Issue:
    """One finding of the validator: where (HDF5 path), what, and how bad."""

    path: str
    reason: str
    severity: Severity = Severity.ERROR

    def __str__(self) -> str:
        return f"{self.severity}: {self.path}: {self.reason}"

    def to_dict(self) -> dict:
        return asdict(self) | {"severity": str(self.severity)}
