"""The planner's ramp (``controller.planner.ramp``), the move to neutral on exit and the
start of a plan in the service (issue 19 item 1).

Its old "brake as hard as allowed" fallback braked the wrong way for a servo moving away
from its target: ``_ramp_1d(2300, 50, 2048, 60, 40)`` accelerated away for 100,000 frames
(6,002,300 ticks, clipped to the jaw's max), which left the jaw at 2560 after Ctrl-C. These
tests prove the ramp from every start, step and target inside the limits: a property test
(hypothesis) and the issue's own sweep. The expectations are derived from the limits alone:
the braking distance of a step (``s - a + s - 2a + ...``), the range, the limiter.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.config import HeadConfig, load_head
from controller.planner import PlanLimits, _ramp_1d, ramp
from controller.safety import SafetyLimiter

HEAD = load_head()
T = HEAD.bus.period


def braking_distance(speed: int, accel: int) -> int:
    """Ticks covered braking from ``speed`` a frame by ``accel`` a frame, summed by hand:
    (speed - accel) + (speed - 2 accel) + ... while positive."""
    total, v = 0, speed - accel
    while v > 0:
        total, v = total + v, v - accel
    return total


def check_path(path: list[int], start: int, step: int, target: int, lim: dict[str, int]) -> None:
    """The properties every ramp must have (see the module docstring)."""
    low, high, vmax, amax = lim["low"], lim["high"], lim["vmax"], lim["amax"]
    x = np.array([start, *path], dtype=np.int64)
    if start == target and step == 0:
        assert path == []
        return
    # It reaches the target and is at rest there (its last step is none).
    assert x[-1] == target and x[-2] == target, path[-5:]
    # It never leaves the range.
    assert np.all((x >= low) & (x <= high))
    steps = np.diff(np.concatenate([[start - step], x]))
    # Every step within the velocity bound (the first one is the given motion).
    assert np.all(np.abs(steps[1:]) <= vmax)
    # Every step change within the acceleration bound, except onto a range end that a start
    # moving into it too fast could only reach by stopping there.
    changes = np.abs(np.diff(steps))
    at_end = (x[1:] == low) | (x[1:] == high)
    assert np.all((changes <= amax) | at_end), (changes.max(), path[:10])
    # It moves away from the target no farther than the given motion's braking distance:
    # every tick moved away is a tick moved back, so the path's travel is the distance to
    # the target plus twice that.
    travel = int(np.abs(np.diff(x)).sum())
    away = (travel - abs(start - target)) / 2
    assert away <= braking_distance(abs(step), amax), (away, path[:10])


def test_the_reported_runaway_brakes_and_arrives() -> None:
    # The issue's case: the jaw at 2300 moving +50 a frame, neutral 2048, 60 / 40 a frame.
    path = _ramp_1d(2300, 50, 2048, 60, 40, 2048, 2560)
    lim = {"low": 2048, "high": 2560, "vmax": 60, "amax": 40}
    check_path(path, 2300, 50, 2048, lim)
    # By hand: brake 50 -> 10 (2310), reverse -30 (2280), then -60 a frame, braking in time.
    assert path[:3] == [2310, 2280, 2220]
    assert len(path) < 12


def test_the_issues_sweep_of_starts_and_steps_all_arrive() -> None:
    # 65 starts x 31 steps over the jaw's range (the sweep that found 330 runaways of 2,015),
    # each ramped to neutral with the jaw's own whole-tick bounds, through ``ramp``.
    jaw = replace(HEAD, servos=(HEAD.servo("jaw"),))
    limits = PlanLimits.from_head(jaw)
    lim = {
        "low": 2048,
        "high": 2560,
        "vmax": int(limits.step_int[0]),
        "amax": int(limits.accel_int[0]),
    }
    pairs = 0
    for start in range(2048, 2561, 8):
        for step in range(-60, 61, 4):
            path = ramp(limits, [float(start)], [float(step)], [2048.0])[:, 0].tolist()
            check_path(path, start, step, 2048, lim)
            pairs += 1
    assert pairs == 2015


def one_servo(low: int, high: int, vmax: float, amax: float) -> HeadConfig:
    servo = replace(
        HEAD.servo("jaw"),
        min=low,
        max=high,
        neutral=low,
        velocity_limit=vmax,
        acceleration_limit=amax,
    )
    return replace(HEAD, servos=(servo,))


@st.composite
def ramp_cases(draw: st.DrawFn) -> tuple[HeadConfig, int, int, int]:
    """A servo with any limits that allow whole-tick motion at 50 Hz, and a start, a step
    and a target inside them."""
    low = draw(st.integers(0, 4000))
    high = draw(st.integers(low + 1, min(low + 1500, 4095)))
    vmax = draw(st.floats(60.0, 20_000.0))
    amax = draw(st.floats(3000.0, 2_000_000.0))
    head = one_servo(low, high, vmax, amax)
    limits = PlanLimits.from_head(head)
    s = int(limits.step_int[0])
    start = draw(st.integers(low, high))
    step = draw(st.integers(-s, s))
    target = draw(st.integers(low, high))
    return head, start, step, target


def can_stop(start: int, step: int, low: int, high: int, amax: int) -> bool:
    """Whether braking from ``step`` stops before the range end it moves toward."""
    room = start - low if step < 0 else high - start
    return abs(step) + braking_distance(abs(step), amax) <= room


@settings(max_examples=300, deadline=None)
@given(case=ramp_cases())
def test_a_ramp_from_any_state_inside_the_limits_arrives_and_passes_the_limiter(
    case: tuple[HeadConfig, int, int, int],
) -> None:
    head, start, step, target = case
    limits = PlanLimits.from_head(head)
    servo = head.servos[0]
    lim = {
        "low": servo.min,
        "high": servo.max,
        "vmax": int(limits.step_int[0]),
        "amax": int(limits.accel_int[0]),
    }
    path = ramp(limits, [float(start)], [float(step)], [float(target)])[:, 0]
    check_path(path.tolist(), start, step, target, lim)
    # The limiter, in the state the ramp starts from (at ``start``, moving ``step`` a frame
    # for the last frame), passes every goal unchanged. White box: its state is set directly.
    limiter = SafetyLimiter(head.servos)
    limiter._last[:] = start
    limiter._vel[:] = step / T
    limiter._dt = T
    sent = [int(limiter.step([float(g)], T)[0]) for g in path]
    assert sent == path.tolist()
    clamps = limiter.counts_by_kind()
    if can_stop(start, step, servo.min, servo.max, lim["amax"]):
        assert sum(clamps.values()) == 0, clamps
    else:  # only stopping at the range end breaks the acceleration bound
        assert clamps["nonfinite"] == clamps["range"] == clamps["rate"] == 0


def test_a_target_outside_the_range_is_refused_by_the_1d_ramp() -> None:
    with pytest.raises(ValueError, match="2600 is outside the range 2048..2560"):
        _ramp_1d(2300, 0, 2600, 60, 40, 2048, 2560)
