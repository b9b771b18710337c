"""An in-process transport: a pyserial port object wired straight to a :class:`SimBus`.

For fast unit tests the bus needs no pty and no thread: :class:`SimSerial` is a
``serial.SerialBase`` whose writes go into the bus and whose reads return the status
packets whose time has come on the bus clock (so wire timing, latency jitter and a
simulated clock all still apply). The same device code sits behind it as behind the pty.

Register a bus under a name and open it by URL, as pyserial does for ``loop://``::

    url = register_bus(bus)                 # "sim://bus0"
    port = serial.serial_for_url(url)       # needs register_url_handler() once
    # or, without URL handling:  port = SimSerial(url)

``dynamixel_sdk.PortHandler.setupPort`` builds ``serial.Serial`` itself, so an SDK client
needs a PortHandler subclass whose ``setupPort`` calls ``serial.serial_for_url``.
"""

from __future__ import annotations

import heapq
import itertools
import threading
import time

import serial

from sim.bus import SimBus

_REGISTRY: dict[str, SimBus] = {}
_REGISTRY_LOCK = threading.Lock()
_NAMES = itertools.count()


def register_bus(bus: SimBus, name: str | None = None) -> str:
    """Make ``bus`` reachable as ``sim://NAME``; returns the URL."""
    with _REGISTRY_LOCK:
        if name is None:
            name = f"bus{next(_NAMES)}"
        _REGISTRY[name] = bus
    return f"sim://{name}"


def unregister_bus(url_or_name: str) -> None:
    """Forget a registered bus (ports already open keep working)."""
    name = url_or_name.split("://", 1)[-1]
    with _REGISTRY_LOCK:
        _REGISTRY.pop(name, None)


def register_url_handler() -> None:
    """Let ``serial.serial_for_url("sim://NAME")`` find this module's port class."""
    if "sim.urlhandler" not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append("sim.urlhandler")


class SimSerial(serial.SerialBase):
    """A pyserial port whose other end is a simulated bus in this process."""

    is_open: bool

    def __init__(self, *args: object, **kwargs: object) -> None:
        self.bus: SimBus | None = None
        self._rx = bytearray()
        self._pending: list[tuple[float, int, bytes]] = []
        self._sequence = 0
        self._lock = threading.Lock()
        super().__init__(*args, **kwargs)

    # -- pyserial plumbing --------------------------------------------------------------

    def open(self) -> None:
        """Attach to the bus named by the port URL."""
        if self.is_open:
            raise serial.SerialException("Port is already open.")
        if self._port is None:
            raise serial.SerialException("Port must be configured before it can be used.")
        name = self.from_url(self._port)
        with _REGISTRY_LOCK:
            bus = _REGISTRY.get(name)
        if bus is None:
            raise serial.SerialException(
                f"no simulated bus registered as {self._port!r}; call sim.serial_port.register_bus"
            )
        self.bus = bus
        self.is_open = True
        self.reset_input_buffer()

    def from_url(self, url: str) -> str:
        """The bus name in ``sim://NAME``."""
        if "://" not in url:
            return url
        scheme, _, rest = url.partition("://")
        if scheme.lower() != "sim" or not rest:
            raise serial.SerialException(f"expected a URL of the form sim://NAME, got {url!r}")
        return rest.split("?", 1)[0]

    def _reconfigure_port(self, force_update: bool = False) -> None:
        """Baud rate, parity etc. mean nothing to an in-process wire."""

    def close(self) -> None:
        """Detach from the bus."""
        self.is_open = False
        self.bus = None

    def _update_rts_state(self) -> None:
        pass

    def _update_dtr_state(self) -> None:
        pass

    def _update_break_state(self) -> None:
        pass

    @property
    def cts(self) -> bool:
        return True

    @property
    def dsr(self) -> bool:
        return True

    @property
    def ri(self) -> bool:
        return False

    @property
    def cd(self) -> bool:
        return True

    # -- data ---------------------------------------------------------------------------

    def _bus(self) -> SimBus:
        if not self.is_open or self.bus is None:
            raise serial.PortNotOpenError()
        if self.bus.unplug_due(self.bus.clock.now()):
            raise serial.SerialException("the simulated bus was unplugged")
        return self.bus

    def _collect(self, bus: SimBus) -> None:
        now = bus.clock.now()
        for item in bus.poll(now):
            heapq.heappush(self._pending, (item.at, self._sequence, item.data))
            self._sequence += 1
        while self._pending and self._pending[0][0] <= now:
            self._rx.extend(heapq.heappop(self._pending)[2])

    @property
    def in_waiting(self) -> int:
        """Bytes that have arrived and not been read."""
        with self._lock:
            self._collect(self._bus())
            return len(self._rx)

    def read(self, size: int = 1) -> bytes:
        """Up to ``size`` bytes that have arrived, waiting per the port's timeout."""
        deadline = None if self._timeout is None else time.monotonic() + self._timeout
        while True:
            with self._lock:
                bus = self._bus()
                self._collect(bus)
                if len(self._rx) >= size or self._timeout == 0:
                    data = bytes(self._rx[:size])
                    del self._rx[:size]
                    return data
            if deadline is not None and time.monotonic() >= deadline:
                with self._lock:
                    data = bytes(self._rx[:size])
                    del self._rx[:size]
                    return data
            time.sleep(0.0001)

    def write(self, data: bytes) -> int:
        """Hand bytes to the bus; its replies are queued for their time."""
        with self._lock:
            bus = self._bus()
            for item in bus.receive(bytes(data)):
                heapq.heappush(self._pending, (item.at, self._sequence, item.data))
                self._sequence += 1
            return len(data)

    def reset_input_buffer(self) -> None:
        """Discard bytes that have arrived (replies still on the wire are kept)."""
        with self._lock:
            if self.bus is not None:
                self._collect(self.bus)
            self._rx.clear()

    def reset_output_buffer(self) -> None:
        """Nothing is ever waiting to be sent."""

    @property
    def out_waiting(self) -> int:
        return 0
