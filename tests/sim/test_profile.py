"""The servo's own profile (e-manual "What is the Profile", "Profile Velocity(112)"), as a
property of the simulated servo on its own clock.

Whatever goals arrive and whenever, the velocity-based profile's desired velocity never
exceeds Profile Velocity, changes by at most Profile Acceleration, and ends at rest on the
last goal; the horn, following it through the position loop, never reports a Present
Velocity above it (plus the register's rounding of one count). The expectations are the
e-manual's definitions of the registers, not a run of the simulator.
"""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from dynamixel import protocol2 as p
from sim.clock import SimClock
from sim.servo import SimServo
from sim.servo1 import SimServo1

VELOCITY_UNIT = 0.229 * 4096 / 60  # ticks/s per Profile Velocity / Present Velocity count
ACCEL_UNIT = 214.577 * 4096 / 3600  # ticks/s^2 per Profile Acceleration count
AX_SPEED_UNIT = 0.111 * 1024 * 360 / 300 / 60  # ticks/s per Moving / Present Speed count

moves = st.lists(
    st.tuples(st.integers(1000, 3000), st.integers(1, 60)),  # (goal, ms until the next)
    min_size=1,
    max_size=25,
)


def _ok(servo: SimServo | SimServo1, name: str, value: int) -> None:
    assert servo.write_field(name, value) == p.ERR_NONE, name


@settings(max_examples=60, deadline=None)
@given(
    velocity=st.integers(20, 300),
    acceleration=st.integers(1, 600),
    model=st.sampled_from(["XM430", "XL430", "XL330"]),
    sequence=moves,
)
def test_profile_bounds_velocity_and_acceleration_for_any_goals(
    velocity: int, acceleration: int, model: str, sequence: list[tuple[int, int]]
) -> None:
    clock = SimClock()
    servo = SimServo(1, model, clock=clock, position=2000.0)
    _ok(servo, "profile_velocity", velocity)
    _ok(servo, "profile_acceleration", acceleration)
    _ok(servo, "torque_enable", 1)
    v_max = min(velocity, servo.read_field("velocity_limit")) * VELOCITY_UNIT
    a_step = acceleration * ACCEL_UNIT * 0.001  # the most the velocity may change in 1 ms
    previous = 0.0
    for goal, hold_ms in sequence:
        _ok(servo, "goal_position", goal)
        for _ in range(hold_ms):
            clock.advance(0.001)
            servo.refresh()  # the dynamics run up to the clock when looked at
            desired = servo.motor.traj_velocity
            assert abs(desired) <= v_max * (1 + 1e-9)
            # One step's change, or on the step that lands on the goal one and the stop
            # (from below one step's change, or from a crawl of 1 tick/s within half a
            # tick of it).
            assert abs(desired - previous) <= a_step + max(a_step, 1.0) + 1e-6
            previous = desired
            assert abs(servo.read_field("present_velocity")) <= velocity + 1
    last = sequence[-1][0]
    clock.advance(30.0)
    assert servo.read_field("position_trajectory") == last
    assert servo.read_field("present_position") == last
    assert servo.read_field("present_velocity") == 0


def test_a_goal_too_close_to_stop_for_overshoots_and_comes_back() -> None:
    clock = SimClock()
    servo = SimServo(1, "XL430", clock=clock, position=2000.0)
    _ok(servo, "profile_velocity", 200)
    _ok(servo, "profile_acceleration", 20)
    _ok(servo, "torque_enable", 1)
    _ok(servo, "goal_position", 4000)
    clock.advance(0.5)  # accelerating still: v = a t
    servo.refresh()  # the dynamics run up to the clock when looked at
    speed = servo.motor.traj_velocity
    assert speed > 0
    here = servo.read_field("position_trajectory")
    _ok(servo, "goal_position", here + 2)  # 2 ticks ahead: far too close to brake for
    a = 20 * ACCEL_UNIT
    furthest = here
    for _ in range(2000):
        clock.advance(0.001)
        furthest = max(furthest, servo.read_field("position_trajectory"))
    # Braking at Profile Acceleration from v takes v^2 / 2a: it passes the goal by about
    # that (velocity override keeps the velocity continuous), then returns to it.
    assert furthest - here > 0.8 * speed**2 / (2 * a)
    clock.advance(5.0)
    assert servo.read_field("position_trajectory") == here + 2


def test_writing_operating_mode_resets_the_profile() -> None:
    servo = SimServo(1, "XM430", clock=SimClock())
    _ok(servo, "profile_velocity", 100)
    _ok(servo, "profile_acceleration", 50)
    _ok(servo, "operating_mode", 3)  # the same mode, written again: the e-manual resets anyway
    assert servo.read_field("profile_velocity") == 0
    assert servo.read_field("profile_acceleration") == 0


@settings(max_examples=30, deadline=None)
@given(speed=st.integers(1, 1023), sequence=moves)
def test_ax_moving_speed_bounds_present_speed(speed: int, sequence: list[tuple[int, int]]) -> None:
    clock = SimClock()
    servo = SimServo1(1, "AX-12A", clock=clock, position=512.0)
    _ok(servo, "moving_speed", speed)
    _ok(servo, "torque_enable", 1)
    top = servo.model.max_speed_ticks  # the AX-12A's no-load 59 rev/min
    for goal, hold_ms in sequence:
        _ok(servo, "goal_position", goal * 1023 // 3000)
        for _ in range(hold_ms):
            clock.advance(0.001)
            present = servo.read_field("present_speed") & 0x3FF  # bit 10 is the direction
            assert present * AX_SPEED_UNIT <= min(speed * AX_SPEED_UNIT, top) + AX_SPEED_UNIT


def test_ax_moving_speed_zero_is_as_fast_as_the_motor_goes() -> None:
    clock = SimClock()
    servo = SimServo1(1, "AX-12A", clock=clock, position=200.0)
    _ok(servo, "torque_enable", 1)
    _ok(servo, "goal_position", 900)  # Moving Speed is 0 (factory): no speed control
    clock.advance(0.2)
    top = servo.model.max_speed_ticks
    assert abs(servo.velocity) > 0.95 * top
    assert (servo.read_field("present_speed") & 0x3FF) * AX_SPEED_UNIT <= top + AX_SPEED_UNIT
