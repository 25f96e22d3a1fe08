"""Atomic output: write next to the destination, rename into place only when complete.

A temporary file or folder is made with the mode the umask gives (0666 or 0777 less the
umask, as any other tool's output; a replaced file keeps its own mode), so the renamed output
is as readable as the user's other files. Every temporary is listed until it is renamed or
removed: `discard_all` removes those an interrupt or a crash left on the way out. Failures
name the destination the caller asked for, never the hidden temporary.
"""

from __future__ import annotations

import atexit
import errno
import os
import re
import secrets
import shutil
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import GemFileError, first_line

SUFFIX = ".partial"
_LIVE: set[Path] = set()  # temporaries not yet renamed into place or removed
published: list[Path] = []  # outputs renamed into place (a command says so if interrupted)
#: one line for the errors a user can act on (the rest: the system's own words)
REASONS = {
    errno.ENOSPC: "no space left on device",
    errno.EDQUOT: "no space left (disk quota exceeded)",
    errno.EFBIG: "file too large for this file system (or its size limit)",
    errno.EACCES: "permission denied",
    errno.EPERM: "permission denied",
    errno.EROFS: "read-only file system",
    errno.ENOENT: "its folder does not exist",
    errno.ENOTDIR: "a part of its folder is not a folder",
    errno.EISDIR: "is a folder",
}
NO_SPACE = frozenset({errno.ENOSPC, errno.EDQUOT})
_HDF5_ERRNO = re.compile(r"errno = (\d+)")


class OutputError(GemFileError, OSError):
    """Writing an output failed: names the output asked for and the system's reason.

    An OSError too (with `errno`), so callers that handle I/O failures still catch it.
    """

    def __init__(
        self, file: str | os.PathLike, reason: str, path: str | None = None, code: int = 0
    ) -> None:
        super().__init__(str(file), reason, path)
        self.errno = code or None

    def __reduce__(self) -> tuple:  # pickled back from worker processes
        return type(self), (self.file, self.reason, self.path, self.errno or 0)

    @property
    def no_space(self) -> bool:
        return self.errno in NO_SPACE


def error_number(exc: BaseException) -> int | None:
    """The errno of an OSError, or the one an HDF5 error message reports ("errno = 28")."""
    code = getattr(exc, "errno", None)
    if isinstance(code, int) and code:
        return code
    found = _HDF5_ERRNO.search(str(exc))
    return int(found.group(1)) if found else None


def output_error(dst: str | os.PathLike, exc: BaseException) -> OutputError:
    """`exc`, a failure while writing `dst` (or its temporary), as one line naming `dst`."""
    if isinstance(exc, OutputError):
        return exc
    code = error_number(exc) or 0
    reason = REASONS.get(code)
    if reason is None:
        reason = os.strerror(code).lower() if code else first_line(exc)
    return OutputError(dst, reason, code=code)


def concerns(exc: BaseException, tmp: Path) -> bool:
    """Whether `exc` is about writing the temporary `tmp` (and so about its destination)."""
    code = error_number(exc)
    if code in NO_SPACE or code == errno.EFBIG:
        return True
    named = getattr(exc, "filename", None)
    return (named is not None and Path(named) == tmp) or str(tmp) in str(exc)


def _make_folder(dst: Path) -> None:
    try:
        dst.parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError:  # a file where a folder should be
        raise OutputError(dst, REASONS[errno.ENOTDIR], code=errno.ENOTDIR) from None
    except OSError as exc:
        raise output_error(dst, exc) from None


def reserve(dst: str | os.PathLike, *, folder: bool = False) -> Path:
    """Create and list a new, empty temporary file (or folder) beside `dst`.

    Made with the umask's mode; when `dst` is an existing file it replaces, with its mode.
    """
    dst = Path(dst)
    _make_folder(dst)
    for _ in range(100):  # absolute: HDF5 names it so in its errors, which are matched to it
        tmp = Path(os.path.abspath(dst)).with_name(f".{dst.name}.{secrets.token_hex(4)}{SUFFIX}")
        _LIVE.add(tmp)  # listed before it exists: an interrupt in between leaves nothing
        try:
            if folder:
                os.mkdir(tmp, 0o777)
            else:
                os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666))
        except FileExistsError:
            _LIVE.discard(tmp)
            continue
        except OSError as exc:
            _LIVE.discard(tmp)
            raise output_error(dst, exc) from None
        if not folder and dst.is_file():
            os.chmod(tmp, stat.S_IMODE(dst.stat().st_mode))
        return tmp
    raise OutputError(dst, "no free temporary name beside it", code=errno.EEXIST)


def discard(tmp: Path) -> None:
    """Remove a temporary (its space freed at once, even if a file is still open) and unlist it."""
    try:
        if tmp.is_dir() and not tmp.is_symlink():
            shutil.rmtree(tmp, ignore_errors=True)
        elif tmp.exists():
            os.truncate(tmp, 0)  # an open HDF5 file keeps its blocks until closed: free them
            tmp.unlink()
    except OSError:
        tmp.unlink(missing_ok=True)
    finally:
        _LIVE.discard(tmp)


def discard_all() -> None:
    """Remove every temporary still listed (an interrupt or failure skipped its cleanup)."""
    for tmp in list(_LIVE):
        discard(tmp)


def publish(tmp: Path, dst: str | os.PathLike) -> None:
    """Rename the complete temporary onto `dst` and unlist it."""
    try:
        os.replace(tmp, dst)
    except OSError as exc:
        discard(tmp)
        raise output_error(dst, exc) from None
    _LIVE.discard(tmp)
    published.append(Path(dst))


atexit.register(discard_all)


@contextmanager
def _discarded_on_failure(tmp: Path, dst: Path) -> Iterator[None]:
    """Remove the temporary `tmp` if the block fails; a failure to write it is raised as an
    `OutputError` naming `dst`, the output the user asked for."""
    try:
        yield
    except OSError as exc:
        discard(tmp)
        if concerns(exc, tmp):
            raise output_error(dst, exc) from None
        raise
    except BaseException:
        discard(tmp)
        raise


@contextmanager
def atomic_path(dst: str | os.PathLike, *, overwrite: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside `dst`; on success rename it onto `dst`, else remove it.

    An interrupted or failed write leaves `dst` (and every other file) as it was; a failure
    to write the temporary is raised as an `OutputError` naming `dst`.
    """
    dst = Path(dst)
    if dst.exists() and not overwrite:
        raise FileExistsError(f"{dst}: already exists (choose another output or remove it)")
    tmp = reserve(dst)
    with _discarded_on_failure(tmp, dst):
        yield tmp
    publish(tmp, dst)


@contextmanager
def atomic_dir(dst: str | os.PathLike) -> Iterator[Path]:
    """Like `atomic_path` for a folder: fill a temporary folder, rename it onto `dst`."""
    dst = Path(dst)
    if dst.exists() and any(dst.iterdir()):
        raise FileExistsError(f"{dst}: folder exists and is not empty")
    tmp = reserve(dst, folder=True)
    with _discarded_on_failure(tmp, dst):
        yield tmp
        if dst.exists():
            dst.rmdir()
    publish(tmp, dst)
