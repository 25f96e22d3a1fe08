"""A fault probe: run `gem3d` as a user would (a subprocess), and see what it left.

The fault-injection tests of every layer share it: each asserts the probe's exit code, that
it printed one line and no traceback, that no file was left behind in the output folder, and
that the inputs are unchanged.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

#: the installed `gem3d` script of the interpreter running the tests
GEM3D = [str(Path(sys.executable).with_name("gem3d"))]


@dataclass
class Probe:
    """What one run of `gem3d` did."""

    code: int
    stdout: str
    stderr: str
    before: set[str]
    after: set[str]
    pid: int = 0  # the command's process (and, run with group=True, its process group)

    @property
    def lines(self) -> list[str]:
        """The non-empty lines of stderr (where messages go)."""
        return [line for line in self.stderr.splitlines() if line.strip()]

    @property
    def left_behind(self) -> set[str]:
        """Files in the watched folder that were not there before and are not outputs."""
        return self.after - self.before

    def assert_clean_failure(self, code: int | None = None, *, new: set[str] = frozenset()) -> None:
        """A non-zero exit (or `code`), one line, no traceback, nothing new but `new`."""
        assert self.code != 0 if code is None else self.code == code, (self.code, self.stderr)
        assert "Traceback" not in self.stderr, self.stderr
        assert len(self.lines) == 1, self.stderr
        assert self.left_behind <= set(new), self.left_behind


def listing(folder: Path) -> set[str]:
    """Every path under `folder`, relative, hidden files included."""
    return {str(p.relative_to(folder)) for p in folder.rglob("*")} if folder.exists() else set()


def digest(path: Path) -> str:
    """A file's SHA-256, to show an input unchanged."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def run(args: list[str], watch: Path, *, cwd: Path | None = None, timeout: float = 600) -> Probe:
    """Run `gem3d ARGS` to the end, watching the folder `watch` for leftovers."""
    before = listing(watch)
    done = subprocess.run(
        [*GEM3D, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=timeout,
        env={**os.environ, "COLUMNS": "200"},
    )  # fmt: skip
    return Probe(done.returncode, done.stdout, done.stderr, before, listing(watch))


def catches(sig: int) -> Callable[[int], bool]:
    """A `when` for `interrupt`: once the process has gem3d's handler for `sig` (Linux:
    /proc/PID/status), i.e. as soon as the command, not Python's start-up, would get it.
    Python catches SIGINT itself from its start, so gem3d's handlers are known by SIGTERM's
    (it arms SIGINT's first, then SIGTERM's)."""

    def ready(pid: int) -> bool:
        try:
            status = Path(f"/proc/{pid}/status").read_text()
        except OSError:
            return False
        caught = next(line for line in status.splitlines() if line.startswith("SigCgt:"))
        mask = int(caught.split()[1], 16)
        return bool(mask >> (sig - 1) & 1 and mask >> (signal.SIGTERM - 1) & 1)

    return ready


def _as_in_a_terminal() -> None:
    """SIGINT as a command run from a terminal gets it: a test suite started as a background
    job of a shell without job control inherits it ignored, and so would the command."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def interrupt(
    args: list[str], watch: Path, *, when: Path | float | Callable[[int], bool],
    sig: int = signal.SIGINT,
    cwd: Path | None = None, timeout: float = 600, group: bool = False, after: float = 0.0,
    poll: float = 0.05,
) -> Probe:  # fmt: skip
    """Run `gem3d ARGS` and send `sig` once the file `when` exists (or after `when` seconds,
    or once `when(pid)` is true, looking every `poll` seconds), and `after` seconds more.

    `group=True` sends it to the command's whole process group, workers included, as a
    terminal's Ctrl-C does (the command runs in a session of its own).
    """
    before = listing(watch)
    proc = subprocess.Popen(
        [*GEM3D, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        cwd=cwd, env={**os.environ, "COLUMNS": "200"}, start_new_session=group,
        preexec_fn=_as_in_a_terminal,
    )  # fmt: skip
    deadline = time.monotonic() + timeout
    if isinstance(when, Path | Callable):
        arrived = (
            (lambda: any(when.parent.glob(when.name))) if isinstance(when, Path)
            else (lambda: when(proc.pid))
        )  # fmt: skip
        while not arrived() and proc.poll() is None:
            if time.monotonic() > deadline:
                proc.kill()
                raise TimeoutError(f"{when} never appeared")
            time.sleep(poll)
    else:
        time.sleep(when)
    time.sleep(after)
    if proc.poll() is None:
        if group:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
    out, err = proc.communicate(timeout=timeout)
    return Probe(proc.returncode, out, err, before, listing(watch), proc.pid)


class MountRefused(RuntimeError):
    """This machine does not let the tests mount a tmpfs (not root, no mount command)."""


@contextmanager
def tmpfs(folder: Path, size: str, options: str = "") -> Iterator[Path]:
    """A real full disk: `folder` (made empty) as a tmpfs of `size` ("300k", "2m"), with
    mount `options` ("ro"), unmounted after. MountRefused where mounting is refused."""
    folder.mkdir(parents=True, exist_ok=True)
    if shutil.which("mount") is None:
        raise MountRefused("no mount command")
    opts = ",".join(filter(None, [f"size={size}", "mode=0755", options]))
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(folder)], capture_output=True, text=True
    )
    if done.returncode != 0:
        raise MountRefused(done.stderr.strip() or f"mount exited {done.returncode}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=False)
