"""SIGINT and SIGTERM in a worker process: end at once, cleanly, leaving nothing behind.

A worker ignores SIGINT: a terminal's Ctrl-C reaches every process of the command, and the
parent decides (it stops its workers). On SIGTERM a worker removes the temporary files it
was writing and ends with 143: no traceback, and no HDF5 shutdown that could flush (or crash
on) a file it was half-way through (`gem3d.dataset.h5failures`).
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

from . import h5failures

SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _end_worker(signum: int, frame: FrameType | None) -> None:
    h5failures.exit_now(128 + signum, cleanup=False)  # removes its temporaries first


def install_worker() -> None:
    """Make this process a worker: ignore SIGINT, end cleanly on SIGTERM (then let through
    the signals `spawning` held back while it started)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _end_worker)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)


@contextmanager
def spawning() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back while worker processes start: a child inherits the mask,
    so a Ctrl-C during its start-up waits for `install_worker` (which ignores it) instead of
    a KeyboardInterrupt traceback from its imports; this process gets it right after."""
    held = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)
