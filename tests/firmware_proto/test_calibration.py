"""Goal ticks -> pulse width, per-channel calibration, the pulse rate limit and the slew model.

Portable: runs under CPython and, through test_micropython.py, under MicroPython.
Expectations are hand-computed from the calibration formula in calibration.py.
"""
# ruff: noqa: B905, RUF007 - MicroPython has neither zip(strict=) nor itertools.pairwise

import pytest

from firmware_proto.calibration import (
    Calibration,
    CalibrationError,
    calibration_from_dict,
)
from firmware_proto.channel import Channel
from firmware_proto.hal_sim import PulseLog, SimClock


def test_default_180_degree_servo_spans_ticks_1024_to_3072():
    cal = Calibration()  # 500..2500 us over 180 deg
    assert cal.min_ticks == 1024
    assert cal.max_ticks == 3072
    # 2000 us over 2048 ticks
    assert cal.us_per_tick == pytest.approx(2000.0 / 2048.0)
    assert cal.us_from_ticks(2048) == pytest.approx(1500.0)
    assert cal.us_from_ticks(1024) == pytest.approx(500.0)
    assert cal.us_from_ticks(3072) == pytest.approx(2500.0)
    assert cal.us_from_ticks(2560) == pytest.approx(2000.0)


def test_direction_minus_one_mirrors_the_map():
    cal = Calibration(min_us=1000, max_us=2000, range_deg=90.0, direction=-1)
    # 90 deg = 1024 ticks over 1000 us; centre 1500 us
    assert cal.min_ticks == 1536
    assert cal.max_ticks == 2560
    assert cal.us_from_ticks(1536) == pytest.approx(2000.0)
    assert cal.us_from_ticks(2560) == pytest.approx(1000.0)
    assert cal.us_from_ticks(2048 + 100) == pytest.approx(1500.0 - 100 * 1000.0 / 1024.0)


@pytest.mark.parametrize("ticks", [-100000, 0, 500, 1023, 3073, 4095, 10**9])
def test_pulses_never_leave_the_calibrated_range(ticks):
    cal = Calibration(min_us=700, max_us=2300, range_deg=160.0)
    us = cal.us_from_ticks(ticks)
    assert 700 <= us <= 2300


@pytest.mark.parametrize("ticks", [1024, 1500, 2048, 2049, 2600, 3072])
def test_ticks_from_us_inverts_us_from_ticks(ticks):
    for direction in (1, -1):
        cal = Calibration(direction=direction)
        assert cal.ticks_from_us(cal.us_from_ticks(ticks)) == ticks


@pytest.mark.parametrize(
    "kwargs",
    [
        {"min_us": 2000, "max_us": 1000},
        {"min_us": 100},
        {"max_us": 5000},
        {"range_deg": 0},
        {"direction": 0},
        {"direction": True},
        {"rate_us_per_s": 0},
        {"slew_deg_per_s": -1},
        {"safe_action": "explode"},
        {"neutral": 100},
        {"neutral": 2048.5},
        {"min_us": float("nan")},
        {"rate_us_per_s": "fast"},
    ],
)
def test_impossible_calibrations_are_refused_with_the_key_named(kwargs):
    with pytest.raises(CalibrationError) as info:
        Calibration(**kwargs)
    key = next(iter(kwargs))
    assert key in str(info.value)


def test_calibration_from_dict_names_unknown_keys_and_where():
    with pytest.raises(CalibrationError, match="channel 3.*min_pulse"):
        calibration_from_dict({"min_pulse": 500}, where="channel 3")
    cal = calibration_from_dict({"min_us": 600, "direction": -1}, where="channel 1")
    assert cal.min_us == 600 and cal.direction == -1 and cal.max_us == 2500
    assert calibration_from_dict(cal.to_dict()).to_dict() == cal.to_dict()


def _channel(**kwargs):
    clock = SimClock()
    log = PulseLog(clock)
    return Channel(Calibration(**kwargs), log), log, clock


def test_channel_starts_released_and_torque_on_starts_at_the_estimate():
    ch, log, _ = _channel()
    assert log.entries == [(0, None)]
    assert not ch.moving()
    ch.set_torque(True)
    assert log.pulse_us == pytest.approx(1500.0)  # estimate = neutral at boot
    ch.set_torque(False)
    assert log.pulse_us is None


def test_pulse_moves_at_exactly_the_rate_limit_then_settles():
    ch, log, _ = _channel(rate_us_per_s=1000.0, slew_deg_per_s=3000.0)
    ch.set_torque(True)
    ch.set_goal_ticks(3072)  # 2500 us, 1000 us away: one second at 1000 us/s
    for _ in range(25):  # 0.5 s in 20 ms frames
        ch.update(0.02)
    assert log.pulse_us == pytest.approx(2000.0)
    assert ch.moving()
    for _ in range(50):
        ch.update(0.02)
    assert log.pulse_us == pytest.approx(2500.0)
    steps = [b[1] - a[1] for a, b in zip(log.entries[1:], log.entries[2:])]
    assert max(abs(s) for s in steps) <= 1000.0 * 0.02 + 1e-9


def test_profile_velocity_tightens_but_never_loosens_the_rate_limit():
    ch, _, _ = _channel(rate_us_per_s=1000.0)
    # 512 ticks/s is 500 us/s on the default map
    ch.set_profile(512.0, 0.0)
    assert ch.max_rate_us() == pytest.approx(500.0)
    ch.set_profile(100000.0, 0.0)
    assert ch.max_rate_us() == pytest.approx(1000.0)


def test_acceleration_profile_is_trapezoidal_and_lands_on_the_goal():
    ch, log, _ = _channel(rate_us_per_s=1000.0)
    # 2048 ticks/s^2 = 2000 us/s^2: 0.5 s to reach full speed
    ch.set_profile(0.0, 2048.0)
    ch.set_torque(True)
    ch.set_goal_ticks(3072)
    dt = 0.01
    speeds = []
    previous = log.pulse_us
    for _ in range(300):
        ch.update(dt)
        speeds.append((log.pulse_us - previous) / dt)
        previous = log.pulse_us
    assert log.pulse_us == pytest.approx(2500.0)
    assert max(speeds) <= 1000.0 + 1e-6
    # ramps up: 0.1 s in, the speed is about a * t = 200 us/s, not the full 1000
    assert speeds[9] == pytest.approx(200.0, abs=25.0)
    moving = [s for s in speeds if s > 0]
    # 1000 us: 0.5 s up, 0.5 s cruising, 0.5 s down = 150 frames in closed form; the last
    # few frames of the ramp down are cut short by the snap onto the goal
    assert 140 <= len(moving) <= 151
    accels = [(b - a) / dt for a, b in zip(moving[:-2], moving[1:-1])]
    # every step keeps to the profile; only the final snap onto the goal may stop harder
    assert max(abs(x) for x in accels) <= 2000.0 + 1e-6


def test_estimate_lags_the_pulse_at_the_servo_slew_rate():
    # slew 90 deg/s on a 180 deg / 2000 us servo = 1000 us/s; the pulse is 4x faster
    ch, log, _ = _channel(rate_us_per_s=4000.0, slew_deg_per_s=90.0)
    ch.set_torque(True)
    ch.set_goal_ticks(3072)
    for _ in range(10):  # 0.2 s
        ch.update(0.02)
    assert log.pulse_us == pytest.approx(2300.0)
    assert ch.present_ticks() == ch.calibration.ticks_from_us(1500.0 + 200.0)
    assert ch.present_velocity_ticks() == pytest.approx(1000.0 / ch.calibration.us_per_tick)
    for _ in range(60):
        ch.update(0.02)
    assert ch.present_ticks() == 3072
    assert not ch.moving()


def test_hold_and_neutral_respect_the_rate_limit():
    ch, log, _ = _channel(rate_us_per_s=1000.0)
    ch.set_torque(True)
    ch.set_goal_ticks(3072)
    for _ in range(10):
        ch.update(0.02)
    ch.hold()
    held = log.pulse_us
    ch.update(0.02)
    assert log.pulse_us == pytest.approx(held)
    ch.go_neutral()
    ch.update(0.02)
    assert log.pulse_us == pytest.approx(held - 20.0)
