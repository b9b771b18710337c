"""Serve a :class:`sim.bus.SimBus` on a pseudo-terminal, in a background thread.

Any Dynamixel client opens the pty's slave path (``/dev/pts/N``) as if it were a USB
serial adapter: ``dynamixel_sdk.PortHandler(path)``, pyserial, a user's own tool. The pty
is the device-side package's one transport (:mod:`dynamixel.pty`): clients can open and
close the port without the master ever reading end-of-file, and a client that stops
reading loses bytes (``overflow_bytes``) instead of stalling the servos. Unplugging the
bus (fault ``unplug_at``) closes both ends: the client's next read or write fails as if
the adapter had been pulled.

The server reads back (termios) the baud rate the client set on its end of the pty: a servo
answers only if its Baud Rate register matches, and wire timing runs at that rate.
``baudrate`` is the servos' initial Baud Rate and the rate assumed when it cannot be read.

Usage::

    server = PtyServer(servos, wire_timing=False, baudrate=1_000_000, faults=None, seed=0)
    server = PtyServer.from_setup(setup)   # a sim.SimSetup, with optional overrides
    path = server.start()      # "/dev/pts/N"
    ...                        # talk to path with any Dynamixel client
    stats = server.stop()      # dict, see sim/README.md
"""

from __future__ import annotations

import heapq
import logging
import time
from collections.abc import Iterable

from dynamixel.pty import PtyHost
from sim.bus import SimBus
from sim.clock import RealClock
from sim.faults import FaultConfig
from sim.servo_base import SimServoBase
from sim.setup import SimSetup

log = logging.getLogger(__name__)

_SPIN_S = 0.0003  # the last fraction of a reply's delay: select alone is late
_IDLE_S = 0.05


class PtyServer(PtyHost):
    """A simulated Dynamixel bus on a pty, served by a background thread."""

    def __init__(
        self,
        servos: Iterable[SimServoBase],
        *,
        wire_timing: bool = False,
        baudrate: int = 1_000_000,
        faults: FaultConfig | None = None,
        seed: int = 0,
        client_in_process: bool = True,
    ) -> None:
        """``client_in_process``: the client runs in this process (it then shares the GIL
        with the serving thread, which lowers the switch interval while it serves, see
        :mod:`dynamixel.pty`, and yields while it waits out wire-timing delays).
        ``python -m sim`` passes False."""
        super().__init__(client_in_process)
        self.bus = SimBus(
            servos,
            baudrate=baudrate,
            wire_timing=wire_timing,
            faults=faults,
            seed=seed,
            clock=RealClock(),
        )
        self._final_stats: dict[str, object] | None = None

    @classmethod
    def from_setup(
        cls,
        setup: SimSetup,
        *,
        wire_timing: bool | None = None,
        faults: FaultConfig | None = None,
        seed: int | None = None,
        client_in_process: bool = True,
    ) -> PtyServer:
        """A server for a :class:`sim.SimSetup`; ``wire_timing``, ``faults`` (laid over the
        setup's, key by key) and ``seed`` override it."""
        setup = setup.with_overrides(wire_timing=wire_timing, faults=faults, seed=seed)
        return cls(
            setup.build_servos(),
            wire_timing=setup.wire_timing,
            baudrate=setup.baudrate,
            faults=setup.faults,
            seed=setup.seed,
            client_in_process=client_in_process,
        )

    @property
    def servos(self) -> dict[int, SimServoBase]:
        """The simulated servos by ID (their inspection methods take the bus lock)."""
        return self.bus.servos

    @property
    def overflow_bytes(self) -> int:
        """Reply bytes lost because the client was not reading (a full pty buffer)."""
        return self.port.overflow_bytes if self._port is not None else 0

    def start(self) -> str:
        """Open the pty, start serving; returns the device path for clients."""
        self.bus.start()
        return super().start()

    def stop(self) -> dict[str, object]:  # type: ignore[override]
        """Stop serving, close the pty; returns the final statistics. Idempotent."""
        if self._final_stats is not None:
            return self._final_stats
        super().stop()
        stats = self.bus.stats()
        stats["transport"] = "pty"
        stats["path"] = self._port.path if self._port is not None else None
        stats["overflow_bytes"] = self.overflow_bytes
        stats["server_error"] = None if self.error is None else repr(self.error)
        self._final_stats = stats
        return stats

    def wait_unplugged(self, timeout: float | None = None) -> bool:
        """Block until the pty has been closed by an unplug fault (or ``stop``)."""
        return self.wait_closed(timeout)

    def __enter__(self) -> PtyServer:
        self.start()
        return self

    # -- the serving thread -------------------------------------------------------------

    def _serve(self) -> None:
        queue: list[tuple[float, int, bytes]] = []
        sequence = 0
        bus = self.bus
        port = self.port
        while not self.stopping.is_set():
            now = time.monotonic()
            if bus.unplug_due(now):
                log.info("sim bus unplugged at %.3f s", now - bus.started_at)
                self.close()
                return
            readable = self._wait_for_work(self._next_timeout(queue, now), queue)
            now = time.monotonic()
            out = bus.receive(port.read(), now, port.line_baudrate()) if readable else bus.poll(now)
            for item in out:
                heapq.heappush(queue, (item.at, sequence, item.data))
                sequence += 1
            now = time.monotonic()
            due = []
            while queue and queue[0][0] <= now:
                due.append(heapq.heappop(queue)[2])
            if due:
                port.write(b"".join(due))  # one syscall: one GIL hand-off, not one each

    def _next_timeout(self, queue: list[tuple[float, int, bytes]], now: float) -> float:
        """Seconds until the next thing due: a queued reply, a half-parsed packet's timeout,
        the unplug fault (at most the idle wait)."""
        bus = self.bus
        timeout = _IDLE_S
        if queue:
            timeout = min(timeout, queue[0][0] - now)
        if bus.parser.pending:
            timeout = min(timeout, bus.packet_timeout_s)
        unplug = bus.unplug_time
        if unplug is not None:
            timeout = min(timeout, unplug - now)
        return timeout

    def _wait_for_work(self, timeout: float, queue: list[tuple[float, int, bytes]]) -> bool:
        """Wait up to ``timeout`` for bytes from the client; a wait shorter than the spin
        threshold spins to the first queued reply's time instead (select cannot sleep that
        precisely). True when the client's bytes are readable."""
        if timeout > _SPIN_S:
            return bool(self.wait(timeout))
        readable = bool(self.wait(0))
        if not readable and queue:
            yield_gil = self.client_in_process
            while time.monotonic() < queue[0][0]:
                if yield_gil:
                    time.sleep(0)  # let the client's thread have the GIL
        return readable

    def _run(self) -> None:
        try:
            self.serve_forever()
        except BaseException:  # kept in self.error for stop(); logged once here
            log.exception("sim pty server failed")
