"""Input files: regular files only, opened without blocking and read within a bound.

A FIFO, a socket, a terminal or a device given where a file is expected hangs a plain
``open()`` (a FIFO's waits for a writer) or a read (``/dev/zero`` never ends). So every
input file of the project is opened here with ``O_NONBLOCK`` (which never waits), checked
with ``fstat`` to be a regular file, and only then read, blocking again, at most a stated
number of bytes. What is not a regular file raises :class:`NotRegularFile`, an ``OSError``
whose ``strerror`` says what the path is, so the readers' existing ``OSError`` handling
names the file in one line. Standard library only: ``controller`` and ``capture`` use it.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path
from typing import IO, Any

_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
)


def kind_of(mode: int) -> str:
    """What a non-regular file of ``st_mode`` ``mode`` is, in words."""
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


class NotRegularFile(OSError):
    """The path is a directory, FIFO, socket or device where a regular file is expected."""

    def __init__(self, path: str | Path, mode: int) -> None:
        super().__init__(
            errno.EINVAL, f"is {kind_of(mode)}, not a regular file; give a file", str(path)
        )


def problem(path: str | Path) -> str | None:
    """Why ``path`` cannot be read as a file (``does not exist``, ``is a FIFO ...``), or
    ``None`` for a regular file. Only ``stat``: it never opens, so it never blocks."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return "does not exist"
    except OSError as exc:
        return f"cannot be read ({exc.strerror or exc})"
    if not stat.S_ISREG(st.st_mode):
        return NotRegularFile(path, st.st_mode).strerror
    return None


def open_regular(path: str | Path, mode: str = "rb", encoding: str | None = None) -> IO[Any]:
    """``path`` opened for reading (``mode`` ``rb`` or ``r``), refused unless it is a
    regular file; the open itself never waits (``O_NONBLOCK``)."""
    if mode not in ("rb", "r"):
        raise ValueError(f"open_regular reads only ('rb' or 'r'), got mode {mode!r}")
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise NotRegularFile(path, st.st_mode)
        os.set_blocking(fd, True)
        return os.fdopen(fd, mode, encoding=encoding if mode == "r" else None)
    except BaseException:
        os.close(fd)
        raise


def read_bytes(path: str | Path, limit: int | None = None) -> bytes:
    """The bytes of the regular file ``path``; with ``limit``, at most ``limit + 1`` of
    them (one more than allowed, so the caller can tell a file over its limit)."""
    with open_regular(path) as f:
        return f.read() if limit is None else f.read(limit + 1)


def read_text(path: str | Path, limit: int | None = None, encoding: str = "utf-8") -> str:
    """The text of the regular file ``path``; with ``limit``, at most ``limit + 1``
    characters. ``UnicodeDecodeError`` for text that is not ``encoding``."""
    with open_regular(path, "r", encoding=encoding) as f:
        return f.read() if limit is None else f.read(limit + 1)


def file_size(path: str | Path) -> int:
    """The size in bytes of the regular file ``path`` (refused otherwise), without reading it."""
    with open_regular(path) as f:
        return os.fstat(f.fileno()).st_size
