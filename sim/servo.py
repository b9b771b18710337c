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

from collections import Counter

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
        self._publish_goal()
        self._publish()

    # -- inspection (tests, stats) ------------------------------------------------------

    @property
    def position(self) -> float:
        """The horn's position in register units (ticks, homing offset applied)."""
        self.advance()
        return self._to_register(self.motor.position)

    @property
    def velocity(self) -> float:
        """The horn's velocity in ticks/s, in the register frame."""
        self.advance()
        return self._direction() * self.motor.velocity

    @property
    def temperature(self) -> float:
        """Motor temperature in degC."""
        self.advance()
        return self.motor.temperature

    @property
    def torque_enabled(self) -> bool:
        """Torque Enable(64)."""
        self.advance()
        return self.table.get("torque_enable") != 0

    @property
    def dead(self) -> bool:
        """True once a ``stop_after`` fault has silenced the servo."""
        limit = self.faults.stop_after
        return limit is not None and self.packets > limit

    def read_field(self, name: str) -> int:
        """A register's value as a client would read it now."""
        self.refresh()
        return self.table.get(name)

    def write_field(self, name: str, value: int) -> int:
        """Write a register through the same checks as a bus WRITE; returns the error."""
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
        if (
            self.model.baud_rates.get(self.table.get("baud_rate")) != self.bus_baudrate
            or self.table.get("protocol_type") != 2
        ):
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
        shift = (wrapped - present) * self._direction()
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
                done, event = self.motor.advance(dt, self._command(), self._limits())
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

    def _limits(self) -> Limits:
        shutdown = self.table.get("shutdown")
        error = self.table.get("hardware_error_status")
        torque = self.table.get("torque_enable") != 0
        overload = None
        if shutdown & OVERLOAD_BIT and not error & OVERLOAD_BIT and torque:
            overload = self.model.overload_time_s
        temperature = None
        if shutdown & OVERHEATING_BIT and not error & OVERHEATING_BIT:
            temperature = float(self.table.get("temperature_limit"))
        return Limits(overload, temperature)

    def _trip(self, event: str) -> None:
        bit = _EVENT_BITS[event]
        self.table.set("hardware_error_status", self.table.get("hardware_error_status") | bit)
        self.table.set("torque_enable", 0)
        self.motor.hold_trajectory()
        self.motor.saturated_for = 0.0
        self.hardware_error_counts[event] += 1

    def _restart(self) -> None:
        self.advance()
        self.motor.hold_trajectory()
        self.motor.saturated_for = 0.0
        self._boot = self._last
        self._profile_override = None
        self._publish_goal()
        self._publish()

    # -- table <-> physics --------------------------------------------------------------

    def _direction(self) -> float:
        return -1.0 if self.table.get("drive_mode") & DRIVE_MODE_REVERSE else 1.0

    def _to_register(self, raw: float) -> float:
        return self._direction() * raw + self.table.get("homing_offset")

    def _to_raw(self, register: float) -> float:
        return self._direction() * (register - self.table.get("homing_offset"))

    def _time_constant(self) -> float:
        default = self.table.field("position_p_gain").initial
        gain = max(self.table.get("position_p_gain"), 1)
        return self.model.position_time_constant_s * float(default) / gain

    def _plan_profile(self) -> None:
        """Time-based profile (Drive Mode bit 2): derive velocity and acceleration per move."""
        self._profile_override = None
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

    def _command(self) -> Command:
        table = self.table
        mode = table.get("operating_mode")
        vmax = self.model.max_speed_ticks
        cap = min(table.get("velocity_limit") * VELOCITY_UNIT, vmax)
        if self._profile_override is not None:
            profile_velocity, profile_acceleration = self._profile_override
        else:
            profile_velocity = table.get("profile_velocity") * VELOCITY_UNIT
            profile_acceleration = table.get("profile_acceleration") * ACCEL_UNIT
        if mode == MODE_CURRENT and table.has("goal_current"):
            effort = table.get("goal_current") / max(table.get("current_limit"), 1)
        else:
            effort = table.get("goal_pwm") / max(table.get("pwm_limit"), 1)
        return Command(
            torque=table.get("torque_enable") != 0,
            mode=mode,
            goal_position=self._to_raw(table.get("goal_position")),
            goal_velocity=self._direction() * table.get("goal_velocity") * VELOCITY_UNIT,
            effort=self._direction() * effort,
            profile_velocity=profile_velocity,
            profile_acceleration=profile_acceleration,
            speed_cap=cap,
            time_constant=self._time_constant(),
        )

    def _publish_goal(self) -> None:
        """Goal Position = present position (at power-up and after a reboot)."""
        self.table.set("goal_position", round(self._to_register(self.motor.position)))

    def _publish(self) -> None:
        table = self.table
        motor = self.motor
        direction = self._direction()
        torque = table.get("torque_enable") != 0
        velocity = direction * motor.velocity
        table.set("present_position", round(self._to_register(motor.position)))
        table.set("present_velocity", round(velocity / VELOCITY_UNIT))
        table.set("position_trajectory", round(self._to_register(motor.traj_position)))
        table.set("velocity_trajectory", round(direction * motor.traj_velocity / VELOCITY_UNIT))
        effort = direction * motor.effort if torque else 0.0
        table.set("present_pwm", round(effort * table.get("pwm_limit")))
        load = direction * motor.load if torque else 0.0
        if self.model.load_register == "present_load":
            table.set("present_load", round(load * 1000))
        else:
            unit = self.model.current_unit_ma or 1.0
            table.set("present_current", round(load * self.model.stall_current_a * 1000 / unit))
        table.set("present_temperature", max(0, min(255, round(motor.temperature))))
        table.set("present_input_voltage", round(self.model.nominal_voltage_v * 10))
        table.set("realtime_tick", int((self._last - self._boot) * 1000) % 32768)
        threshold = table.get("moving_threshold") * VELOCITY_UNIT
        goal = table.get("goal_position")
        mode = table.get("operating_mode")
        profile_busy = torque and (
            motor.traj_position != self._to_raw(goal) or motor.traj_velocity != 0.0
        )
        moving = abs(velocity) > threshold or (mode in POSITION_MODES and profile_busy)
        table.set("moving", 1 if moving else 0)
        status = 0
        if mode in POSITION_MODES and torque:
            if abs(self._to_register(motor.position) - goal) <= IN_POSITION_TICKS:
                status |= 0x01
            if profile_busy:
                status |= 0x02
            if abs(motor.traj_position - motor.position) > FOLLOWING_ERROR_TICKS:
                status |= 0x08
            status |= self._profile_type()
        elif mode == MODE_VELOCITY and torque and motor.traj_velocity != velocity * direction:
            status |= 0x02
        table.set("moving_status", status)

    def _profile_type(self) -> int:
        """Moving Status(123) bits 4-5: trapezoid 0x30, triangle 0x20, rectangle 0x10, step 0."""
        velocity = self.table.get("profile_velocity")
        acceleration = self.table.get("profile_acceleration")
        if velocity == 0:
            return 0x00
        if acceleration == 0:
            return 0x10
        v = velocity * VELOCITY_UNIT
        a = acceleration * ACCEL_UNIT
        distance = abs(self._to_raw(self.table.get("goal_position")) - self.motor.traj_position)
        return 0x30 if distance >= v * v / a else 0x20
