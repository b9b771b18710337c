"""Serve a :class:`sim.bus.SimBus` on a pseudo-terminal, in a background thread.

Any Dynamixel client opens the pty's slave path (``/dev/pts/N``) as if it were a USB
serial adapter: ``dynamixel_sdk.PortHandler(path)``, pyserial, a user's own tool. The
server keeps its own handle on the slave open, so clients can open and close the port
without the master side ever reading end-of-file (see shared/NOTES.md). Unplugging the bus
(fault ``unplug_at``) closes both ends: the client's next read or write fails as if the
adapter had been pulled.

The server reads back (termios) the baud rate the client set on its end of the pty: a servo
answers only if its Baud Rate(8) matches, and wire timing runs at that rate. ``baudrate``
is the servos' initial Baud Rate register and the rate assumed when it cannot be read.

Usage::

    server = PtyServer(servos, wire_timing=False, baudrate=1_000_000, faults=None, seed=0)
    path = server.start()      # "/dev/pts/N"
    ...                        # talk to path with any Dynamixel client
    stats = server.stop()      # dict, see sim/README.md
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import heapq
import logging
import os
import select
import sys
import termios
import threading
import time
import tty
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import TracebackType
from typing import Any

from sim.bus import SimBus
from sim.clock import RealClock
from sim.faults import FaultConfig
from sim.servo import SimServo

log = logging.getLogger(__name__)

# termios speed constants -> bits per second (B4500000 does not exist: such a rate reads
# back as BOTHER, unknown, and the bus's configured rate is assumed).
_SPEEDS = {
    getattr(termios, name): int(name[1:])
    for name in dir(termios)
    if name.startswith("B") and name[1:].isdigit()
}
_SPIN_S = 0.0003  # the last fraction of a reply's delay: select alone is late
# The SDK busy-waits for replies in the client's thread while holding the GIL between
# syscalls; with CPython's default 5 ms switch interval the serving thread can wait that
# long for the GIL at each step. While a server runs in-process the interval is lowered.
_SWITCH_INTERVAL_S = 0.0005
_IDLE_S = 0.05


class PtyServer:
    """A simulated Dynamixel bus on a pty, served by a background thread."""

    def __init__(
        self,
        servos: Iterable[SimServo],
        *,
        wire_timing: bool = False,
        baudrate: int = 1_000_000,
        faults: FaultConfig | None = None,
        seed: int = 0,
        client_in_process: bool = True,
    ) -> None:
        """``client_in_process``: the client runs in this process (it then shares the GIL
        with the serving thread, which lowers the switch interval while it serves and
        yields while it waits out wire-timing delays). ``python -m sim`` passes False."""
        self.client_in_process = client_in_process
        self.bus = SimBus(
            servos,
            baudrate=baudrate,
            wire_timing=wire_timing,
            faults=faults,
            seed=seed,
            clock=RealClock(),
        )
        self.path: str | None = None
        self.error: BaseException | None = None
        self.overflow_bytes = 0
        self._master = -1
        self._slave = -1
        self._wake_r = -1
        self._wake_w = -1
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()
        self._closed = threading.Event()
        self._final_stats: dict[str, object] | None = None
        self._old_switch_interval: float | None = None

    @classmethod
    def from_head(
        cls,
        head: str | Path | Mapping[str, Any] | None = None,
        *,
        wire_timing: bool | None = None,
        faults: FaultConfig | None = None,
        seed: int | None = None,
        client_in_process: bool = True,
    ) -> PtyServer:
        """A server for the servos of a head file (a path, its parsed TOML, or None for the
        default head).

        ``wire_timing``, ``faults`` and ``seed`` override the head's ``[sim]`` table
        (faults are laid over the head's, key by key).
        """
        from sim.head import load_setup  # late: head.py imports this module's users

        setup = load_setup(head)
        config = setup.faults if faults is None else setup.faults.merged(faults)
        return cls(
            setup.build_servos(),
            wire_timing=setup.wire_timing if wire_timing is None else wire_timing,
            baudrate=setup.baudrate,
            faults=config,
            seed=setup.seed if seed is None else seed,
            client_in_process=client_in_process,
        )

    @property
    def servos(self) -> dict[int, SimServo]:
        """The simulated servos by ID (their inspection methods take the bus lock)."""
        return self.bus.servos

    @property
    def running(self) -> bool:
        """True while the serving thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> str:
        """Open the pty, start serving; returns the device path for clients."""
        if self._thread is not None:
            raise RuntimeError("PtyServer.start() called twice")
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        flags = fcntl.fcntl(self._master, fcntl.F_GETFL)
        fcntl.fcntl(self._master, fcntl.F_SETFL, flags | os.O_NONBLOCK)
        self._wake_r, self._wake_w = os.pipe()
        self.path = os.ttyname(self._slave)
        self.bus.start()
        if self.client_in_process:
            self._old_switch_interval = sys.getswitchinterval()
            sys.setswitchinterval(min(self._old_switch_interval, _SWITCH_INTERVAL_S))
        self._thread = threading.Thread(target=self._serve, name="sim-pty", daemon=True)
        self._thread.start()
        return self.path

    def stop(self) -> dict[str, object]:
        """Stop serving, close the pty; returns the final statistics. Idempotent."""
        if self._final_stats is not None:
            return self._final_stats
        self._stopping.set()
        if self._wake_w >= 0:
            with contextlib.suppress(OSError):
                os.write(self._wake_w, b"x")
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._close_pty()
        if self._old_switch_interval is not None:
            sys.setswitchinterval(self._old_switch_interval)
            self._old_switch_interval = None
        for fd in (self._wake_r, self._wake_w):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._wake_r = self._wake_w = -1
        stats = self.bus.stats()
        stats["transport"] = "pty"
        stats["path"] = self.path
        stats["overflow_bytes"] = self.overflow_bytes
        stats["server_error"] = None if self.error is None else repr(self.error)
        self._final_stats = stats
        return stats

    def wait_unplugged(self, timeout: float | None = None) -> bool:
        """Block until the pty has been closed by an unplug fault (or ``stop``)."""
        return self._closed.wait(timeout)

    def __enter__(self) -> PtyServer:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    # -- the serving thread -------------------------------------------------------------

    def _close_pty(self) -> None:
        for fd in (self._master, self._slave):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = -1
        self._closed.set()

    def _serve(self) -> None:
        queue: list[tuple[float, int, bytes]] = []
        sequence = 0
        bus = self.bus
        try:
            while not self._stopping.is_set():
                now = time.monotonic()
                if bus.unplug_due(now):
                    log.info("sim bus unplugged at %.3f s", now - bus.started_at)
                    self._close_pty()
                    return
                timeout = _IDLE_S
                if queue:
                    timeout = min(timeout, queue[0][0] - now)
                if bus.parser.pending:
                    timeout = min(timeout, bus.packet_timeout_s)
                unplug = bus.unplug_time
                if unplug is not None:
                    timeout = min(timeout, unplug - now)
                if timeout > _SPIN_S:
                    ready, _, _ = select.select([self._master, self._wake_r], [], [], timeout)
                else:
                    ready, _, _ = select.select([self._master, self._wake_r], [], [], 0)
                    if not ready and queue:
                        yield_gil = self.client_in_process
                        while time.monotonic() < queue[0][0]:
                            if yield_gil:
                                time.sleep(0)  # let the client's thread have the GIL
                now = time.monotonic()
                if self._master in ready:
                    out = bus.receive(self._read(), now, self._line_rate())
                    for item in out:
                        heapq.heappush(queue, (item.at, sequence, item.data))
                        sequence += 1
                else:
                    for item in bus.poll(now):
                        heapq.heappush(queue, (item.at, sequence, item.data))
                        sequence += 1
                now = time.monotonic()
                due = []
                while queue and queue[0][0] <= now:
                    due.append(heapq.heappop(queue)[2])
                if due:
                    self._write(b"".join(due))  # one syscall: one GIL hand-off, not one each
        except BaseException as exc:  # the thread must not die silently
            log.exception("sim pty server failed")
            self.error = exc
            self._close_pty()

    def _line_rate(self) -> int | None:
        """The baud rate the client set on the slave side, if termios can tell."""
        try:
            return _SPEEDS.get(termios.tcgetattr(self._slave)[5])
        except termios.error:
            return None

    def _read(self) -> bytes:
        try:
            return os.read(self._master, 4096)
        except BlockingIOError:
            return b""
        except OSError as exc:
            if exc.errno == errno.EIO:  # no client has the slave open right now
                return b""
            raise

    def _write(self, data: bytes) -> None:
        try:
            written = os.write(self._master, data)
        except BlockingIOError:
            written = 0
        except OSError as exc:
            if exc.errno != errno.EIO:
                raise
            written = 0
        if written < len(data):
            # Nobody is reading: a real adapter's receive buffer overflows the same way.
            self.overflow_bytes += len(data) - written
