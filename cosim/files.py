"""Reading a file the user names: a regular file only, and at most a stated size.

A path on the command line or in a scenario may name anything: ``/dev/zero`` (endless),
a FIFO (``open`` blocks until a writer comes), a directory, a terminal. Every reader of a
user's file goes through :func:`open_regular` (or :func:`read_bounded`), which opens it
without blocking (``O_NONBLOCK``: a FIFO opens at once; a regular file ignores the flag),
refuses anything that is not a regular file from the open descriptor's own ``fstat`` (no
race between a check and the open), and reads at most ``limit`` + 1 bytes, so a file
that grows past its limit while read is refused too.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import BinaryIO

__all__ = ["open_regular", "read_bounded"]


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
