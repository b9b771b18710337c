"""One simulated X-series servo (Protocol 2.0): a real control table driving the motor.

A :class:`SimServo` is a :class:`dynamixel.dispatch.Device` (through
:class:`sim.servo_base.SimServoBase`), so the shared dispatcher executes every
instruction against its control table; the servo's hooks keep the table and the physics
in step:

- every packet addressed to it first brings the dynamics up to the packet's time;
- a read publishes the present registers (position, velocity, load or current, PWM,
  temperature, moving, moving status, trajectory, realtime tick, input voltage);
- writes of torque, goal, mode, homing offset or drive mode take effect at once, also
  when they arrive through Indirect Data; a write of Operating Mode resets Profile
  Velocity and Profile Acceleration to 0, as the e-manual says;
- overload (a goal held against an obstacle or a stall) and overheating set Hardware
  Error Status(70) when enabled in Shutdown(63) and drop torque; only REBOOT re-enables it;
- Bus Watchdog(98) (:mod:`sim.watchdog`): too long without a packet while torque is on,
  the servo stops where it is and its goals are read-only until 0 is written;
- a servo whose Baud Rate(8) does not match the bus, whose Protocol Type(13) is not 2.0,
  or that a ``stop_after`` fault has killed, hears nothing.

Positions: the dynamics run in raw encoder ticks; the registers report
``present = direction * raw + homing_offset``, direction -1 when Drive Mode(10) bit 0
(reverse) is set, as the e-manual's Homing Offset(20) and Drive Mode(10) describe.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from dynamixel import protocol2 as proto
from dynamixel.control_table import Field
from sim.dynamics import (
    MODE_CURRENT,
    MODE_POSITION,
    MODE_VELOCITY,
    POSITION_MODES,
    Command,
    Limits,
)
from sim.servo_base import Settings, SimServoBase
from sim.watchdog import ERROR_VALUE, BusWatchdog

OVERLOAD_BIT = 0x20  # Hardware Error Status(70) / Shutdown(63) bits (e-manual, Shutdown)
OVERHEATING_BIT = 0x04
_EVENT_BITS = {"overload": OVERLOAD_BIT, "overheating": OVERHEATING_BIT}

DRIVE_MODE_REVERSE = 0x01
DRIVE_MODE_TIME_BASED = 0x04
IN_POSITION_TICKS = 1.0
FOLLOWING_ERROR_TICKS = 128.0  # assumption: "fails to reach the trajectory"
ACCELERATION_UNIT_TICKS = 214.577 * 4096 / 3600.0  # Profile Acceleration(108), ticks/s^2


class SimServo(SimServoBase):
    """A simulated X-series servo, on a simulated or real clock."""

    protocol = 2
    default_model = "XL430-W250-T"

    def _setup(self) -> None:
        self._profile_override: tuple[float, float] | None = None
        self.watchdog = BusWatchdog()
        self._held: float | None = None  # raw position the expired watchdog holds
        if self.model.load_register == "present_load":
            self._load_scale = 1000.0  # 0.1 % units
        else:
            self._load_scale = self.model.stall_current_a * 1000 / (self.model.current_unit_ma or 1)
        self._publish_goal()
        self._publish()

    def torque_on(self) -> bool:
        """Torque Enable(64)."""
        return self.table.get("torque_enable") != 0

    # -- dispatcher hooks ---------------------------------------------------------------

    def receive(self, packet: proto.Packet) -> bool:
        """As the base; a packet the servo hears also feeds its Bus Watchdog."""
        if not super().receive(packet):
            return False
        self.watchdog.heard(self._last)
        return True

    def validate_write(self, writes: list[tuple[Field, int]]) -> int:
        """No torque after a shutdown; Goal Position within the limits in position mode;
        no goal (and no Bus Watchdog but 0) while the Bus Watchdog Error stands."""
        error = super().validate_write(writes)
        if error:
            return error
        if self.watchdog.refuses([(f.name, value) for f, value in writes]):
            return proto.ERR_DATA_RANGE
        for f, goal in writes:
            if f.name == "goal_position" and self.table.get("operating_mode") == MODE_POSITION:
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
        if "bus_watchdog" in names:
            self.watchdog.written(self.table.get("bus_watchdog"), self._last)
            self._held = None
        if "operating_mode" in names:
            # e-manual, Operating Mode(11): switching the mode resets the profile generator,
            # Profile Velocity(112) and Profile Acceleration(108) to 0.
            self.table.set("profile_velocity", 0)
            self.table.set("profile_acceleration", 0)
            self._invalidate()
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

    def _next_fault_time(self) -> float | None:
        pending = super()._next_fault_time()
        deadline = self.watchdog.seen_deadline
        if deadline is None or not self.torque_on():  # it watches only while torque is on
            return pending
        return deadline if pending is None else min(pending, deadline)

    def _apply_due_faults(self) -> None:
        super()._apply_due_faults()
        if self.watchdog.due(self._last) and self.torque_on():
            self._expire_watchdog()

    def _expire_watchdog(self) -> None:
        """Bus Watchdog Error: stop at once where the horn is; the register reads -1."""
        self.watchdog.trip()
        self.table.set("bus_watchdog", ERROR_VALUE)
        self._held = self.motor.position
        self._shutdown()

    def _trip(self, event: str) -> None:
        bit = _EVENT_BITS[event]
        self.table.set("hardware_error_status", self.table.get("hardware_error_status") | bit)
        self.table.set("torque_enable", 0)
        self._shutdown()

    def _restart(self) -> None:
        self._invalidate()
        self.advance()
        self.motor.hold_trajectory()
        self.motor.saturated_for = 0.0
        self._boot = self._last
        self._profile_override = None
        self.watchdog.reset()  # RAM back at its initial values: off
        self._held = None
        self._publish_goal()
        self._publish()

    # -- table <-> physics --------------------------------------------------------------

    def _read_settings(self) -> _Settings:
        table = self.table
        get = table.get
        velocity_unit = self.model.velocity_unit_ticks
        direction = -1.0 if get("drive_mode") & DRIVE_MODE_REVERSE else 1.0
        offset = get("homing_offset")
        mode = get("operating_mode")
        goal = get("goal_position")
        raw_goal = direction * (goal - offset)
        if self._profile_override is not None:
            profile_velocity, profile_acceleration = self._profile_override
        else:
            profile_velocity = get("profile_velocity") * velocity_unit
            profile_acceleration = get("profile_acceleration") * ACCELERATION_UNIT_TICKS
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
            goal_velocity=direction * get("goal_velocity") * velocity_unit,
            effort=direction * effort,
            profile_velocity=profile_velocity,
            profile_acceleration=profile_acceleration,
            speed_cap=min(get("velocity_limit") * velocity_unit, self.model.max_speed_ticks),
            time_constant=self.model.position_time_constant_s
            * default_gain
            / max(get("position_p_gain"), 1),
        )
        if self._held is not None:  # stopped by the Bus Watchdog: hold, at once, no profile
            command = replace(
                command,
                goal_position=self._held,
                goal_velocity=0.0,
                effort=0.0,
                profile_velocity=0.0,
                profile_acceleration=0.0,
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
            moving_threshold=get("moving_threshold") * velocity_unit,
            profile_type=self._profile_type(profile_velocity, profile_acceleration, raw_goal),
            baud_register=get("baud_rate"),
            listening=get("protocol_type") == 2,
        )

    def _goal_fast_path(self) -> bool:
        """A new Goal Position alone (the every-frame write): patch the snapshot in place."""
        cached = self._cache
        if (
            not isinstance(cached, _Settings)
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

    def _x_settings(self) -> _Settings:
        settings = self._settings()
        assert isinstance(settings, _Settings)  # what _read_settings builds
        return settings

    def _publish(self) -> None:
        table = self.table
        put = table.put
        f = self._fields
        motor = self.motor
        settings = self._x_settings()
        direction = settings.direction
        offset = settings.offset
        torque = settings.command.torque
        velocity = direction * motor.velocity
        present = direction * motor.position + offset
        put(f["present_position"], round(present))
        unit = self.model.velocity_unit_ticks
        put(f["present_velocity"], round(velocity / unit))
        put(f["position_trajectory"], round(direction * motor.traj_position + offset))
        put(f["velocity_trajectory"], round(direction * motor.traj_velocity / unit))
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
class _Settings(Settings):
    """The X-series snapshot: the base's plus what Moving and Moving Status need."""

    pwm_limit: int
    moving_threshold: float
    profile_type: int
