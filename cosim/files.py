"""Files a user names or a command rewrites: bounded reads of regular files, atomic writes.

:func:`read_bounded` reads an input file (a study, a scenario) only if it is a regular file
and at most ``limit`` bytes: ``/dev/zero``, a FIFO or a directory is refused before a byte
is read (a FIFO would block ``open``), and a file that grows past the limit while being read
is refused after ``limit + 1`` bytes.

:func:`write_atomic` and :func:`atomic_path` put a file in place by writing a temporary
file next to it and renaming it over the old one, so a reader (or a second command, or a
kill mid-write) sees the old file or the new one, never a mix.
"""

from __future__ import annotations

import contextlib
import os
import stat
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

__all__ = ["LockedError", "atomic_path", "check_writable_file", "exclusive_lock", "read_bounded",
           "write_atomic"]


def read_bounded(path: str | Path, limit: int) -> bytes:
    """Return the bytes of the regular file ``path`` if it holds at most ``limit`` bytes.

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
    p = Path(path)
    st = p.stat()  # follows a symlink: a link to a regular file is fine
    if not stat.S_ISREG(st.st_mode):
        raise ValueError("is not a regular file")
    if st.st_size > limit:
        raise ValueError(f"is {st.st_size} bytes; the limit is {limit}")
    with p.open("rb") as f:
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
