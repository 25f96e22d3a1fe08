"""Shared fixtures: small, seeded example files of every kind, written once per session."""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import pytest

from gem3d.dataset.example import write_example
from gem3d.tools.synth import population
from gem3d.tools.synth.subjects_file import write_direct_database

KINDS = ("subjects", "captures", "database")
#: 3 subjects, basic videos only, written straight from the truth (the method half's tests)
DIRECT = replace(
    population.PRESETS["quick"], name="small", n_subjects=3, texture_size=128, probes_per_subject=0
)
#: the paper's 6 subjects x 6 basic videos, smaller textures
PAPER = replace(population.PRESETS["paper"], texture_size=128)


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


@pytest.fixture(scope="session")
def direct_db(tmp_path_factory):
    """A --direct database of the DIRECT preset, seed 5."""
    path = tmp_path_factory.mktemp("direct") / "direct.h5"
    write_direct_database(path, population.Plan(DIRECT, 5))
    return path


@pytest.fixture(scope="session")
def paper_direct_db(tmp_path_factory):
    """A --direct database of the paper preset (textures 128 px), seed 4."""
    path = tmp_path_factory.mktemp("paper-direct") / "paper.h5"
    write_direct_database(path, population.Plan(PAPER, 4))
    return path
