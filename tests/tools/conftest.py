"""Fixtures shared by the tools tests: small seeded subjects, their simulated captures and
scans, builds."""

from __future__ import annotations

from dataclasses import replace

import pytest

from gem3d.tools.build.database import build
from gem3d.tools.capture.captures_file import simulate_captures
from gem3d.tools.synth import population
from gem3d.tools.synth.scan_sim import ScanParams, simulate_scans
from gem3d.tools.synth.subjects_file import write_subjects

TINY = replace(
    population.PRESETS["quick"], name="tiny", n_subjects=1, texture_size=128, probes_per_subject=0
)
SCAN_PRESET = replace(
    population.PRESETS["quick"], name="tiny", n_subjects=2, texture_size=128, probes_per_subject=0
)
#: A small scanner camera (320 x 240, 0.67 px per mm at the face) to keep the tests quick.
SMALL_SCANNER = ScanParams(width=320, height=240, focal_px=500.0)
SCAN_VIDEO = "S01_happiness"


@pytest.fixture(scope="session")
def small_scanner() -> ScanParams:
    return SMALL_SCANNER


@pytest.fixture(scope="session")
def scan_subjects(tmp_path_factory):
    path = tmp_path_factory.mktemp("scan-subjects") / "subjects.h5"
    write_subjects(path, population.Plan(SCAN_PRESET, 2))
    return path


@pytest.fixture(scope="session")
def scans(scan_subjects, tmp_path_factory):
    """make(layout, fmt, videos=(SCAN_VIDEO,), **scanner) -> a simulated scans folder (cached:
    copy it before changing it)."""
    cache = {}

    def make(layout: str, fmt: str = "ply", videos=(SCAN_VIDEO,), **scanner):
        key = (layout, fmt, tuple(videos), tuple(sorted(scanner.items())))
        if key not in cache:
            folder = tmp_path_factory.mktemp("scans") / f"{layout}-{fmt}"
            simulate_scans(
                scan_subjects, folder, layout=layout, fmt=fmt, videos=list(videos),
                params=replace(SMALL_SCANNER, **scanner), seed=0,
            )  # fmt: skip
            cache[key] = folder
        return cache[key]

    return make


@pytest.fixture(scope="session")
def scan_builds(scans, tmp_path_factory):
    """built(layout, fmt) -> the BuildReport of that scans folder (cached)."""
    cache = {}

    def built(layout: str, fmt: str = "ply"):
        if (layout, fmt) not in cache:
            out = tmp_path_factory.mktemp("scan-db") / f"{layout}.h5"
            cache[layout, fmt] = build(scans(layout, fmt), out)
        return cache[layout, fmt]

    return built


@pytest.fixture(scope="session")
def tiny_captures(tmp_path_factory):
    """make(seed, videos, n_subjects=1) -> a folder with `subjects.h5` (the tiny preset) and
    the simulated `captures.h5` of `videos` (cached: copy a file before changing it)."""
    cache = {}

    def make(seed: int, videos: list[str], n_subjects: int = 1):
        key = (seed, tuple(videos), n_subjects)
        if key not in cache:
            folder = tmp_path_factory.mktemp("captures")
            plan = population.Plan(replace(TINY, n_subjects=n_subjects), seed)
            write_subjects(folder / "subjects.h5", plan)
            simulate_captures(folder / "subjects.h5", folder / "captures.h5", videos=list(videos))
            cache[key] = folder
        return cache[key]

    return make


@pytest.fixture(scope="session")
def tiny_database(tiny_captures, tmp_path_factory):
    """A database registered from the tiny captures of one subject's anger and happiness."""
    captures = tiny_captures(3, ["S01_anger", "S01_happiness"]) / "captures.h5"
    return build(captures, tmp_path_factory.mktemp("tiny-db") / "db.h5").output
