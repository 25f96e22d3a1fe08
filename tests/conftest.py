"""Shared fixtures: small, seeded example files of every kind, written once per session."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from gem3d.dataset.example import write_example

KINDS = ("subjects", "captures", "database")


@pytest.fixture(scope="session")
def example_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("examples")
    for kind in KINDS:
        write_example(folder / f"{kind}.h5", kind, seed=1)
    return folder


@pytest.fixture
def example(example_dir: Path, tmp_path: Path):
    """A function giving a fresh copy of the example file of a kind, safe to change."""

    def copy(kind: str = "database", name: str | None = None) -> Path:
        dst = tmp_path / (name or f"{kind}.h5")
        shutil.copy(example_dir / f"{kind}.h5", dst)
        return dst

    return copy
