"""SIGINT and SIGTERM in a command's process: stop with one line, leave nothing behind.

While a command runs (`handled`), the first SIGINT or SIGTERM raises `Interrupted` (a
KeyboardInterrupt) wherever the program is, so that every writer on the way out removes its
temporary file; later ones are ignored while it unwinds and reports. A signal the parent
shell ignores (SIGINT for a background job) stays ignored. This module imports nothing heavy,
so that the handlers are in place before numpy and h5py load.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

SIGNALS = (signal.SIGINT, signal.SIGTERM)
NOTHING_WRITTEN = "interrupted; nothing written"
_received: int | None = None


class Interrupted(KeyboardInterrupt):
    """The command was stopped by a signal; `note` is the line to tell the user."""

    def __init__(self, signum: int, note: str = NOTHING_WRITTEN) -> None:
        super().__init__(note)
        self.signum, self.note = signum, note

    @property
    def exit_code(self) -> int:
        """128 + the signal number, as a shell reports a process a signal ended (130, 143)."""
        return 128 + self.signum


def received() -> int | None:
    """The first SIGINT or SIGTERM received while the command ran, if any."""
    return _received


def _raise(signum: int, frame: FrameType | None) -> None:
    global _received
    if _received is None:
        _received = signum
        raise Interrupted(signum)


def settle() -> None:
    """Ignore SIGINT and SIGTERM from now on: the command has finished or is reporting."""
    if threading.current_thread() is threading.main_thread():
        for signum in SIGNALS:
            if signal.getsignal(signum) is _raise:
                signal.signal(signum, signal.SIG_IGN)


@contextmanager
def handled() -> Iterator[None]:
    """Within: SIGINT and SIGTERM raise `Interrupted` (once); after: the handlers before."""
    global _received
    _received = None
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = {signum: signal.getsignal(signum) for signum in SIGNALS}
    for signum, handler in before.items():
        if handler is not signal.SIG_IGN:
            signal.signal(signum, _raise)
    try:
        yield
    finally:
        for signum, handler in before.items():
            signal.signal(signum, handler if handler is not None else signal.SIG_DFL)
