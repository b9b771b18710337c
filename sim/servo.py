"""One simulated Dynamixel servo: a real control table driving :class:`sim.dynamics.Motor`.

A :class:`SimServo` is a :class:`firmware_proto.dispatch.Device`, so the shared dispatcher
executes every instruction against its control table; the servo's hooks keep the table and
the physics in step:

- every packet addressed to it first brings the dynamics up to the packet's time;
- a read publishes the present registers (position, velocity, load or current, PWM,
  temperature, moving, moving status, trajectory, realtime tick, input voltage);
- writes of torque, goal, mode, homing offset or drive mode take effect at once;
- overload (a goal held against an obstacle or a stall) and overheating set Hardware
  Error Status(70) when enabled in Shutdown(63) and drop torque; only REBOOT re-enables it;
- a servo whose Baud Rate(8) does not match the bus, whose Protocol Type(13) is not 2.0,
  or that a ``stop_after`` fault has killed, hears nothing.

Positions: the dynamics run in raw encoder ticks; the registers report
``present = direction * raw + homing_offset``, direction -1 when Drive Mode(10) bit 0
(reverse) is set, as the e-manual's Homing Offset(20) and Drive Mode(10) describe.
"""

from __future__ import annotations

import threading
from collections import Counter
from dataclasses import dataclass, replace

from firmware_proto import protocol as proto
from firmware_proto.control_table import ControlTable, Field
from firmware_proto.dispatch import Device
from sim.clock import Clock, RealClock
from sim.dynamics import (
    MODE_CURRENT,
    MODE_POSITION,
    MODE_VELOCITY,
    POSITION_MODES,
    Command,
    Limits,
    Motor,
)
from sim.faults import ServoFaults
from sim.models import ServoModel, get_model
from sim.models.spec import TICKS_PER_S2_PER_ACCELERATION_UNIT as ACCEL_UNIT
from sim.models.spec import TICKS_PER_S_PER_VELOCITY_UNIT as VELOCITY_UNIT

OVERLOAD_BIT = 0x20  # Hardware Error Status(70) / Shutdown(63) bits (e-manual, Shutdown)
OVERHEATING_BIT = 0x04
_EVENT_BITS = {"overload": OVERLOAD_BIT, "overheating": OVERHEATING_BIT}

DRIVE_MODE_REVERSE = 0x01
DRIVE_MODE_TIME_BASED = 0x04
IN_POSITION_TICKS = 1.0
FOLLOWING_ERROR_TICKS = 128.0  # assumption: "fails to reach the trajectory"


class SimServo(Device):
    """A simulated servo of a real model, on a simulated or real clock."""

    def __init__(
        self,
        dxl_id: int,
        model: str | int | ServoModel = "XL430-W250-T",
        *,
        name: str | None = None,
        position: float = 2048.0,
        clock: Clock | None = None,
        baudrate: int = 1_000_000,
        return_delay_time: int | None = None,
        ambient_c: float = 25.0,
        faults: ServoFaults | None = None,
    ) -> None:
        self.model = get_model(model)
        super().__init__(ControlTable(self.model.fields))
        if not 0 <= dxl_id <= proto.MAX_ID:
            raise ValueError(f"servo ID must be 0..252, got {dxl_id}")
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
        self.motor = Motor(self.model, position, ambient_c)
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
        self._overheating = False
        self._profile_override: tuple[float, float] | None = None
        self._cache: _Settings | None = None
        self._cache_version = -1
        self._fields = {f.name: f for f in self.table.fields}
        if self.model.load_register == "present_load":
            self._load_scale = 1000.0  # 0.1 % units
        else:
            self._load_scale = self.model.stall_current_a * 1000 / (self.model.current_unit_ma or 1)
        self._publish_goal()
        self._publish()

    # -- inspection (tests, stats) ------------------------------------------------------

    @property
    def position(self) -> float:
        """The horn's position in register units (ticks, homing offset applied)."""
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
        """Torque Enable(64)."""
        with self.lock:
            self.advance()
            return self.table.get("torque_enable") != 0

    @property
    def dead(self) -> bool:
        """True once a ``stop_after`` fault has silenced the servo."""
        limit = self.faults.stop_after
        return limit is not None and self.packets > limit

    def read_field(self, name: str) -> int:
        """A register's value as a client would read it now."""
        with self.lock:
            self.refresh()
            return self.table.get(name)

    def write_field(self, name: str, value: int) -> int:
        """Write a register through the same checks as a bus WRITE; returns the error."""
        with self.lock:
            return self._write_field(name, value)

    def _write_field(self, name: str, value: int) -> int:
        self.advance()
        f = self.table.field(name)
        data = proto.le_bytes(value, f.size)
        error = self.table.check(f.address, data)
        if error == proto.ERR_NONE:
            error = self.validate_write(f.address, data, [f])
        if error == proto.ERR_NONE:
            self.table.commit(f.address, data)
            self.on_write([f])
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

    def receive(self, packet: object) -> bool:
        """Advance to now; a dead, mis-clocked or non-2.0 servo ignores the packet."""
        self.advance()
        settings = self._settings()
        if settings.line_rate != self.bus_baudrate or settings.protocol_type != 2:
            self.ignored += 1
            return False
        self.packets += 1
        if self.dead:
            self.fault_counts["silenced"] += 1
            return False
        return True

    def refresh(self) -> None:
        """Bring the dynamics to now and publish the present registers."""
        self.advance()
        self._publish()

    def validate_write(self, address: int, data: bytes, fields: list[Field]) -> int:
        """No torque after a shutdown; Goal Position within the limits in position mode."""
        error = super().validate_write(address, data, fields)
        if error:
            return error
        for f in fields:
            if f.name == "goal_position" and self.table.get("operating_mode") == MODE_POSITION:
                goal = proto.le_value(data, f.address - address, 4, signed=True)
                low = self.table.get("min_position_limit")
                high = self.table.get("max_position_limit")
                if not low <= goal <= high:
                    return proto.ERR_DATA_RANGE
        return proto.ERR_NONE

    def on_write(self, fields: list[Field]) -> None:
        """Apply a committed write to the physics."""
        if len(fields) == 1 and fields[0].name == "goal_position" and self._goal_fast_path():
            self._publish()
            return
        self._invalidate()
        names = {f.name for f in fields}
        if names & {"torque_enable", "operating_mode"}:
            self.motor.hold_trajectory()
            self.motor.saturated_for = 0.0
        if "goal_position" in names or "profile_velocity" in names:
            self._plan_profile()
        self._publish()

    def on_reboot(self) -> None:
        """After REBOOT: RAM reset, torque off, goal = present position, timers restarted."""
        self._restart()

    def on_factory_reset(self) -> None:
        """After FACTORY_RESET: as a reboot (the table is already at factory values)."""
        self._restart()

    def clear_multi_turn(self) -> int:
        """CLEAR: present position back into one turn (0..4095); fails while moving."""
        self.advance()
        if self.table.get("moving"):
            return proto.ERR_RESULT_FAIL
        present = self._to_register(self.motor.position)
        wrapped = present % 4096
        shift = (wrapped - present) * self._settings().direction
        self.motor.position += shift
        self.motor.traj_position += shift
        self._publish_goal()
        self._publish()
        return proto.ERR_NONE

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
                continue
            self._last = target
            self._apply_due_faults()

    def _next_fault_time(self) -> float | None:
        times = []
        if self.faults.stall_at is not None and not self._stalled:
            times.append(self.epoch + self.faults.stall_at)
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
        if heat is not None and not self._overheating and self._last >= self.epoch + heat:
            self._overheating = True
            self.motor.extra_heat_c_per_s = faults.overheat_rate
            self.fault_counts["overheat"] += 1

    def _trip(self, event: str) -> None:
        bit = _EVENT_BITS[event]
        self.table.set("hardware_error_status", self.table.get("hardware_error_status") | bit)
        self.table.set("torque_enable", 0)
        self._invalidate()
        self.motor.hold_trajectory()
        self.motor.saturated_for = 0.0
        self.hardware_error_counts[event] += 1

    def _restart(self) -> None:
        self._invalidate()
        self.advance()
        self.motor.hold_trajectory()
        self.motor.saturated_for = 0.0
        self._boot = self._last
        self._profile_override = None
        self._publish_goal()
        self._publish()

    # -- table <-> physics --------------------------------------------------------------

    def _invalidate(self) -> None:
        """Something the snapshot depends on changed outside the table (profile plan)."""
        self._cache = None

    def _settings(self) -> _Settings:
        """What the table asks of the motor, rebuilt only when the table changed."""
        if self._cache is None or self._cache_version != self.table.version:
            self._cache = self._read_settings()
            self._cache_version = self.table.version
        return self._cache

    def _read_settings(self) -> _Settings:
        table = self.table
        get = table.get
        direction = -1.0 if get("drive_mode") & DRIVE_MODE_REVERSE else 1.0
        offset = get("homing_offset")
        mode = get("operating_mode")
        goal = get("goal_position")
        raw_goal = direction * (goal - offset)
        if self._profile_override is not None:
            profile_velocity, profile_acceleration = self._profile_override
        else:
            profile_velocity = get("profile_velocity") * VELOCITY_UNIT
            profile_acceleration = get("profile_acceleration") * ACCEL_UNIT
        if mode == MODE_CURRENT and table.has("goal_current"):
            effort = get("goal_current") / max(get("current_limit"), 1)
        else:
            effort = get("goal_pwm") / max(get("pwm_limit"), 1)
        default_gain = float(table.field("position_p_gain").initial)
        torque = get("torque_enable") != 0
        command = Command(
            torque=torque,
            mode=mode,
            goal_position=raw_goal,
            goal_velocity=direction * get("goal_velocity") * VELOCITY_UNIT,
            effort=direction * effort,
            profile_velocity=profile_velocity,
            profile_acceleration=profile_acceleration,
            speed_cap=min(get("velocity_limit") * VELOCITY_UNIT, self.model.max_speed_ticks),
            time_constant=self.model.position_time_constant_s
            * default_gain
            / max(get("position_p_gain"), 1),
        )
        shutdown = get("shutdown")
        error = get("hardware_error_status")
        overload = None
        if shutdown & OVERLOAD_BIT and not error & OVERLOAD_BIT and torque:
            overload = self.model.overload_time_s
        temperature = None
        if shutdown & OVERHEATING_BIT and not error & OVERHEATING_BIT:
            temperature = float(get("temperature_limit"))
        return _Settings(
            direction=direction,
            offset=offset,
            command=command,
            limits=Limits(overload, temperature),
            goal=goal,
            pwm_limit=get("pwm_limit"),
            moving_threshold=get("moving_threshold") * VELOCITY_UNIT,
            profile_type=self._profile_type(profile_velocity, profile_acceleration, raw_goal),
            line_rate=self.model.baud_rates.get(get("baud_rate"), 0),
            protocol_type=get("protocol_type"),
        )

    def _goal_fast_path(self) -> bool:
        """A new Goal Position alone (the every-frame write): patch the snapshot in place."""
        cached = self._cache
        if (
            cached is None
            or self._cache_version != self.table.version - 1  # only this write since
            or self._profile_override is not None
            or self.table.get("drive_mode") & DRIVE_MODE_TIME_BASED
        ):
            return False
        goal = self.table.get("goal_position")
        raw_goal = cached.direction * (goal - cached.offset)
        command = replace(cached.command, goal_position=raw_goal)
        profile = self._profile_type(
            command.profile_velocity, command.profile_acceleration, raw_goal
        )
        self._cache = replace(cached, command=command, goal=goal, profile_type=profile)
        self._cache_version = self.table.version
        return True

    def _to_register(self, raw: float) -> float:
        settings = self._settings()
        return settings.direction * raw + settings.offset

    def _to_raw(self, register: float) -> float:
        settings = self._settings()
        return settings.direction * (register - settings.offset)

    def _plan_profile(self) -> None:
        """Time-based profile (Drive Mode bit 2): derive velocity and acceleration per move."""
        self._profile_override = None
        self._invalidate()
        if not self.table.get("drive_mode") & DRIVE_MODE_TIME_BASED:
            return
        total = self.table.get("profile_velocity") / 1000.0
        if total <= 0.0:
            return
        accel_time = min(self.table.get("profile_acceleration"), total * 1000.0 / 2) / 1000.0
        distance = abs(self._to_raw(self.table.get("goal_position")) - self.motor.traj_position)
        cruise = distance / (total - accel_time) if total > accel_time else 0.0
        acceleration = cruise / accel_time if accel_time > 0 else 0.0
        self._profile_override = (cruise, acceleration)
        self._invalidate()

    def _profile_type(self, velocity: float, acceleration: float, raw_goal: float) -> int:
        """Moving Status(123) bits 4-5: trapezoid 0x30, triangle 0x20, rectangle 0x10, step 0."""
        if velocity == 0:
            return 0x00
        if acceleration == 0:
            return 0x10
        distance = abs(raw_goal - self.motor.traj_position)
        return 0x30 if distance >= velocity * velocity / acceleration else 0x20

    def _publish_goal(self) -> None:
        """Goal Position = present position (at power-up and after a reboot)."""
        self.table.set("goal_position", round(self._to_register(self.motor.position)))
        self._invalidate()

    def _publish(self) -> None:
        table = self.table
        put = table.put
        f = self._fields
        motor = self.motor
        settings = self._settings()
        direction = settings.direction
        offset = settings.offset
        torque = settings.command.torque
        velocity = direction * motor.velocity
        present = direction * motor.position + offset
        put(f["present_position"], round(present))
        put(f["present_velocity"], round(velocity / VELOCITY_UNIT))
        put(f["position_trajectory"], round(direction * motor.traj_position + offset))
        put(f["velocity_trajectory"], round(direction * motor.traj_velocity / VELOCITY_UNIT))
        effort = direction * motor.effort if torque else 0.0
        put(f["present_pwm"], round(effort * settings.pwm_limit))
        load = direction * motor.load if torque else 0.0
        put(f[self.model.load_register], round(load * self._load_scale))
        put(f["present_temperature"], max(0, min(255, round(motor.temperature))))
        put(f["present_input_voltage"], round(self.model.nominal_voltage_v * 10))
        put(f["realtime_tick"], int((self._last - self._boot) * 1000) % 32768)
        mode = settings.command.mode
        profile_busy = torque and (
            motor.traj_position != settings.command.goal_position or motor.traj_velocity != 0.0
        )
        moving = abs(velocity) > settings.moving_threshold or (
            mode in POSITION_MODES and profile_busy
        )
        put(f["moving"], 1 if moving else 0)
        status = 0
        if mode in POSITION_MODES and torque:
            if abs(present - settings.goal) <= IN_POSITION_TICKS:
                status |= 0x01
            if profile_busy:
                status |= 0x02
            if abs(motor.traj_position - motor.position) > FOLLOWING_ERROR_TICKS:
                status |= 0x08
            status |= settings.profile_type
        elif mode == MODE_VELOCITY and torque and motor.traj_velocity != motor.velocity:
            status |= 0x02
        put(f["moving_status"], status)


@dataclass(frozen=True)
class _Settings:
    """A snapshot of the registers the physics needs, in physical units."""

    direction: float
    offset: int
    command: Command
    limits: Limits
    goal: int
    pwm_limit: int
    moving_threshold: float
    profile_type: int
    line_rate: int  # bits/s of Baud Rate(8)
    protocol_type: int
