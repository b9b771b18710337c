"""The serial port under the Dynamixel driver: opened exclusively, and watched for going away.

One controller per port: :func:`open_exclusive` opens the device with pyserial's
``exclusive=True`` (a ``flock(LOCK_EX | LOCK_NB)`` on the descriptor), so a second
controller, in this process or another, is refused with :class:`~controller.bus.PortInUse`
naming the port and, from ``/proc/locks``, the process that holds it (its pid and program
name, never its arguments).

"The port is gone" is what the operating system says, never a guess from missing replies:
:func:`gone_reason` checks that the device node still exists and the descriptor is still
open, and :func:`io_error_reason` reads the errno of an I/O exception (EIO, ENXIO, ENODEV,
EBADF: the adapter was unplugged or the pty's other end closed).

A port may also be a pyserial URL (``socket://HOST:PORT`` for a networked adapter,
``rfc2217://``, or a handler a program registers, such as the simulator's in-process
``sim://NAME``, which the tests run on the simulator's own clock): it is opened with
``serial.serial_for_url``; there is no device node to lock, so the transport itself decides
who may connect.
"""

from __future__ import annotations

import errno
import os
import re
import select
import time
from pathlib import Path

import serial

from controller.bus import PortInUse

GONE_ERRNOS = frozenset({errno.EIO, errno.ENXIO, errno.ENODEV, errno.EBADF, errno.ENOENT})
"""errno values with which the OS says a serial device is no longer there."""

WRITE_TIMEOUT_S = 1.0
"""A write that the port does not take within this long (nobody reads the other end, a hung
adapter) fails instead of blocking: a packet is at most a few hundred bytes."""

_LOCK_LINE = re.compile(r"^\d+:\s+FLOCK\s+\S+\s+WRITE\s+(\d+)\s+([0-9a-f]+):([0-9a-f]+):(\d+)\s")


def lock_holder(path: str) -> int | None:
    """The pid holding an exclusive ``flock`` on the device ``path``, from ``/proc/locks``."""
    try:
        st = os.stat(path)
        text = Path("/proc/locks").read_text(encoding="ascii", errors="replace")
    except OSError:
        return None
    for line in text.splitlines():
        m = _LOCK_LINE.match(line)
        if m is None:
            continue
        pid, major, minor, inode = int(m[1]), int(m[2], 16), int(m[3], 16), int(m[4])
        if (major, minor, inode) == (os.major(st.st_dev), os.minor(st.st_dev), st.st_ino):
            return pid
    return None


def describe_pid(pid: int) -> str:
    """``pid`` with its program name (``/proc/PID/comm``), never its arguments: a command
    line can hold a secret (``serve --token ...``), and this text goes to stderr and reports."""
    try:
        name = Path(f"/proc/{pid}/comm").read_text(encoding="utf-8", errors="replace").strip()
    except OSError:
        return f"pid {pid}"
    name = "".join(c for c in name if c.isprintable())
    return f"pid {pid} ({name})" if name else f"pid {pid}"


def is_url(path: str) -> bool:
    """True for a pyserial URL (``scheme://...``) rather than a device path."""
    return "://" in path


def open_exclusive(path: str, baudrate: int) -> serial.Serial:
    """Open ``path`` raw, non-blocking reads (timeout 0), holding an exclusive lock.

    Writes give up after :data:`WRITE_TIMEOUT_S` (``serial.SerialTimeoutException``).

    Raises :class:`PortInUse` if another open file holds the lock, and lets pyserial's
    ``SerialException`` through for every other failure (no such device, permissions). A
    URL (:func:`is_url`) is opened by ``serial.serial_for_url``, without a lock.
    """
    if is_url(path):
        return serial.serial_for_url(
            path, baudrate=baudrate, timeout=0, write_timeout=WRITE_TIMEOUT_S
        )
    try:
        return serial.Serial(
            port=path,
            baudrate=baudrate,
            bytesize=serial.EIGHTBITS,
            timeout=0,
            write_timeout=WRITE_TIMEOUT_S,
            exclusive=True,
        )
    except serial.SerialException as exc:
        if exc.errno not in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES):
            raise
        if exc.errno == errno.EACCES and "lock" not in str(exc).lower():
            raise
        holder = lock_holder(path)
        who = describe_pid(holder) if holder is not None else "another process"
        if holder == os.getpid():
            who = f"this process (pid {holder}): a bus on it is still open"
        raise PortInUse(
            f"port {path} is in use by {who}; one controller per port: stop the other "
            "controller (or close its bus) first",
            holder,
        ) from None


def write_all(ser: serial.Serial, data: bytes, timeout_s: float = WRITE_TIMEOUT_S) -> int:
    """Write all of ``data`` to the open port ``ser``; ``SerialTimeoutException`` only when
    the port takes no byte for ``timeout_s`` (a full buffer nobody reads).

    pyserial's own ``write`` also raises its timeout after a write that went through whole,
    when the process was stopped between its start and its check (``kill -STOP``, a machine
    that stalled for a second): the controller would take a working port for a hung one.
    Here a timeout is a port found not writable at the deadline, never the time alone.
    A port without a descriptor (a pyserial URL transport such as ``sim://`` or
    ``socket://``) is written by its own ``write``, which has no such pause to misread.
    """
    if getattr(ser, "fd", None) is None:
        written = ser.write(data)
        return len(data) if written is None else int(written)
    view = memoryview(data)
    deadline = time.monotonic() + timeout_s
    while view:
        try:
            view = view[os.write(ser.fd, view) :]
        except BlockingIOError:
            pass
        except InterruptedError:
            continue
        except OSError as exc:
            raise serial.SerialException(f"write failed: {exc}") from exc
        if not view:
            break
        _, ready, _ = select.select([], [ser.fd], [], max(deadline - time.monotonic(), 0.0))
        if not ready:  # polled even past the deadline: a pause alone is no timeout
            raise serial.SerialTimeoutException("Write timeout")
    return len(data)


def io_error_reason(exc: BaseException) -> str | None:
    """The OS's word that the port is gone, if ``exc`` (from pyserial or the SDK) says so."""
    code = getattr(exc, "errno", None)
    if code in GONE_ERRNOS:
        return os.strerror(code)
    text = str(exc)
    # pyserial wraps os errors in SerialException messages: "write failed: [Errno 5] ..."
    m = re.search(r"\[Errno (\d+)\]", text)
    if m and int(m[1]) in GONE_ERRNOS:
        return os.strerror(int(m[1]))
    if "device disconnected" in text or "returned no data" in text:
        return "the device reports readiness to read but returns no data (disconnected)"
    if isinstance(exc, TypeError | AttributeError):  # the SDK reading a port already closed
        return "the port's descriptor is closed"
    return None


def gone_reason(path: str, ser: serial.Serial | None) -> str | None:
    """Why the port ``path`` (open as ``ser``) is gone, or None if the OS still has it."""
    if ser is None or not ser.is_open:
        return "the port's descriptor is closed"
    if is_url(path):
        return None  # no descriptor or device node: its own reads and writes say so
    if ser.fd is None:
        return "the port's descriptor is closed"
    try:
        os.fstat(ser.fd)
    except OSError as exc:
        return os.strerror(exc.errno or errno.EBADF)
    if path.startswith("/dev/") and not os.path.exists(path):
        return f"the device node {path} is gone"
    return None
