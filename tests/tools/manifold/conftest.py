"""A small --direct database (3 subjects, basic videos only), written once per session."""

from __future__ import annotations

from dataclasses import replace

import pytest

from gem3d.tools.synth import population
from gem3d.tools.synth.subjects_file import write_direct_database

SMALL = replace(
    population.PRESETS["quick"], name="small", n_subjects=3, texture_size=128, probes_per_subject=0
)


@pytest.fixture(scope="session")
def direct_db(tmp_path_factory):
    path = tmp_path_factory.mktemp("direct") / "direct.h5"
    write_direct_database(path, population.Plan(SMALL, 5))
    return path
