"""Output files that are complete or absent, never half written.

Each output is written to a hidden temporary file beside its target (same directory, so the
rename cannot cross filesystems), flushed to disk, and renamed over the target in one step.
On any failure (a full disk, an interrupt) the temporary file is removed and the target is
left as it was. Nothing goes to ``/tmp``.
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO


class OutputError(Exception):
    """An output could not be written; the message names it, the file and the reason."""


def describe(exc: OSError) -> str:
    """The OS's reason in words, e.g. ``No space left on device``."""
    return exc.strerror or (errno.errorcode.get(exc.errno or 0) if exc.errno else None) or str(exc)


def temp_beside(target: Path) -> Path:
    """Create and return a fresh hidden file next to ``target``, with the same suffix.

    The suffix is kept because ffmpeg picks the container by it. The file is created with
    mode 0666 less the umask, as the target would be.
    """
    target = Path(target)
    while True:
        path = target.with_name(f".{target.stem}-{secrets.token_hex(4)}.tmp{target.suffix}")
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return path


def open_for_writing(path: Path) -> BinaryIO:
    """Open a temporary output file for writing (the one place outputs are opened)."""
    return open(path, "wb")


def fsync(path: Path) -> None:
    """Flush ``path``'s data to the disk (before it is renamed into place)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def replacing(target: Path, what: str) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it into place when the block ends.

    If the block raises, the temporary file is removed and the exception propagates; an
    ``OSError`` (the block's or the rename's) becomes :class:`OutputError` naming ``what``
    and the target.
    """
    target = Path(target)
    try:
        tmp = temp_beside(target)
    except OSError as exc:
        raise OutputError(f"cannot write {what} {target}: {describe(exc)}") from None
    try:
        yield tmp
        fsync(tmp)
        os.replace(tmp, target)
    except OSError as exc:
        raise OutputError(f"cannot write {what} {target}: {describe(exc)}") from None
    finally:
        tmp.unlink(missing_ok=True)  # gone already after a successful rename


def write_bytes(target: Path, data: bytes, what: str) -> None:
    """Write ``data`` to ``target`` atomically (see :func:`replacing`)."""
    with replacing(target, what) as tmp, open_for_writing(tmp) as f:
        f.write(data)
