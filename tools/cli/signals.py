"""SIGINT and SIGTERM in a command's process: stop with one line, leave nothing behind.

While a command runs (`handled`), the first SIGINT or SIGTERM raises `Interrupted` (a
KeyboardInterrupt) wherever the program is, so that every writer on the way out removes its
temporary file; later ones are ignored while it unwinds and reports. Where Python cannot
raise it (a weakref or garbage-collector callback, a __del__: it prints "Exception ignored" and
goes on), it is swallowed silently and raised again a moment later, back in the program's own
code; what a destructor raises after it (an object it cut short) is not printed. A signal
the parent shell ignores (SIGINT for a background job) stays ignored. This
module imports nothing heavy, so that the handlers are in place before numpy and h5py load.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

SIGNALS = (signal.SIGINT, signal.SIGTERM)
NOTHING_WRITTEN = "interrupted; nothing written"
RETRY_S = 0.01  # a swallowed interrupt is raised again this much later (SIGALRM)
_received: int | None = None
_raised = False  # the Interrupted is on its way out (not swallowed by a callback)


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
    global _received, _raised
    if _received is None:
        _received, _raised = signum, True
        raise Interrupted(signum)


def _raise_again(signum: int, frame: FrameType | None) -> None:
    global _raised
    if _received is not None and not _raised:
        _raised = True
        raise Interrupted(_received)


def _swallowed(exc: BaseException | None) -> bool:
    """An Interrupted a callback could not raise: raise it again soon, say nothing now."""
    global _raised
    if not isinstance(exc, Interrupted):
        return False
    _raised = False
    signal.setitimer(signal.ITIMER_REAL, RETRY_S)
    return True


def _on_unraisable(info: Any) -> None:
    # after an interrupt, a __del__ of an object whose construction it cut short fails too
    # (llvmlite's, while numba compiles): the command is already stopping with its one line
    if not _swallowed(info.exc_value) and _received is None:
        _unraisable(info)


def _on_printed(kind: type, exc: BaseException, tb: TracebackType | None) -> None:
    if not _swallowed(exc):  # Cython prints a __dealloc__'s exception before dropping it
        _excepthook(kind, exc, tb)


_unraisable = sys.unraisablehook
_excepthook = sys.excepthook


def settle() -> None:
    """Ignore SIGINT and SIGTERM from now on: the command has finished or is reporting."""
    if threading.current_thread() is threading.main_thread():
        for signum in SIGNALS:
            if signal.getsignal(signum) is _raise:
                signal.signal(signum, signal.SIG_IGN)


def _uncaught(kind: type, exc: BaseException, tb: TracebackType | None) -> None:
    """An interrupt before the command ran (while click loaded): its line and exit code."""
    if not isinstance(exc, Interrupted):
        _script_excepthook(kind, exc, tb)
        return
    sys.stdout.flush()
    sys.stderr.write(exc.note + "\n")
    sys.stderr.flush()
    os._exit(exc.exit_code)


_script_excepthook = sys.excepthook


def arm_script() -> None:
    """Run as the `gem3d` script: raise `Interrupted` from now on, before click, numpy and
    h5py load (`handled` resets it per command); one raised before the command runs is
    reported by `_uncaught`. Elsewhere (a test importing the CLI) nothing changes."""
    global _script_excepthook
    script = Path(sys.argv[0]).name == "gem3d"
    if not script or threading.current_thread() is not threading.main_thread():
        return
    _script_excepthook, sys.excepthook = sys.excepthook, _uncaught
    for signum in SIGNALS:
        if signal.getsignal(signum) in (signal.default_int_handler, signal.SIG_DFL):
            signal.signal(signum, _raise)


@contextmanager
def handled() -> Iterator[None]:
    """Within: SIGINT and SIGTERM raise `Interrupted` (once); after: the handlers before."""
    global _received
    _received = None
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    global _unraisable, _excepthook
    before = {signum: signal.getsignal(signum) for signum in (*SIGNALS, signal.SIGALRM)}
    for signum in SIGNALS:
        if before[signum] is not signal.SIG_IGN:
            signal.signal(signum, _raise)
    signal.signal(signal.SIGALRM, _raise_again)
    _unraisable, sys.unraisablehook = sys.unraisablehook, _on_unraisable
    _excepthook, sys.excepthook = sys.excepthook, _on_printed
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        for signum, handler in before.items():
            if handler is _raise:  # the script's: the command is over, its outcome stands
                handler = signal.SIG_IGN
            signal.signal(signum, handler if handler is not None else signal.SIG_DFL)
        if sys.unraisablehook is _on_unraisable:  # (not wrapped since by another hook)
            sys.unraisablehook = _unraisable
        if sys.excepthook is _on_printed:
            sys.excepthook = _excepthook
