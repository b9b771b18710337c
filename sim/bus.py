"""The simulated bus, independent of any transport: bytes in, timed status packets out.

:class:`SimBus` owns the servos, the shared parser and dispatcher of their protocol (2.0,
or 1.0 for AX/MX servos; one bus runs one), the fault injector and the wire-timing model.
A transport (the pty server, the in-process pyserial port) hands it received bytes with
:meth:`SimBus.receive` and writes each returned :class:`Outgoing` chunk when its time
comes.

Wire timing (optional): a real half-duplex bus at ``baudrate`` moves 10 bits per byte
(start, 8 data, stop). An instruction the client wrote at ``t`` has fully arrived at
``t + 10 * len / baudrate``; each servo then waits its Return Delay Time and sends its
status packet, which has fully arrived at the client ``10 * len / baudrate`` later.
Replies to one instruction (broadcast ping, sync and bulk read) follow each other on the
line in order; the parts of a fast sync/bulk read follow the first with no return delay.
Without wire timing, replies are available at once. Latency jitter is added on top and
never reorders replies.

Faults are drawn per expected status packet (a fast read's part counts as one), so the
counts reconcile with what a client sees: for every servo, ``replies_expected`` =
``replies`` + ``drop`` + ``silenced`` (a corrupted reply is sent, damaged).
"""

from __future__ import annotations

import threading
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass

from dynamixel.dispatch import Dispatcher
from dynamixel.packet import Packet, StreamParser
from dynamixel.protocols import device_protocol
from sim.clock import Clock, RealClock
from sim.faults import REPLY_FAULT_KINDS, FaultConfig, FaultCounter, ReplyInjector
from sim.servo_base import SimServoBase

BITS_PER_BYTE = 10
DEFAULT_PACKET_TIMEOUT_S = 0.005


@dataclass(frozen=True)
class Outgoing:
    """Bytes to put on the line at time ``at`` (the bus clock's seconds)."""

    at: float
    data: bytes
    servo_id: int


def wire_seconds(n_bytes: int, baudrate: int) -> float:
    """Seconds ``n_bytes`` take on a UART line at ``baudrate`` (10 bits a byte)."""
    return n_bytes * BITS_PER_BYTE / baudrate


class SimBus:
    """Servos on one simulated bus (``protocol`` None: the servos' own; mixed is refused)."""

    def __init__(
        self,
        servos: Iterable[SimServoBase],
        *,
        protocol: int | None = None,
        baudrate: int = 1_000_000,
        wire_timing: bool = False,
        faults: FaultConfig | None = None,
        seed: int = 0,
        clock: Clock | None = None,
        packet_timeout_s: float = DEFAULT_PACKET_TIMEOUT_S,
    ) -> None:
        if baudrate <= 0:
            raise ValueError(f"baudrate must be positive, got {baudrate}")
        self.clock: Clock = clock or RealClock()
        self.baudrate = baudrate
        self.line_baudrate = baudrate
        self.wire_timing = wire_timing
        self.faults = faults or FaultConfig()
        self.seed = seed
        self.packet_timeout_s = packet_timeout_s
        self.lock = threading.RLock()
        servos = list(servos)
        protocols = sorted({servo.protocol for servo in servos})
        if len(protocols) > 1:
            raise ValueError(
                "servos speaking Protocol 1.0 and 2.0 cannot share one bus: one wire runs "
                "one protocol"
            )
        self.protocol = protocol or (protocols[0] if protocols else 2)
        self.parser: StreamParser = device_protocol(self.protocol).parser()
        self.dispatcher = Dispatcher(protocol=self.protocol)
        self.servos: dict[int, SimServoBase] = {}
        for servo in servos:
            self.add(servo)
        self.fault_counter = FaultCounter()
        self._injector = ReplyInjector(self.faults, seed, self.fault_counter)
        self.bytes_received = 0
        self.bytes_sent = 0
        self.packets_received = 0
        self.replies = 0
        self.replies_per_servo: Counter[int] = Counter()
        self.expected_per_servo: Counter[int] = Counter()
        self.unplugged = False
        self.started_at = self.clock.now()
        self._last_rx = self.started_at
        self._line_free = self.started_at

    def add(self, servo: SimServoBase) -> None:
        """Put a servo on the bus (its clock becomes the bus clock)."""
        servo.clock = self.clock
        servo.lock = self.lock
        servo.bus_baudrate = self.line_baudrate
        if servo.id in self.faults.servos:
            servo.set_faults(self.faults.servos[servo.id])
        self.dispatcher.add(servo)
        self.servos[servo.id] = servo

    def start(self) -> None:
        """Start the fault schedule: ``*_at`` times count from now."""
        with self.lock:
            self.started_at = self.clock.now()
            self._line_free = self.started_at
            for servo in self.servos.values():
                servo.start(self.started_at)

    @property
    def unplug_time(self) -> float | None:
        """Clock time at which the bus is unplugged, or None."""
        at = self.faults.bus.unplug_at
        return None if at is None else self.started_at + at

    def unplug_due(self, now: float) -> bool:
        """True once the unplug time has come (counted once)."""
        at = self.unplug_time
        if at is None or now < at:
            return False
        if not self.unplugged:
            self.unplugged = True
            self.fault_counter.count("unplug")
        return True

    def set_line_baudrate(self, baudrate: int | None) -> None:
        """The rate the client set its port to (None = unknown: the bus rate).

        A servo only hears the line if its Baud Rate(8) matches, as on a real bus; wire
        timing uses this rate.
        """
        rate = baudrate or self.baudrate
        if rate != self.line_baudrate:
            self.line_baudrate = rate
            for servo in self.servos.values():
                servo.bus_baudrate = rate

    def receive(
        self, data: bytes, now: float | None = None, line_baudrate: int | None = None
    ) -> list[Outgoing]:
        """Feed received bytes; the status packets they cause, with their send times."""
        with self.lock:
            now = self.clock.now() if now is None else now
            if line_baudrate is not None:
                self.set_line_baudrate(line_baudrate)
            self.bytes_received += len(data)
            self._last_rx = now
            out = self._handle(self.parser.feed(data), now)
            self._looked(now)
            return out

    def poll(self, now: float | None = None) -> list[Outgoing]:
        """Called when idle: a partial packet older than the packet timeout is dropped."""
        with self.lock:
            now = self.clock.now() if now is None else now
            out: list[Outgoing] = []
            if self.parser.pending and now - self._last_rx >= self.packet_timeout_s:
                out = self._handle(self.parser.expire(), now)
            self._looked(now)
            return out

    def _looked(self, now: float) -> None:
        """The line was watched up to ``now``: the servos' Bus Watchdogs may expire over a
        silence seen, never over the time this bus was not looking (sim/watchdog.py)."""
        for servo in self.servos.values():
            watchdog = getattr(servo, "watchdog", None)
            if watchdog is not None:
                watchdog.looked(now)

    def _handle(self, packets: list[Packet], now: float) -> list[Outgoing]:
        out: list[Outgoing] = []
        arrival = max(now, self._line_free)
        for packet in packets:
            if packet.is_status:
                continue
            self.packets_received += 1
            if self.wire_timing:
                arrival += wire_seconds(packet.wire_length, self.line_baudrate)
            cursor = arrival
            delivered = arrival
            for reply in self.dispatcher.handle(packet):
                self.expected_per_servo[reply.id] += 1
                servo_faults = reply.device.faults  # type: ignore[attr-defined]
                data, extra = self._injector.apply(reply.id, servo_faults, reply.packet)
                if self.wire_timing:
                    cursor += reply.delay_us * 1e-6
                    cursor += wire_seconds(len(reply.packet), self.line_baudrate)
                if data is None:
                    continue
                delivered = max(delivered, cursor + extra)
                out.append(Outgoing(delivered, data, reply.id))
                self.replies += 1
                self.replies_per_servo[reply.id] += 1
                self.bytes_sent += len(data)
            arrival = cursor
        if self.wire_timing:
            self._line_free = arrival
        return out

    def stats(self) -> dict[str, object]:
        """Everything counted so far (see ``sim/README.md`` for the format)."""
        with self.lock:
            faults = Counter(self.fault_counter.total)
            hardware: Counter[str] = Counter()
            servos: dict[str, object] = {}
            expected_total = 0
            for dxl_id, servo in sorted(self.servos.items()):
                servo.refresh()
                faults.update(servo.fault_counts)
                hardware.update(servo.hardware_error_counts)
                own = Counter(self.fault_counter.per_servo.get(dxl_id, Counter()))
                own.update(servo.fault_counts)
                kinds = {kind: int(own.get(kind, 0)) for kind in REPLY_FAULT_KINDS}
                kinds.update({k: int(v) for k, v in own.items() if k not in kinds})
                expected = self.expected_per_servo.get(dxl_id, 0) + kinds["silenced"]
                expected_total += expected
                entry: dict[str, object] = {
                    "name": servo.name,
                    "model": servo.model.name,
                    "protocol": servo.protocol,
                    "id": servo.id,
                    "packets": servo.packets,
                    "ignored": servo.ignored,
                    "replies_expected": expected,
                    "replies": self.replies_per_servo.get(dxl_id, 0),
                    "faults": kinds,
                    "hardware_errors": dict(servo.hardware_error_counts),
                    "hardware_error_status": servo.hardware_error,
                    "torque_enable": int(servo.torque_on()),
                    "present_position": servo.table.get("present_position"),
                    "present_temperature": servo.table.get("present_temperature"),
                }
                watchdog = getattr(servo, "watchdog", None)  # the X series' Bus Watchdog(98)
                if watchdog is not None:
                    entry["bus_watchdog"] = {
                        "value": servo.table.get("bus_watchdog"),
                        "expired": watchdog.tripped,
                        "trips": watchdog.trips,
                    }
                servos[str(dxl_id)] = entry
            counter = FaultCounter()
            counter.total = faults
            return {
                "protocol": self.protocol,
                "uptime_s": round(self.clock.now() - self.started_at, 6),
                "baudrate": self.baudrate,
                "line_baudrate": self.line_baudrate,
                "wire_timing": self.wire_timing,
                "seed": self.seed,
                "bytes_received": self.bytes_received,
                "bytes_sent": self.bytes_sent,
                "packets_received": self.packets_received,
                "replies_expected": expected_total,
                "replies_sent": self.replies,
                "instructions": dict(self.dispatcher.counts),
                "status_errors": dict(self.dispatcher.errors),
                "parser": {
                    "crc_errors": self.parser.crc_errors,
                    "malformed": self.parser.malformed,
                    "discarded_bytes": self.parser.discarded_bytes,
                    "expired": self.parser.expired,
                },
                "faults": counter.as_dict(),
                "hardware_errors": {
                    "overload": hardware.get("overload", 0),
                    "overheating": hardware.get("overheating", 0),
                },
                "unplugged": self.unplugged,
                "servos": servos,
            }
