"""Lag calibration: the fit on known data, the simulator's known time constants recovered
through the real dynamixel-sdk on its pty (wire timing on), and the calibration file."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from controller.calibration import Calibration, ServoCalibration
from controller.config import ConfigError, HeadConfig, load_head
from controller.dynamixel import DynamixelBus
from controller.lag import LagFit, calibrate_lag, fit_lag, step_response, with_lag
from controller.planner import PlanLimits
from sim.models import get_model
from tests.sim_time import SimTime, sim_time_bus

HEAD = load_head()
POSITION_P_GAIN = "position_p_gain"  # X-series control table, e-Manual: address 84, 2 bytes


@pytest.mark.parametrize(("delay", "tau"), [(0.0, 0.02), (0.004, 0.035), (0.012, 0.008)])
def test_the_fit_recovers_known_parameters(delay: float, tau: float) -> None:
    # Steps written at irregular times, positions read irregularly and rounded to ticks:
    # the model that made them is recovered.
    rng = np.random.default_rng(3)
    writes = np.cumsum(rng.uniform(0.2, 0.3, 8))
    goals = 2048 + np.array([40, 0, -40, 0, 40, 0, -40, 0])
    t = np.sort(rng.uniform(writes[0] - 0.05, writes[-1] + 0.25, 3000))
    jumps = np.diff(np.concatenate([[2048], goals]))
    x = np.round(step_response(t, writes, jumps.astype(float), delay, tau, 2048.0))
    fit = fit_lag(writes, goals, 2048.0, t, x)
    assert fit.delay == pytest.approx(delay, abs=1e-3)
    assert fit.time_constant == pytest.approx(tau, rel=0.05)
    assert fit.rms < 0.5  # tick rounding only


def test_no_motion_is_an_error_not_a_fit() -> None:
    with pytest.raises(ValueError, match="torque"):
        fit_lag([0.1], [2090], 2048.0, np.linspace(0, 1, 100), np.full(100, 2048.0))


def test_the_lead_time_is_the_ramp_lag_of_the_model() -> None:
    # A goal ramp of s ticks a frame through x_{k+1} = a x_k + (1 - a) g_k settles with
    # g_k - x_k = s / (1 - a) (x_k read as g_k is sent, as the player reads it): the horn
    # is T / (1 - a) behind, plus the dead time.
    T, tau, delay = 0.02, 0.02, 0.001
    a = math.exp(-T / tau)
    x, g = 0.0, 0.0
    for _ in range(200):
        g += 10.0
        behind = g - x  # the goal just sent against the horn read with it
        x = a * x + (1 - a) * g
    frames_behind = behind / 10.0
    assert LagFit(delay, tau, 0, 0).lead_time(T) == pytest.approx(delay + frames_behind * T)


@pytest.fixture
def sim_bus() -> Iterator[tuple[DynamixelBus, SimTime]]:
    """The default head's servos on the simulator's own clock (tests/sim_time.py): a reading
    is stamped at the instant the servo was read, however busy the machine."""
    with sim_time_bus(HEAD) as (bus, _, time):
        bus.connect()
        yield bus, time


@pytest.mark.slow
def test_the_simulators_time_constants_are_recovered(
    sim_bus: tuple[DynamixelBus, SimTime],
) -> None:
    # The simulator's position loop: tau = the model's constant x default P gain / P gain
    # (sim/dynamics.py). Halving the jaw's P gain doubles its tau; the others keep theirs.
    bus, time = sim_bus
    model = get_model("XM430-W350-T")
    default_gain = 800  # the XM430-W350's Position P Gain default (e-Manual; sim table)
    bus.write_register("jaw", POSITION_P_GAIN, default_gain // 2)
    lines: list[str] = []
    names = ["jaw", "lower_lip", "upper_lip"]
    fits = calibrate_lag(bus, HEAD, lines.append, names, clock=time.now, sleep=time.sleep)
    assert set(fits) == {"jaw", "lower_lip", "upper_lip"}
    expected = {
        "jaw": model.position_time_constant_s * 2,
        "lower_lip": get_model("XL430-W250-T").position_time_constant_s,
        "upper_lip": get_model("XL330-M288-T").position_time_constant_s,
    }
    for name, tau in expected.items():
        assert fits[name].time_constant == pytest.approx(tau, rel=0.2), name
        # The dead time is the servo's own profile (setup writes acceleration_limit into
        # Profile Acceleration, 214.577 rev/min^2 = 244.1 ticks/s^2 a count, rounded down):
        # a step of one frame's acceleration becomes a triangle from rest to rest, whose
        # middle, sqrt(step / a) after the write, is where a pure delay fits it; the bytes
        # on the wire and a pty hop add well under a millisecond.
        servo = HEAD.servo(name)
        one = HeadConfig(HEAD.name, HEAD.bus, (servo,), HEAD.source)
        step = float(PlanLimits.from_head(one).accel_int[0])
        unit = 214.577 * 4096 / 3600
        profile = math.floor(servo.acceleration_limit / unit) * unit
        assert fits[name].delay == pytest.approx(math.sqrt(step / profile), rel=0.3), name
    assert len(lines) == 3 and all("time constant" in line for line in lines)
    # The steps were inside the limits; torque is off again afterwards.
    assert bus.read_torque(["jaw"]) == {"jaw": False}


def test_the_lags_go_into_the_calibration_file(tmp_path: Path) -> None:
    existing = Calibration("default-mouth", {"jaw": ServoCalibration(2050, 2500, 2060)})
    fits = {"jaw": LagFit(0.001, 0.025, 0.3, 500), "lower_lip": LagFit(0.0, 0.018, 0.2, 400)}
    cal = with_lag(HEAD, fits, existing)
    path = tmp_path / "cal.toml"
    cal.save(path)
    back = Calibration.load(path)
    jaw = back.servos["jaw"]
    assert (jaw.min, jaw.max, jaw.neutral) == (2050, 2500, 2060)  # kept from the file
    assert jaw.time_constant == 0.025 and jaw.delay == 0.001
    assert jaw.lead_time == pytest.approx(fits["jaw"].lead_time(HEAD.bus.period), abs=1e-6)
    lip = back.servos["lower_lip"]  # not in the file before: the head's range
    assert (lip.min, lip.max) == (HEAD.servo("lower_lip").min, HEAD.servo("lower_lip").max)
    applied = back.apply(HEAD).servo("jaw")
    assert (applied.time_constant, applied.delay) == (0.025, 0.001)
    assert applied.lead_time == jaw.lead_time
    assert back.apply(HEAD).servo("upper_lip") == HEAD.servo("upper_lip")


def test_a_bad_lag_in_the_file_names_the_key(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text(
        "[servos.jaw]\nmin = 2048\nmax = 2500\nneutral = 2048\ntime_constant = -1\n", "utf-8"
    )
    with pytest.raises(ConfigError, match=r"servos\.jaw\.time_constant"):
        Calibration.load(path)
    path.write_text("[servos.jaw]\nmin = 2048\nmax = 2500\nneutral = 2048\ntau = 0.1\n", "utf-8")
    with pytest.raises(ConfigError, match="optionally lead_time"):
        Calibration.load(path)
