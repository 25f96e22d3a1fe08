"""Stopping on SIGINT and SIGTERM without leaving anything behind.

In a command's process (`install`), the first SIGINT or SIGTERM raises `Interrupted` (a
KeyboardInterrupt) where the program is, so that every writer on the way out removes its
temporary file; signals after the first are ignored while it unwinds. A worker process
(`install_worker`) ignores SIGINT, which a terminal's Ctrl-C sends it along with its parent
(the parent stops it), and on SIGTERM removes its temporary files and ends at once: no
traceback, no HDF5 shutdown on a file it was writing.
"""

from __future__ import annotations

import signal
import threading
from types import FrameType

from . import h5failures

SIGNALS = (signal.SIGINT, signal.SIGTERM)
_received: int | None = None


class Interrupted(KeyboardInterrupt):
    """The command was stopped by a signal; `note` is the line to tell the user."""

    def __init__(self, signum: int, note: str = "interrupted; nothing written") -> None:
        super().__init__(note)
        self.signum, self.note = signum, note

    @property
    def exit_code(self) -> int:
        """128 + the signal number, as a shell reports a process a signal ended (130, 143)."""
        return 128 + self.signum


def received() -> int | None:
    """The first SIGINT or SIGTERM this process received since `install`, if any."""
    return _received


def _raise(signum: int, frame: FrameType | None) -> None:
    global _received
    if _received is None:
        _received = signum
        raise Interrupted(signum)


def install() -> None:
    """Make SIGINT and SIGTERM raise `Interrupted` (once) in this process's main thread."""
    global _received
    _received = None
    if threading.current_thread() is threading.main_thread():
        for signum in SIGNALS:
            signal.signal(signum, _raise)


def settle() -> None:
    """Ignore SIGINT and SIGTERM from now on: the command has finished or is reporting."""
    if threading.current_thread() is threading.main_thread():
        for signum in SIGNALS:
            signal.signal(signum, signal.SIG_IGN)


def _end_worker(signum: int, frame: FrameType | None) -> None:
    h5failures.exit_now(128 + signum)  # removes this process's temporaries first


def install_worker() -> None:
    """A worker process: ignore SIGINT (the parent decides), end cleanly on SIGTERM."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _end_worker)
