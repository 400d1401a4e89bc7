"""Files a user names or a command rewrites: bounded reads of regular files, atomic writes, a lock.

A path on the command line or in a scenario may name anything: ``/dev/zero`` (endless),
a FIFO (``open`` blocks until a writer comes), a directory, a terminal. Every reader of a
user's file goes through :func:`open_regular` (or :func:`read_bounded`), which opens it
without blocking (``O_NONBLOCK``: a FIFO opens at once; a regular file ignores the flag),
refuses anything that is not a regular file from the open descriptor's own ``fstat`` (no
race between a check and the open), and reads at most ``limit`` + 1 bytes, so a file
that grows past its limit while read is refused too.

:func:`write_atomic` and :func:`atomic_path` put a file in place by writing a temporary
file next to it and renaming it over the old one, so a reader (or a second command, or a
kill mid-write) sees the old file or the new one, never a mix. :func:`exclusive_lock` keeps
one command per study folder.
"""

from __future__ import annotations

import contextlib
import os
import stat
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import BinaryIO

__all__ = ["LockedError", "atomic_path", "check_writable_file", "exclusive_lock", "open_regular",
           "read_bounded", "write_atomic"]


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "a special file"


def open_regular(path: str | Path, what: str, error: type[Exception], *,
                 bare: bool = False) -> BinaryIO:
    """Open ``path`` for reading in binary mode if it is a regular file.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        How the message names it ("scenario file", "recording").
    error : exception class
        Raised, with one line naming ``what`` and ``path``, if the file is unreadable or not
        a regular file, or missing (unless ``bare``).
    bare : bool
        Raise FileNotFoundError and OSError as they are, and ``error`` without the path
        (``is a FIFO, not a regular file``), for a caller that words the message itself.
    """
    p = str(path)
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
                     | getattr(os, "O_BINARY", 0))
    except OSError as exc:
        if bare:
            raise
        raise error(_open_failure(p, what, exc)) from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise error(f"{'' if bare else f'{what} {p!r} '}is {_kind(mode)}, not a regular file")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def _open_failure(p: str, what: str, exc: OSError) -> str:
    """Return the one-line message of a failed open of ``p``."""
    if isinstance(exc, FileNotFoundError):
        return f"{what} {p!r} not found"
    if isinstance(exc, IsADirectoryError):
        return f"{what} {p!r} is a directory, not a file"
    return f"{what} {p!r}: {exc.strerror or exc}"


def read_bounded(path: str | Path, limit: int) -> bytes:
    """Return the bytes of the regular file ``path`` if it holds at most ``limit`` bytes.

    The size is checked before reading (``fstat`` of the open file) and again by reading at
    most ``limit`` + 1 bytes.

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    ValueError
        If ``path`` is not a regular file (a directory, a device, a FIFO, a socket) or holds
        more than ``limit`` bytes (the message says which, without the path).
    OSError
        If reading fails.
    """
    with open_regular(path, "", ValueError, bare=True) as f:
        size = os.fstat(f.fileno()).st_size
        if size > limit:
            raise ValueError(f"is {size} bytes; the limit is {limit}")
        data = f.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"holds more than {limit} bytes; the limit is {limit}")
    return data


def check_writable_file(path: Path) -> None:
    """Raise IsADirectoryError / ValueError if ``path`` exists and is not a regular file."""
    if path.is_dir():
        raise IsADirectoryError(f"{path} is a directory, not a file")
    if path.exists() and not path.is_file():
        raise ValueError(f"{path} is not a regular file")


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it over ``path``.

    The temporary name keeps the suffix of ``path`` (writers that choose a format by the
    extension, as matplotlib does, still see ``.png``). On an exception, or if the block
    wrote nothing, the temporary file is removed and ``path`` is left as it was.
    """
    check_writable_file(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        yield tmp
        if tmp.exists():
            os.replace(tmp, path)
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()


def write_atomic(path: Path, write: Callable[[Path], object] | bytes | str) -> None:
    """Write ``path`` through a temporary file: ``write(tmp)``, or the bytes / text given."""
    with atomic_path(path) as tmp:
        if isinstance(write, bytes):
            tmp.write_bytes(write)
        elif isinstance(write, str):
            tmp.write_text(write, encoding="utf-8")
        else:
            write(tmp)


class LockedError(OSError):
    """Another process holds the lock (the message names the lock file and its holder)."""


@contextlib.contextmanager
def exclusive_lock(path: Path) -> Iterator[None]:
    """Hold an exclusive advisory lock on the file ``path`` (created) while in the block.

    ``fcntl.flock`` on POSIX, ``msvcrt.locking`` on Windows; the operating system drops the
    lock when the process ends, however it ends, so a killed command never leaves a stale
    lock (only, at worst, the empty file, which the next command locks as usual). The file
    holds the holder's process id, for the message of a refused second process, and is
    removed on release; a process that locked a file just removed by its holder sees that
    the path no longer names its file and locks the new one.

    Raises
    ------
    LockedError
        If another process holds the lock.
    """
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            _lock_fd(fd, path)
            if sys.platform == "win32" or _same_file(fd, path):
                break
        except BaseException:
            os.close(fd)
            raise
        os.close(fd)  # the holder removed it between our open and our lock: again
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        if sys.platform != "win32":
            with contextlib.suppress(OSError):
                os.unlink(path)
        os.close(fd)


def _same_file(fd: int, path: Path) -> bool:
    try:
        a, b = os.fstat(fd), os.stat(path)
    except FileNotFoundError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def _lock_fd(fd: int, path: Path) -> None:
    try:
        if sys.platform == "win32":  # pragma: no cover - Windows
            import msvcrt

            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
        else:
            import fcntl

            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        try:
            holder = os.read(fd, 32).decode("ascii", "replace").strip()
        except OSError:  # Windows: the holder's locked byte cannot be read
            holder = ""
        raise LockedError(f"{path} is locked by another process"
                          + (f" (pid {holder})" if holder.isdigit() else "")) from None
