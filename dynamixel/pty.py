"""The one pty transport: devices on a pseudo-terminal that any Dynamixel client opens.

CPython only (``os.openpty``, ``termios``, threads); the firmware never imports it. The
simulator (``sim.PtyServer``) and the firmware node's PC runner (``firmware_proto.pc``)
both serve through it.

``PtyPort`` is the device end. Clients open its :attr:`~PtyPort.path` (``/dev/pts/N``)
as if it were a USB serial adapter (``dynamixel_sdk.PortHandler(path)``). It keeps its own
handle on the slave open, so clients can open and close the port without the master
ever reading end-of-file (shared/NOTES.md).

**A full buffer drops, it never blocks.** When the client is not reading and the pty's
buffer is full, :meth:`PtyPort.write` writes what fits and drops the rest, counting it
in ``overflow_bytes``. That is what the hardware does: a servo transmits its status
packet whether or not anyone listens, and an adapter whose receive buffer is full loses
bytes. Waiting instead (what ``firmware_proto/pc.py`` used to do) would stop the devices'
clock while a client is slow and let a client that stopped reading freeze the host, its
watchdog and its ``stop()``.

``PtyHost`` serves a port from a background thread: ``start() -> path``, ``stop()``,
``request_stop()`` (safe from a signal handler), ``serve_forever()`` (in the calling
thread), a context manager; a subclass implements ``_serve()``, which loops until
``stopping`` is set and may block in :meth:`PtyHost.wait`. A failure in the loop is kept
in ``error`` (never lost with the thread) and closes the port.

``client_in_process=True``: the client runs in this process. dynamixel_sdk busy-waits for
replies, holding the GIL between syscalls; at CPython's default 5 ms switch interval the
serving thread can wait that long for the GIL at each step, close to the SDK's receive
timeout (a few ms with a low latency timer). While such a host serves from its thread,
the interval is lowered to 0.5 ms; ``stop()`` restores it.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import select
import sys
import termios
import threading
import tty
from types import TracebackType

# termios speed constants -> bits per second (B4500000 does not exist: such a rate reads
# back as BOTHER, unknown).
_SPEEDS = {
    getattr(termios, name): int(name[1:])
    for name in dir(termios)
    if name.startswith("B") and name[1:].isdigit()
}
SWITCH_INTERVAL_S = 0.0005
"""The GIL switch interval while an in-process client is served (see the module)."""


class PtyPort:
    """The device end of a pty (non-blocking master; the slave kept open here too)."""

    def __init__(self) -> None:
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        flags = fcntl.fcntl(self.master, fcntl.F_GETFL)
        fcntl.fcntl(self.master, fcntl.F_SETFL, flags | os.O_NONBLOCK)
        self.path = os.ttyname(self._slave)
        self.overflow_bytes = 0
        self.closed = False

    def fileno(self) -> int:
        """The master's descriptor (for select)."""
        return self.master

    def read(self, size: int = 4096) -> bytes:
        """What the client wrote since the last read; ``b""`` when nothing is there."""
        if self.closed:
            return b""
        try:
            return os.read(self.master, size)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError as exc:
            if exc.errno == errno.EIO:  # no client has the slave open right now
                return b""
            raise

    def write(self, data: bytes) -> int:
        """Send ``data`` to the client: what fits now; the rest is dropped (see module)."""
        if self.closed or not data:
            return 0
        try:
            written = os.write(self.master, data)
        except (BlockingIOError, InterruptedError):
            written = 0
        except OSError as exc:
            if exc.errno != errno.EIO:
                raise
            written = 0
        if written < len(data):
            self.overflow_bytes += len(data) - written
        return written

    def line_baudrate(self) -> int | None:
        """The baud rate the client set on its end, if termios can tell (a pty ignores it)."""
        if self.closed:
            return None
        try:
            return _SPEEDS.get(termios.tcgetattr(self._slave)[5])
        except termios.error:
            return None

    def close(self) -> None:
        """Close both ends: clients then see the port vanish (an unplugged adapter)."""
        if self.closed:
            return
        self.closed = True
        for fd in (self.master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)


class PtyHost:
    """A :class:`PtyPort` served by a loop (``_serve``), in a thread or the caller's."""

    def __init__(self, client_in_process: bool = False) -> None:
        self.client_in_process = client_in_process
        self._old_switch_interval: float | None = None
        self._port: PtyPort | None = None
        self.stopping = threading.Event()
        self.error: BaseException | None = None
        self._thread: threading.Thread | None = None
        self._wake_r, self._wake_w = -1, -1
        self._closed = threading.Event()

    @property
    def port(self) -> PtyPort:
        """The pty (opened on first use)."""
        if self._port is None:
            self._port = PtyPort()
            self._wake_r, self._wake_w = os.pipe()
        return self._port

    @property
    def path(self) -> str:
        """The device path clients open."""
        return self.port.path

    @property
    def running(self) -> bool:
        """True while the serving thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def _serve(self) -> None:
        raise NotImplementedError

    def wait(self, timeout: float) -> bool:
        """Block until the client writes, a wake-up, or ``timeout``; True if bytes came."""
        port = self.port
        if port.closed:
            return False
        ready, _, _ = select.select([port.master, self._wake_r], [], [], max(timeout, 0.0))
        if self._wake_r in ready:
            with contextlib.suppress(OSError):
                os.read(self._wake_r, 64)
        return port.master in ready

    def serve_forever(self) -> None:
        """Run the loop in this thread until :meth:`request_stop` (or a failure)."""
        self.port  # noqa: B018 - opens the pty before serving
        try:
            self._serve()
        except BaseException as exc:  # kept for stop(); the thread must not die silently
            self.error = exc
            self.close()
            raise

    def _run(self) -> None:
        with contextlib.suppress(BaseException):
            self.serve_forever()

    def start(self) -> str:
        """Serve from a background thread; returns the device path for clients."""
        if self._thread is not None:
            raise RuntimeError(f"{type(self).__name__}.start() called twice")
        path = self.path
        if self.client_in_process:
            self._old_switch_interval = sys.getswitchinterval()
            sys.setswitchinterval(min(self._old_switch_interval, SWITCH_INTERVAL_S))
        self._thread = threading.Thread(target=self._run, name=type(self).__name__, daemon=True)
        self._thread.start()
        return path

    def request_stop(self) -> None:
        """Ask the loop to end (safe from a signal handler)."""
        self.stopping.set()
        if self._wake_w >= 0:
            with contextlib.suppress(OSError):
                os.write(self._wake_w, b"x")

    def close(self) -> None:
        """Close the pty now (the loop ends at its next turn)."""
        if self._port is not None:
            self._port.close()
        self._closed.set()

    def wait_closed(self, timeout: float | None = None) -> bool:
        """Block until the pty has been closed (``close``, ``stop``, or a failure)."""
        return self._closed.wait(timeout)

    def stop(self) -> None:
        """Stop the loop, join the thread, close the pty and the wake-up pipe."""
        self.request_stop()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self.close()
        for fd in (self._wake_r, self._wake_w):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._wake_r = self._wake_w = -1
        if self._old_switch_interval is not None:
            sys.setswitchinterval(self._old_switch_interval)
            self._old_switch_interval = None

    def __enter__(self) -> PtyHost:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()
