"""What every simulated servo shares, whatever its protocol: clock, faults, inspection.

A simulated servo is a :class:`dynamixel.dispatch.Device` whose control table drives a
:class:`sim.dynamics.Motor`. This base holds what does not depend on the control table:
the model and its physics, the clock and the lock, the fault schedule (stall and its end,
overheat, ``stop_after``, a silent window), the hearing rule (Baud Rate, protocol), time
integration and the thread-safe inspection tests use. A subclass maps its table to the
motor: ``_setup()`` (its own state, at the end of ``__init__``), ``_read_settings()``
(registers -> :class:`Settings`), ``_publish()`` (motor -> present registers),
``_trip(event)`` (an overload or overheating shutdown), ``_to_register(raw)`` and
``torque_on()``.

Packets a dead (``stop_after``, or inside its silent window) servo swallows are counted
as ``silenced`` only where a reply was owed (``dynamixel.dispatch.reply_expected``), the
same unit as dropped and corrupted replies: one fault per status packet the client waited
for in vain.
"""

from __future__ import annotations

import threading
from collections import Counter
from dataclasses import dataclass

from dynamixel import protocol2 as proto
from dynamixel.device import Device, reply_expected
from sim.clock import Clock, RealClock
from sim.dynamics import Command, Limits, Motor
from sim.faults import ServoFaults
from sim.models import ServoModel, get_model


@dataclass(frozen=True)
class Settings:
    """A snapshot of the registers the physics needs, in physical units."""

    direction: float
    offset: int
    command: Command
    limits: Limits
    goal: int
    baud_register: int
    listening: bool  # the servo speaks the bus's protocol (Protocol Type on the X series)


class SimServoBase(Device):
    """A simulated servo of a real model, on a simulated or real clock."""

    protocol = 2
    max_id = proto.MAX_ID
    default_model = "XL430-W250-T"

    def __init__(
        self,
        dxl_id: int,
        model: str | int | ServoModel | None = None,
        *,
        name: str | None = None,
        position: float | None = None,
        clock: Clock | None = None,
        baudrate: int = 1_000_000,
        return_delay_time: int | None = None,
        ambient_c: float = 25.0,
        faults: ServoFaults | None = None,
    ) -> None:
        self.model = get_model(self.default_model if model is None else model)
        if self.model.protocol != self.protocol:
            raise ValueError(
                f"{self.model.name} speaks Protocol {self.model.protocol}.0; "
                "build it with sim.new_servo()"
            )
        super().__init__(self.model.new_table())
        if not 0 <= dxl_id <= self.max_id:
            raise ValueError(f"servo ID must be 0..{self.max_id}, got {dxl_id}")
        self.name = name or f"servo{dxl_id}"
        self.clock: Clock = clock or RealClock()
        # Inspection from another thread (tests, stats) takes this; a bus replaces it with
        # its own lock, which its transport holds while the dispatcher runs the hooks.
        self.lock: threading.RLock = threading.RLock()
        self.bus_baudrate = baudrate
        self.faults = ServoFaults()
        self.table.set("id", dxl_id)
        self.table.set("baud_rate", self.model.baud_register(baudrate))
        if return_delay_time is not None:
            if not 0 <= return_delay_time <= 254:
                raise ValueError(f"return_delay_time must be 0..254, got {return_delay_time}")
            self.table.set("return_delay_time", return_delay_time)
        self.motor = Motor(
            self.model, self.model.centre if position is None else position, ambient_c
        )
        self.set_faults(faults or ServoFaults())
        self.fault_counts: Counter[str] = Counter()
        self.hardware_error_counts: Counter[str] = Counter()
        self.packets = 0
        self.ignored = 0
        now = self.clock.now()
        self._last = now
        self._boot = now
        self.epoch = now
        self._stalled = False
        self._unjammed = False
        self._overheating = False
        self._cache: Settings | None = None
        self._cache_version = -1
        self._fields = {f.name: f for f in self.table.fields}
        self._setup()

    # -- what a subclass provides -------------------------------------------------------

    def _setup(self) -> None:
        """The subclass's own state, once the table and the motor exist."""

    def _read_settings(self) -> Settings:
        raise NotImplementedError

    def _publish(self) -> None:
        raise NotImplementedError

    def _trip(self, event: str) -> None:
        raise NotImplementedError

    def torque_on(self) -> bool:
        """Whether the motor drives the horn now (read under the lock by the caller)."""
        return self._settings().command.torque

    def _to_register(self, raw: float) -> float:
        settings = self._settings()
        return settings.direction * raw + settings.offset

    # -- inspection (tests, stats) ------------------------------------------------------

    @property
    def position(self) -> float:
        """The horn's position in register units (ticks, any offset applied)."""
        with self.lock:
            self.advance()
            return self._to_register(self.motor.position)

    @property
    def velocity(self) -> float:
        """The horn's velocity in ticks/s, in the register frame."""
        with self.lock:
            self.advance()
            return self._settings().direction * self.motor.velocity

    @property
    def temperature(self) -> float:
        """Motor temperature in degC."""
        with self.lock:
            self.advance()
            return self.motor.temperature

    @property
    def torque_enabled(self) -> bool:
        """Torque Enable, and (Protocol 1.0) a Torque Limit above 0."""
        with self.lock:
            self.advance()
            return self.torque_on()

    @property
    def dead(self) -> bool:
        """True once a ``stop_after`` fault has silenced the servo, or inside its silent
        window (``silent_at`` .. ``silent_at + silent_for`` seconds after start)."""
        limit = self.faults.stop_after
        if limit is not None and self.packets > limit:
            return True
        start = self.faults.silent_at
        if start is None:
            return False
        length = self.faults.silent_for
        since = self._last - (self.epoch + start)
        return since >= 0.0 and (length is None or since < length)

    def read_field(self, name: str) -> int:
        """A register's value as a client would read it now."""
        with self.lock:
            self.refresh()
            return self.table.get(name)

    def write_field(self, name: str, value: int) -> int:
        """Write a register through the same checks as a bus WRITE; returns the error."""
        with self.lock:
            self.advance()
            f = self.table.field(name)
            error, writes = self.table.plan(f.address, proto.le_bytes(value, f.size))
            if error == proto.ERR_NONE:
                error = self.validate_write(writes)
            if error == proto.ERR_NONE:
                self.on_write(self.table.apply(writes))
            return error

    def set_faults(self, faults: ServoFaults) -> None:
        """Configure this servo's faults and conditions (obstacle, rest position)."""
        self.faults = faults
        self.motor.rest_position = faults.rest_position
        self.motor.set_obstacle(faults.obstacle)

    def start(self, epoch: float) -> None:
        """Start the fault schedule (``stall_at`` etc. count from ``epoch``)."""
        self.advance()
        self.epoch = epoch

    # -- dispatcher hooks ---------------------------------------------------------------

    def receive(self, packet: proto.Packet) -> bool:
        """Advance to now; a dead, mis-clocked or other-protocol servo ignores the packet."""
        self.advance()
        settings = self._settings()
        if not settings.listening or not self.model.hears(
            settings.baud_register, self.bus_baudrate
        ):
            self.ignored += 1
            return False
        self.packets += 1
        if self.dead:
            if reply_expected(packet, self.status_return_level):
                self.fault_counts["silenced"] += 1
            return False
        return True

    def refresh(self) -> None:
        """Bring the dynamics to now and publish the present registers."""
        self.advance()
        self._publish()

    # -- time ---------------------------------------------------------------------------

    def advance(self) -> None:
        """Integrate the dynamics up to the clock's now, applying scheduled faults."""
        now = self.clock.now()
        while self._last < now:
            target = now
            pending = self._next_fault_time()
            if pending is not None and pending < target:
                target = max(pending, self._last)
            dt = target - self._last
            if dt > 0.0:
                settings = self._settings()
                done, event = self.motor.advance(dt, settings.command, settings.limits)
            else:
                done, event = 0.0, None
            if event is not None:
                self._last += done
                self._trip(event)
                self.hardware_error_counts[event] += 1
                continue
            self._last = target
            self._apply_due_faults()

    def _next_fault_time(self) -> float | None:
        times = []
        if self.faults.stall_at is not None and not self._stalled:
            times.append(self.epoch + self.faults.stall_at)
        if self._stalled and self.faults.stall_for is not None and not self._unjammed:
            times.append(self.epoch + self.faults.stall_at + self.faults.stall_for)  # type: ignore[operator]
        if self.faults.overheat_at is not None and not self._overheating:
            times.append(self.epoch + self.faults.overheat_at)
        return min(times) if times else None

    def _apply_due_faults(self) -> None:
        faults = self.faults
        stall, heat = faults.stall_at, faults.overheat_at
        if stall is not None and not self._stalled and self._last >= self.epoch + stall:
            self._stalled = True
            self.motor.jam()
            self.fault_counts["stall"] += 1
        length = faults.stall_for
        if (
            self._stalled
            and not self._unjammed
            and length is not None
            and self._last >= self.epoch + (stall or 0.0) + length
        ):
            self._unjammed = True
            self.motor.set_obstacle(faults.obstacle)  # the jam is gone (a set obstacle stays)
        if heat is not None and not self._overheating and self._last >= self.epoch + heat:
            self._overheating = True
            self.motor.extra_heat_c_per_s = faults.overheat_rate
            self.fault_counts["overheat"] += 1

    # -- table <-> physics --------------------------------------------------------------

    def _invalidate(self) -> None:
        """Something the snapshot depends on changed outside the table (profile plan)."""
        self._cache = None

    def _settings(self) -> Settings:
        """What the table asks of the motor, rebuilt only when the table changed."""
        if self._cache is None or self._cache_version != self.table.version:
            self._cache = self._read_settings()
            self._cache_version = self.table.version
        return self._cache

    def _shutdown(self) -> None:
        """After a trip: the physics stops driving (the subclass has dropped the output)."""
        self._invalidate()
        self.motor.hold_trajectory()
        self.motor.saturated_for = 0.0
