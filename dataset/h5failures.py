"""HDF5 write failures h5py cannot report, and files HDF5 must never close.

h5py closes a dataset when its last Python reference goes; HDF5 then flushes the dataset's
chunks, and a failure there (a full disk) is only printed ("Exception ignored in
ObjectID.__dealloc__"): the writing carries on as if nothing had failed. Worse, once a write of
its caches has failed, HDF5 (1.14, 2.0) dereferences freed memory when that file is flushed or
closed, or when the library shuts down at interpreter exit: a segmentation fault.

So h5py's swallowed failures are recorded by file, silently (`failure`); a writer checks for
them and never closes a file whose write failed, but keeps it (`keep`); and a process that
kept one ends without HDF5's shutdown (`exit_now`, at the latest at exit).
"""

from __future__ import annotations

import atexit
import os
import re
import sys
import types
from typing import Any

from . import atomic

_FILENAME = re.compile(r"filename = '([^']*)'")
_FAILED: dict[str, BaseException] = {}  # file name -> the first write failure h5py swallowed
_KEPT: list[Any] = []  # never closed, never collected: closing them would crash HDF5


def is_write_failure(exc: BaseException) -> bool:
    """An HDF5 error that a failed write to disk caused (its caches are then unusable)."""
    text = str(exc)
    return isinstance(exc, OSError | RuntimeError) and (
        "file write failed" in text or "fwrite failed" in text
    )


def _file_of(exc: BaseException) -> str:
    found = _FILENAME.search(str(exc))
    return found.group(1) if found else ""


def _record(exc: BaseException) -> None:
    _FAILED.setdefault(_file_of(exc), exc)


def failure(filename: str | os.PathLike) -> BaseException | None:
    """The write failure h5py swallowed for this file, if any."""
    return _FAILED.get(str(filename)) or _FAILED.get("")


def check(filename: str | os.PathLike) -> None:
    """Raise the write failure h5py swallowed for this file, if there was one."""
    exc = failure(filename)
    if exc is not None:
        raise exc


def keep(*objects: Any) -> None:
    """Hold HDF5 objects that must never be closed, for the life of the process."""
    _KEPT.extend(objects)


def _open(obj: Any) -> bool:
    h5 = getattr(obj, "h5", obj)  # a FileWriter, or an h5py object
    try:
        return bool(h5.id.valid)
    except (AttributeError, ValueError):
        return True


def kept() -> bool:
    """Whether this process holds a file HDF5 cannot close (it must end with `exit_now`):
    one whose write failed, or one kept open after a failure."""
    return bool(_FAILED) or any(_open(obj) for obj in _KEPT)


def exit_now(code: int, *, cleanup: bool = True) -> None:
    """End the process with `code`, skipping HDF5's shutdown: remove the temporaries left,
    run the exit functions (`cleanup`: multiprocessing's, ...; not in a signal handler of a
    worker, whose parent may no longer read its queues), flush stdout and stderr, exit."""
    global _exiting
    _exiting = True
    atomic.discard_all()
    if cleanup:
        atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def _from_h5py(tb: types.TracebackType | None) -> bool:
    while tb is not None:
        if not tb.tb_frame.f_code.co_filename.startswith("h5py/"):
            return False
        tb = tb.tb_next
    return True


_unraisable = sys.unraisablehook
_excepthook = sys.excepthook


def _on_unraisable(info: Any) -> None:
    if info.exc_value is not None and is_write_failure(info.exc_value):
        _record(info.exc_value)
        return
    _unraisable(info)


def _on_printed(kind: type, exc: BaseException, tb: types.TracebackType | None) -> None:
    """Cython prints an exception of a __dealloc__ through sys.excepthook before the
    unraisable hook: silence (and record) h5py's write failures there too."""
    if is_write_failure(exc) and tb is not None and _from_h5py(tb):
        _record(exc)
        return
    _excepthook(kind, exc, tb)


_exiting = False


def _at_exit() -> None:
    if kept() and not _exiting:
        exit_now(1)


sys.unraisablehook = _on_unraisable
sys.excepthook = _on_printed
atexit.register(_at_exit)
