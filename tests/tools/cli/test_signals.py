"""SIGINT and SIGTERM at several points of `capture simulate`, `curate` and `build`: one line,
exit 130 / 143, no traceback (workers' included), no temporary file, the input unchanged."""

from __future__ import annotations

import os
import signal
import time

import pytest
from probe import catches, digest, interrupt

CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}
NOTHING = "interrupted; nothing written"


def assert_interrupted(probe, sig: int, line: str, *, new: set[str] = frozenset()) -> None:
    probe.assert_clean_failure(CODES[sig], new=new)
    assert probe.lines == [line]
    assert not any(p.endswith(".partial") for p in probe.after), probe.after


def group_gone(pgid: int, wait_s: float = 10.0) -> bool:
    """Whether every process of the command's group (its workers) has ended."""
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


@pytest.mark.parametrize(
    ("sig", "after"),
    [(signal.SIGINT, 0.0), (signal.SIGTERM, 0.0), (signal.SIGTERM, 0.8)],
    ids=["INT-first-frame", "TERM-first-frame", "TERM-filming"],
)
def test_capture_simulate(mini, tmp_path, sig, after):
    subjects, before = mini / "subjects.h5", digest(mini / "subjects.h5")
    out = tmp_path / "cap.h5"
    probe = interrupt(
        ["-q", "capture", "simulate", subjects, "-o", out], tmp_path,
        when=tmp_path / ".cap.h5.*.partial", after=after, sig=sig,
    )  # fmt: skip
    assert_interrupted(probe, sig, NOTHING)
    assert digest(subjects) == before


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["INT", "TERM"])
@pytest.mark.parametrize("where", ["-o", "--in-place"])
def test_curate(mini, tmp_path, sig, where):
    src = tmp_path / "captures.h5"
    src.write_bytes((mini / "captures.h5").read_bytes())
    before = digest(src)
    target = [where, tmp_path / "out.h5"] if where == "-o" else [where]
    name = "out.h5" if where == "-o" else "captures.h5"
    for _ in range(5):  # the copy takes a fraction of a second: the command may win the race
        probe = interrupt(
            ["-q", "curate", "drop-video", src, "S01_anger", *target], tmp_path,
            when=tmp_path / f".{name}.*.partial", sig=sig, poll=0.002,
        )  # fmt: skip
        if probe.code == 0:  # finished first: start again from the input
            src.write_bytes((mini / "captures.h5").read_bytes())
            (tmp_path / "out.h5").unlink(missing_ok=True)
            continue
        break
    assert_interrupted(probe, sig, NOTHING)
    assert digest(src) == before


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["INT", "TERM"])
def test_curate_while_loading(example, tmp_path, sig):
    """As soon as the command handles signals: while it imports numpy and h5py."""
    db = example()
    before = digest(db)
    probe = interrupt(
        ["-q", "curate", "drop-video", db, "S01_anger", "-o", tmp_path / "o.h5"], tmp_path,
        when=catches(sig), sig=sig,
    )  # fmt: skip
    assert_interrupted(probe, sig, NOTHING)
    assert digest(db) == before


def test_build_before_the_first_shard(mini, tmp_path):
    captures, before = mini / "captures.h5", digest(mini / "captures.h5")
    probe = interrupt(
        ["-q", "build", captures, "-o", tmp_path / "db.h5"], tmp_path,
        when=tmp_path / "db.h5.shards", after=0.5, sig=signal.SIGTERM,
    )  # fmt: skip
    assert_interrupted(probe, signal.SIGTERM, NOTHING)  # the empty shards folder removed
    assert digest(captures) == before


def test_build_keeps_its_finished_shards(mini, tmp_path):
    captures, before = mini / "captures.h5", digest(mini / "captures.h5")
    shards = tmp_path / "db.h5.shards"
    probe = interrupt(
        ["-q", "build", captures, "-o", tmp_path / "db.h5"], tmp_path,
        when=shards / "*.h5", sig=signal.SIGTERM,
    )  # fmt: skip
    kept = {p for p in probe.after if p.startswith("db.h5.shards")}
    assert {p for p in kept if p.endswith(".h5")} == {"db.h5.shards/S01_anger.h5"}
    line = "interrupted; 1 video kept, continue with --resume"
    assert_interrupted(probe, signal.SIGTERM, line, new=kept)
    assert digest(captures) == before


def test_ctrl_c_stops_a_build_and_its_workers(mini, tmp_path):
    """Ctrl-C reaches the build and its two workers (the process group) mid-video: the
    parent stops them, no traceback from any, no process left, nothing written."""
    captures, before = mini / "captures.h5", digest(mini / "captures.h5")
    probe = interrupt(
        ["-q", "build", captures, "-o", tmp_path / "db.h5", "--workers", "2"], tmp_path,
        when=tmp_path / "db.h5.shards", after=1.5, sig=signal.SIGINT, group=True,
    )  # fmt: skip
    assert_interrupted(probe, signal.SIGINT, NOTHING)
    assert group_gone(probe.pid)
    assert digest(captures) == before


def test_a_destructor_failing_after_an_interrupt_is_not_printed(monkeypatch):
    """An interrupt cut an object's construction short; its __del__ then fails (llvmlite's
    while numba compiles): the command is stopping with its one line, that is not printed.
    Before any interrupt the same failure is reported as Python would."""
    import types

    from gem3d.tools.cli import signals

    shown = []
    monkeypatch.setattr(signals, "_unraisable", shown.append)
    info = types.SimpleNamespace(exc_value=AttributeError("_as_parameter_"))
    signals._on_unraisable(info)
    assert shown == [info]
    monkeypatch.setattr(signals, "_received", 15)
    signals._on_unraisable(info)
    assert shown == [info]
