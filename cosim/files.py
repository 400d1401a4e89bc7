"""Reading a file the user names: a regular file only, and at most a stated size.

A path on the command line or in a scenario may name anything: ``/dev/zero`` (endless),
a FIFO (``open`` blocks until a writer comes), a directory, a terminal. Every reader of a
user's file goes through :func:`open_regular` (or :func:`read_regular`), which opens it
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

__all__ = ["open_regular", "read_regular"]


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def open_regular(path: str | Path, what: str, error: type[Exception]) -> BinaryIO:
    """Open ``path`` for reading in binary mode if it is a regular file.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        How the message names it ("scenario file", "recording").
    error : exception class
        Raised, with one line naming ``what`` and ``path``, if the file is missing,
        unreadable or not a regular file.
    """
    p = str(path)
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
                     | getattr(os, "O_BINARY", 0))
    except FileNotFoundError:
        raise error(f"{what} {p!r} not found") from None
    except IsADirectoryError:
        raise error(f"{what} {p!r} is a directory, not a file") from None
    except OSError as exc:
        raise error(f"{what} {p!r}: {exc.strerror or exc}") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise error(f"{what} {p!r} is {_kind(mode)}, not a regular file")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_regular(path: str | Path, what: str, error: type[Exception],
                 limit: int | None = None) -> bytes:
    """Return the bytes of the regular file ``path``, refusing one over ``limit`` bytes.

    The size is checked before reading (``fstat``) and again by reading at most
    ``limit`` + 1 bytes. ``error`` is raised as in :func:`open_regular`; the size message
    gives the limit.
    """
    with open_regular(path, what, error) as f:
        try:
            if limit is not None:
                size = os.fstat(f.fileno()).st_size
                data = f.read(limit + 1) if size <= limit else b""
                if size > limit or len(data) > limit:
                    raise error(f"{what} {str(path)!r} is {max(size, len(data))} bytes; "
                                f"the limit is {limit}")
                return data
            return f.read()
        except OSError as exc:
            raise error(f"{what} {str(path)!r}: {exc.strerror or exc}") from None
