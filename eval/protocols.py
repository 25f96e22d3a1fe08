"""Evaluation protocols: which subjects train and which are held out, fold by fold.

A protocol is data: its name, its folds (training and test subject ids) and the content id
of the database it was drawn on, so that two runs are comparable only when all three match.
Names: ``loso`` (leave one subject out), ``kfold-K`` (K folds of subjects shuffled with seed
0, as BU-4DFE papers report 10-fold subject-independent results), or ``split:NAME`` (a
split stored in the database, `gem3d curate split`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from gem3d.dataset.errors import GemFileError
from gem3d.dataset.reader import GemFile
from gem3d.dataset.splits import Folds, kfold, leave_one_subject_out

KFOLD_SEED = 0  # protocols are fixed in advance: the k-fold shuffle never varies
PROTOCOL_NAMES = "loso, kfold-K (K folds of subjects) or split:NAME (a split of the database)"


class ProtocolError(ValueError):
    """A protocol that cannot be drawn on a database (one line saying why)."""


@dataclass(frozen=True)
class Protocol:
    """Folds of subjects on one database."""

    name: str
    folds: Folds  # fold -> (train subjects, test subjects)
    database_content_id: str

    def __post_init__(self) -> None:
        for fold, (train, test) in self.folds.items():
            overlap = sorted(set(train) & set(test))
            if overlap:
                raise ProtocolError(f"{self.name} {fold}: {overlap[0]} both trains and is tested")
            if not train or not test:
                raise ProtocolError(f"{self.name} {fold}: needs training and test subjects")

    def test_subjects(self) -> dict[str, str]:
        """Each held-out subject's fold."""
        return {s: fold for fold, (_, test) in self.folds.items() for s in test}

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "database_content_id": self.database_content_id,
            "folds": {
                fold: {"train": list(train), "test": list(test)}
                for fold, (train, test) in self.folds.items()
            },
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Protocol:
        folds = {k: (list(v["train"]), list(v["test"])) for k, v in d["folds"].items()}
        return cls(d["name"], folds, d["database_content_id"])

    def differences(self, other: Protocol) -> list[str]:
        """What makes `other` incomparable with this protocol (empty: the same)."""
        found = []
        for what in ("name", "database_content_id", "folds"):
            if getattr(self, what) != getattr(other, what):
                found.append(what)
        return found


def protocol(f: GemFile, name: str) -> Protocol:
    """The protocol `name` drawn on the open database `f`."""
    subjects = sorted(f.subjects)
    content_id = f.content_id or ""
    try:
        if name == "loso":
            return Protocol(name, leave_one_subject_out(subjects), content_id)
        if m := re.fullmatch(r"kfold-(\d+)", name):
            return Protocol(name, kfold(subjects, int(m.group(1)), KFOLD_SEED), content_id)
    except ValueError as exc:
        raise ProtocolError(f"protocol {name}: {exc}") from None
    if name.startswith("split:"):
        split = name.removeprefix("split:")
        if "splits" not in f or split not in f["splits"]:
            raise GemFileError(f.path, f"no split {split!r} (protocol {name})", "/splits")
        node = f[f"splits/{split}"]
        folds = {
            fold: (list(node[f"{fold}/train"].read()), list(node[f"{fold}/test"].read()))
            for fold in sorted(node)
        }
        return Protocol(name, folds, content_id)
    raise ProtocolError(f"unknown protocol {name!r}: give {PROTOCOL_NAMES}")
