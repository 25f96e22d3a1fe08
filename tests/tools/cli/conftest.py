"""Fixtures of the CLI's fault-injection tests: a small buildable captures file, full disks."""

from __future__ import annotations

from contextlib import ExitStack
from dataclasses import replace
from pathlib import Path

import pytest
from probe import MountRefused, tmpfs

from gem3d.tools.capture.captures_file import simulate_captures
from gem3d.tools.synth import population, timeline
from gem3d.tools.synth.subjects_file import write_subjects

ONE = (1, 1)
#: two subjects of one 5-frame video each: a real build in seconds (no consensus to fit)
MINI = replace(
    population.PRESETS["quick"], name="mini", n_subjects=2, texture_size=128,
    probes_per_subject=0, durations=timeline.Durations(ONE, ONE, ONE, ONE, ONE),
)  # fmt: skip
MINI_VIDEOS = ["S01_anger", "S02_anger"]


@pytest.fixture(scope="session")
def mini(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with `subjects.h5` (the mini preset) and its simulated `captures.h5`
    (session-wide: copy a file before changing it)."""
    folder = tmp_path_factory.mktemp("mini")
    write_subjects(folder / "subjects.h5", population.Plan(MINI, 3))
    simulate_captures(folder / "subjects.h5", folder / "captures.h5", videos=MINI_VIDEOS)
    return folder


@pytest.fixture
def full_disk(tmp_path: Path):
    """mount(size, options="") -> an empty folder on a tmpfs of that size ("300k", "2m";
    options: e.g. "ro"), unmounted after (`probe.tmpfs`).

    A real full disk (ENOSPC), as CI gives root; skipped only where mounting is refused.
    """
    with ExitStack() as mounts:

        def mount(size: str, options: str = "") -> Path:
            folder = tmp_path / f"disk{len(mounts._exit_callbacks)}"
            try:
                return mounts.enter_context(tmpfs(folder, size, options))
            except MountRefused as exc:
                pytest.skip(f"mounting a tmpfs refused ({exc})")

        yield mount
