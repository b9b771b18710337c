"""One simulated Protocol 1.0 servo: AX-12A, AX-18A or MX-28 (1.0), on the same motor model.

The registers (``dynamixel/ax_mx.py``) map to the motor as the e-manual describes them:

- **Joint mode** (CW and CCW Angle Limit not both 0): the horn goes to Goal Position(30)
  at Moving Speed(32) (0.111 rev/min a count on the AX, 0.114 on the MX; 0 = as fast as
  it goes), accelerating at Goal Acceleration(73) on the MX (8.583 deg/s^2 a count,
  0 = at once). A Goal Position outside CW..CCW Angle Limit is refused with the Angle
  Limit Error (nothing changes), a Moving Speed above 1023 with the Range Error.
- **Wheel mode** (both limits 0): Moving Speed 0..1023 turns counter-clockwise, 1024..2047
  clockwise, as a fraction of the no-load speed.
- Torque is on while Torque Enable(24) is 1 and Torque Limit(34) above 0.
- **Alarms**: an overload (100 % load for the model's overload time) or overheating
  (above Temperature Limit(11)) enabled in Shutdown(18) resets Torque Limit to 0, so the
  horn goes limp, and sets the error's bit in every status packet. The overload bit
  clears when Torque Limit is written above 0 again (the client's recovery; Protocol 1.0
  has no REBOOT); the overheating bit stays while the motor is too hot.
- Present Speed(38) and Present Load(40) carry the direction in bit 10 (clockwise = set);
  Present Position(36) is the horn's position clamped to the encoder range (an AX reads
  0..1023 over 300 degrees); Present Voltage(42) is 0.1 V units, Moving(46) and, on the
  MX, Realtime Tick(50).

Not simulated: the compliance margins and slopes (the position loop is the same first-order
lag as the X series'), Punch, the MX's multi-turn mode and resolution divider.
"""

from __future__ import annotations

from dataclasses import dataclass

from dynamixel import ax_mx
from dynamixel import protocol1 as p1
from dynamixel import protocol2 as proto
from dynamixel.control_table import Field
from sim.dynamics import MODE_POSITION, MODE_PWM, Command, Limits
from sim.servo_base import Settings, SimServoBase

DIRECTION_BIT = 0x400  # bit 10 of Moving Speed (wheel), Present Speed and Present Load
_EVENT_BITS = {"overload": p1.ERR_OVERLOAD, "overheating": p1.ERR_OVERHEATING}
_STATE = ("torque_enable", "torque_limit", "cw_angle_limit", "ccw_angle_limit")


@dataclass(frozen=True)
class _Settings1(Settings):
    """The Protocol 1.0 snapshot: the base's plus the encoder's top tick."""

    top: int


class SimServo1(SimServoBase):
    """A simulated AX-12A, AX-18A or MX-28 speaking Protocol 1.0."""

    protocol = 1
    max_id = p1.MAX_ID
    default_model = "AX-12A"

    def _setup(self) -> None:
        self.alarm = 0  # the error bits every status packet carries (overload, overheating)
        self._is_mx = self.table.has("goal_acceleration")
        self._default_gain = float(self.table.field("p_gain").initial) if self._is_mx else 0.0
        self.table.set("goal_position", round(self._clamped(self.motor.position)))
        self._publish()

    @property
    def hardware_error(self) -> int:
        """The alarm bits (Hardware Error Status's layout: overload 0x20, overheating 0x04)."""
        return self.alarm

    def torque_on(self) -> bool:
        """Torque Enable(24) on and Torque Limit(34) above 0."""
        return self.table.get("torque_enable") != 0 and self.table.get("torque_limit") > 0

    def supports(self, instruction: int) -> bool:
        """BULK_READ on the MX series only, as on real servos."""
        return instruction != p1.INST_BULK_READ or self._is_mx

    # -- dispatcher hooks ---------------------------------------------------------------

    def validate_write(self, writes: list[tuple[Field, int]]) -> int:
        """Goal Position inside the angle limits, Moving Speed 0..1023 (joint mode)."""
        values = {f.name: value for f, value in writes}
        cw = values.get("cw_angle_limit", self.table.get("cw_angle_limit"))
        ccw = values.get("ccw_angle_limit", self.table.get("ccw_angle_limit"))
        joint = cw != 0 or ccw != 0
        if joint and "goal_position" in values and not cw <= values["goal_position"] <= ccw:
            return proto.ERR_DATA_LIMIT  # Protocol 1.0's Angle Limit Error
        if joint and values.get("moving_speed", 0) > 1023:
            return proto.ERR_DATA_RANGE
        return proto.ERR_NONE

    def on_write(self, fields: list[Field]) -> None:
        """Apply a committed write to the physics."""
        self._invalidate()
        names = {f.name for f in fields}
        if "torque_limit" in names and self.table.get("torque_limit") > 0:
            self.alarm &= ~p1.ERR_OVERLOAD  # torque restored: the overload alarm is reset
        if names & set(_STATE):
            self.motor.hold_trajectory()
            self.motor.saturated_for = 0.0
        self._publish()

    def on_factory_reset(self) -> None:
        """After FACTORY_RESET: torque off, goal = present position, alarms cleared."""
        self.alarm = 0
        self._invalidate()
        self.advance()
        self.motor.hold_trajectory()
        self._boot = self._last
        self.table.set("goal_position", round(self._clamped(self.motor.position)))
        self._publish()

    def _trip(self, event: str) -> None:
        self.alarm |= _EVENT_BITS[event]
        self.table.set("torque_limit", 0)  # e-manual, Alarm Shutdown: output to 0 %
        self._shutdown()

    # -- table <-> physics --------------------------------------------------------------

    def _read_settings(self) -> _Settings1:
        get = self.table.get
        model = self.model
        top = self.table.field("goal_position").high
        assert isinstance(top, int)
        goal = get("goal_position")
        speed = get("moving_speed")
        torque = get("torque_enable") != 0 and get("torque_limit") > 0
        wheel = get("cw_angle_limit") == 0 and get("ccw_angle_limit") == 0
        acceleration = 0.0
        time_constant = model.position_time_constant_s
        if self._is_mx:
            degrees = get("goal_acceleration") * ax_mx.GOAL_ACCELERATION_UNIT_DEG_S2
            acceleration = degrees * model.ticks_per_rev / 360.0
            time_constant *= self._default_gain / max(get("p_gain"), 1)
        if wheel:
            sign = -1.0 if speed & DIRECTION_BIT else 1.0
            mode, effort, profile = MODE_PWM, sign * (speed & 0x3FF) / 1023.0, 0.0
        else:
            mode, effort, profile = MODE_POSITION, 0.0, speed * model.velocity_unit_ticks
        command = Command(
            torque=torque,
            mode=mode,
            goal_position=float(goal),
            goal_velocity=0.0,
            effort=effort,
            profile_velocity=profile,
            profile_acceleration=acceleration,
            speed_cap=model.max_speed_ticks,
            time_constant=time_constant,
        )
        shutdown = get("shutdown")
        overload = None
        if shutdown & p1.ERR_OVERLOAD and not self.alarm & p1.ERR_OVERLOAD and torque:
            overload = model.overload_time_s
        temperature = None
        if shutdown & p1.ERR_OVERHEATING and not self.alarm & p1.ERR_OVERHEATING:
            temperature = float(get("temperature_limit"))
        return _Settings1(
            direction=1.0,
            offset=0,
            command=command,
            limits=Limits(overload, temperature),
            goal=goal,
            baud_register=get("baud_rate"),
            listening=True,
            top=top,
        )

    def _clamped(self, raw: float) -> float:
        top = self.table.field("goal_position").high
        assert isinstance(top, int)
        return min(max(raw, 0.0), float(top))

    def _publish(self) -> None:
        table = self.table
        put = table.put
        f = self._fields
        motor = self.motor
        settings = self._settings()
        if self.alarm & p1.ERR_OVERHEATING and motor.temperature <= table.get("temperature_limit"):
            self.alarm &= ~p1.ERR_OVERHEATING  # cooled down: the condition is gone
            self._invalidate()
        torque = settings.command.torque
        put(f["present_position"], round(self._clamped(motor.position)))
        speed = min(1023, round(abs(motor.velocity) / self.model.velocity_unit_ticks))
        put(f["present_speed"], speed | (DIRECTION_BIT if motor.velocity < 0 and speed else 0))
        load = motor.load if torque else 0.0
        magnitude = min(1023, round(abs(load) * 1000))
        put(f["present_load"], magnitude | (DIRECTION_BIT if load < 0 and magnitude else 0))
        put(f["present_voltage"], round(self.model.nominal_voltage_v * 10))
        put(f["present_temperature"], max(0, min(255, round(motor.temperature))))
        moving = abs(motor.velocity) > self.model.velocity_unit_ticks or (
            torque
            and settings.command.mode == MODE_POSITION
            and (motor.traj_position != settings.command.goal_position or motor.traj_velocity)
        )
        put(f["moving"], 1 if moving else 0)
        if self._is_mx:
            put(f["realtime_tick"], int((self._last - self._boot) * 1000) % 32768)

    def _to_register(self, raw: float) -> float:
        return raw
