"""Motor dynamics on a simulated clock: profiles, limp, load, heat, overload, overheating.

Expectations come from the e-manual's unit definitions (Profile Velocity 0.229 rev/min,
Profile Acceleration 214.577 rev/min^2, 4096 ticks a turn) and closed forms of the model
documented in sim/dynamics.py, not from running the simulator.
"""

from __future__ import annotations

import math

import pytest

from dynamixel import protocol2 as p
from sim.clock import SimClock
from sim.faults import ServoFaults
from sim.models import get_model
from sim.servo import OVERHEATING_BIT, OVERLOAD_BIT, SimServo

VELOCITY_UNIT = 0.229 * 4096 / 60  # ticks/s per Profile Velocity unit
ACCEL_UNIT = 214.577 * 4096 / 3600  # ticks/s^2 per Profile Acceleration unit


def make(model: str = "XM430", faults: ServoFaults | None = None, **kw: object) -> tuple:
    clock = SimClock()
    servo = SimServo(1, model, clock=clock, faults=faults, **kw)  # type: ignore[arg-type]
    return servo, clock


def ok(servo: SimServo, name: str, value: int) -> None:
    assert servo.write_field(name, value) == p.ERR_NONE, name


def sample(servo: SimServo, clock: SimClock, until: float, step: float = 0.01) -> list:
    out = []
    while clock.now() < until - 1e-9:
        clock.advance(step)
        out.append((round(clock.now(), 6), servo.read_field("present_position")))
    return out


def test_rectangular_profile_moves_at_profile_velocity() -> None:
    servo, clock = make()
    ok(servo, "profile_velocity", 100)
    ok(servo, "torque_enable", 1)
    ok(servo, "goal_position", 3048)
    trace = dict(sample(servo, clock, 1.2))
    slope = (trace[0.5] - trace[0.2]) / 0.3
    assert slope == pytest.approx(100 * VELOCITY_UNIT, rel=0.01)
    assert servo.read_field("present_velocity") == 0
    assert trace[1.2] == 3048
    assert servo.read_field("moving") == 0
    assert servo.read_field("moving_status") & 0x01  # in position


def test_present_velocity_and_moving_while_cruising() -> None:
    servo, clock = make()
    ok(servo, "profile_velocity", 80)
    ok(servo, "torque_enable", 1)
    ok(servo, "goal_position", 4000)
    clock.advance(0.3)
    assert servo.read_field("present_velocity") == 80
    assert servo.read_field("moving") == 1
    status = servo.read_field("moving_status")
    assert status & 0x02 and status & 0x30 == 0x10  # profile ongoing, rectangular


def test_trapezoidal_profile_follows_the_closed_form() -> None:
    servo, clock = make("XL430")
    ok(servo, "profile_velocity", 100)
    ok(servo, "profile_acceleration", 10)
    ok(servo, "torque_enable", 1)
    ok(servo, "goal_position", 4048)
    v, a, distance = 100 * VELOCITY_UNIT, 10 * ACCEL_UNIT, 2000.0
    assert servo.read_field("moving_status") & 0x30 == 0x30  # trapezoid
    clock.advance(0.3)  # still accelerating (ramp lasts v / a = 0.64 s)
    assert servo.read_field("position_trajectory") - 2048 == pytest.approx(0.5 * a * 0.09, abs=2)
    total = distance / v + v / a
    clock.advance(total - 0.3 - 0.05)
    assert servo.read_field("position_trajectory") < 4048
    clock.advance(0.1)
    assert servo.read_field("position_trajectory") == 4048


def test_short_move_is_a_triangle() -> None:
    servo, _ = make("XL430")
    ok(servo, "profile_velocity", 200)
    ok(servo, "profile_acceleration", 5)
    ok(servo, "torque_enable", 1)
    ok(servo, "goal_position", 2148)  # 100 ticks, far too short to reach 200 units
    assert servo.read_field("moving_status") & 0x30 == 0x20


def test_step_moves_as_fast_as_velocity_limit_and_motor_allow() -> None:
    for name in ("XM430", "XL330"):
        servo, clock = make(name)
        model = get_model(name)
        expected = min(servo.read_field("velocity_limit") * VELOCITY_UNIT, model.max_speed_ticks)
        ok(servo, "torque_enable", 1)
        ok(servo, "goal_position", 4095)
        trace = dict(sample(servo, clock, 0.25))
        assert (trace[0.2] - trace[0.1]) / 0.1 == pytest.approx(expected, rel=0.01)


def test_new_goal_mid_move_keeps_velocity_continuous() -> None:
    servo, clock = make("XL430")
    ok(servo, "profile_velocity", 100)
    ok(servo, "profile_acceleration", 20)
    ok(servo, "torque_enable", 1)
    ok(servo, "goal_position", 3500)
    clock.advance(0.4)
    before = servo.read_field("velocity_trajectory")
    ok(servo, "goal_position", 3000)  # override while moving
    clock.advance(0.001)
    after = servo.read_field("velocity_trajectory")
    assert before > 50 and abs(after - before) <= 1  # no jump; decelerates from there


def test_torque_off_limps_to_rest_and_holds_without_it() -> None:
    servo, clock = make(faults=ServoFaults(rest_position=1000.0), position=2000.0)
    clock.advance(1.0)
    tau = get_model("XM430").limp_time_constant_s
    expected = 1000 + 1000 * math.exp(-1.0 / tau)
    assert servo.read_field("present_position") == pytest.approx(expected, abs=1)
    held, clock2 = make(position=2000.0)
    clock2.advance(1.0)
    assert held.read_field("present_position") == 2000
    # with torque on the horn stays at its goal, whatever gravity does
    servo2, clock3 = make(faults=ServoFaults(rest_position=1000.0), position=2000.0)
    ok(servo2, "torque_enable", 1)
    clock3.advance(2.0)
    assert servo2.read_field("present_position") == 2000


def test_temperature_rises_with_load_only() -> None:
    model = get_model("XM430")
    idle, clock = make()
    ok(idle, "torque_enable", 1)
    clock.advance(60.0)
    assert idle.read_field("present_temperature") == 25
    loaded, clock = make(faults=ServoFaults(obstacle=2100.0))
    ok(loaded, "shutdown", 0)  # no overload shutdown: keep pushing
    ok(loaded, "torque_enable", 1)
    ok(loaded, "goal_position", 2600)
    clock.advance(60.0)
    rise = 1 - math.exp(-60 / model.thermal_time_constant_s)
    expected = 25 + model.thermal_rise_at_stall_c * rise
    assert loaded.read_field("present_temperature") == pytest.approx(expected, abs=1.5)
    assert loaded.read_field("present_position") == 2100  # the obstacle holds it
    assert loaded.read_field("present_current") > 0.9 * 2300 / 2.69  # near stall current


def test_goal_against_obstacle_trips_overload_and_drops_torque() -> None:
    servo, clock = make("XL430", faults=ServoFaults(obstacle=2100.0))
    ok(servo, "torque_enable", 1)
    ok(servo, "goal_position", 2600)
    clock.advance(0.5)
    assert servo.read_field("present_load") > 950  # 0.1 % units: saturated
    assert servo.read_field("hardware_error_status") == 0
    clock.advance(1.0)  # saturated for longer than the overload time
    assert servo.read_field("hardware_error_status") == OVERLOAD_BIT
    assert servo.read_field("torque_enable") == 0
    assert servo.read_field("present_load") == 0
    assert servo.write_field("torque_enable", 1) == p.ERR_RESULT_FAIL
    assert servo.hardware_error_counts["overload"] == 1


def test_stall_fault_jams_the_horn_at_its_time() -> None:
    servo, clock = make(faults=ServoFaults(stall_at=0.5))
    servo.start(clock.now())
    ok(servo, "profile_velocity", 50)
    ok(servo, "torque_enable", 1)
    ok(servo, "goal_position", 3000)
    clock.advance(0.5)
    jammed_at = servo.read_field("present_position")
    assert jammed_at > 2048
    clock.advance(0.5)
    assert servo.read_field("present_position") == jammed_at
    clock.advance(1.0)
    assert servo.read_field("hardware_error_status") & OVERLOAD_BIT
    assert servo.fault_counts["stall"] == 1


def test_a_stall_with_stall_for_frees_the_horn_at_its_time() -> None:
    servo, clock = make(faults=ServoFaults(stall_at=0.5, stall_for=1.0))
    servo.start(clock.now())
    ok(servo, "profile_velocity", 50)
    ok(servo, "torque_enable", 1)
    ok(servo, "goal_position", 2400)
    clock.advance(0.5)
    jammed_at = servo.read_field("present_position")
    clock.advance(0.9)  # still jammed, just before its end (and before the overload trips)
    assert servo.read_field("present_position") == jammed_at
    clock.advance(3.0)  # free from 1.5 s on: it reaches its goal
    assert servo.read_field("present_position") == 2400
    assert servo.fault_counts["stall"] == 1


def test_overheat_fault_trips_at_the_limit() -> None:
    model = get_model("XM430")
    servo, clock = make(faults=ServoFaults(overheat_at=0.5, overheat_rate=10.0))
    servo.start(clock.now())
    ok(servo, "torque_enable", 1)
    # T = 25 + r*tau*(1 - exp(-t/tau)) reaches the 80 degC limit at t = -tau*ln(1 - 55/(r*tau))
    tau = model.thermal_time_constant_s
    t_trip = 0.5 - tau * math.log(1 - 55 / (10.0 * tau))
    clock.advance(t_trip - 0.1)
    assert servo.read_field("hardware_error_status") == 0
    clock.advance(0.2)
    assert servo.read_field("hardware_error_status") == OVERHEATING_BIT
    assert servo.read_field("torque_enable") == 0
    assert servo.read_field("present_temperature") >= 80


def test_shutdown_bits_gate_the_errors() -> None:
    servo, clock = make("XL430", faults=ServoFaults(obstacle=2100.0))
    ok(servo, "shutdown", OVERHEATING_BIT)  # overload not enabled
    ok(servo, "torque_enable", 1)
    ok(servo, "goal_position", 2600)
    clock.advance(3.0)
    assert servo.read_field("hardware_error_status") == 0
    assert servo.read_field("torque_enable") == 1


def test_homing_offset_and_reverse_direction() -> None:
    servo, clock = make(position=1000.0)
    ok(servo, "homing_offset", 500)
    assert servo.read_field("present_position") == 1500
    ok(servo, "drive_mode", 1)  # reverse
    assert servo.read_field("present_position") == -500
    ok(servo, "operating_mode", 4)  # extended position: negative goals allowed
    ok(servo, "torque_enable", 1)
    ok(servo, "goal_position", -400)
    clock.advance(1.0)
    assert servo.read_field("present_position") == -400
    assert servo.motor.position == pytest.approx(900)  # raw moved the other way


def test_goal_position_limits_in_position_mode() -> None:
    servo, _ = make()
    ok(servo, "max_position_limit", 3000)
    ok(servo, "torque_enable", 1)
    assert servo.write_field("goal_position", 3001) == p.ERR_DATA_RANGE
    assert servo.write_field("goal_position", 3000) == p.ERR_NONE


def test_time_based_profile_finishes_in_the_given_time() -> None:
    servo, clock = make("XL430")
    ok(servo, "drive_mode", 4)  # time-based profile
    ok(servo, "profile_velocity", 800)  # total move time, ms
    ok(servo, "profile_acceleration", 200)  # acceleration time, ms
    ok(servo, "torque_enable", 1)
    ok(servo, "goal_position", 2548)
    clock.advance(0.75)
    assert servo.read_field("position_trajectory") < 2548
    clock.advance(0.1)
    assert servo.read_field("position_trajectory") == 2548


def test_velocity_mode_runs_at_goal_velocity() -> None:
    servo, clock = make("XL330")
    ok(servo, "operating_mode", 1)
    ok(servo, "torque_enable", 1)
    ok(servo, "goal_velocity", -100)
    trace = dict(sample(servo, clock, 0.6))
    assert (trace[0.5] - trace[0.3]) / 0.2 == pytest.approx(-100 * VELOCITY_UNIT, rel=0.02)


def test_reboot_restarts_the_tick_and_keeps_the_position() -> None:
    servo, clock = make()
    clock.advance(2.5)
    assert servo.read_field("realtime_tick") == 2500
    servo.on_reboot()
    clock.advance(0.1)
    assert servo.read_field("realtime_tick") == 100
    assert servo.read_field("goal_position") == servo.read_field("present_position")


def test_long_idle_is_cheap_and_exact() -> None:
    servo, clock = make(faults=ServoFaults(rest_position=2000.0), position=2100.0)
    clock.advance(3600.0)  # closed form at rest: no million tiny steps
    assert servo.read_field("present_position") == 2000
    assert servo.read_field("present_temperature") == 25
