"""One per-servo array type (controller/servo_arrays.py): the limiter and the planner take
their bounds from the same ServoArrays; every bound is a whole tick inside the calibrated
range, and goals exactly at the whole-tick bounds pass the limiter with no clamp."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controller.config import HeadConfig, load_head
from controller.mapping import ServoMap
from controller.planner import PlanLimits, PlanState, integer_goals, ramp
from controller.safety import SafetyLimiter
from controller.servo_arrays import ServoArrays

HEAD = load_head()


def _calibrated(head: HeadConfig) -> HeadConfig:
    # A calibration narrows each range to odd ends, off the round numbers of the head file.
    servos = tuple(
        dataclasses.replace(s, min=s.neutral - 101 - 7 * i, max=s.neutral + 203 + 5 * i)
        for i, s in enumerate(head.servos)
    )
    return dataclasses.replace(head, servos=servos)


def test_the_limiter_and_the_planner_share_one_servo_arrays() -> None:
    head = _calibrated(HEAD)
    limiter = SafetyLimiter(head.servos)
    limits = PlanLimits.from_head(head)
    assert limiter.arrays is limits.arrays is ServoArrays.from_servos(head.servos)
    arrays = limiter.arrays
    assert limiter.low is arrays.low and limiter.high is arrays.high
    assert limiter.vmax is arrays.vmax and limiter.amax is arrays.amax
    np.testing.assert_array_equal(limits.low, arrays.low)
    np.testing.assert_array_equal(limits.high, arrays.high)
    step, accel = arrays.whole_tick_bounds(head.bus.period)
    np.testing.assert_array_equal(limits.step_int, step)
    np.testing.assert_array_equal(limits.accel_int, accel)
    # Shared, so read-only: no user can move another's range.
    with pytest.raises(ValueError, match="read-only"):
        arrays.low[0] = 0
    # A head with other figures gets its own arrays.
    assert ServoArrays.from_servos(HEAD.servos) is not arrays


def test_every_bound_is_a_whole_tick_inside_the_calibrated_range() -> None:
    head = _calibrated(HEAD)
    arrays = ServoArrays.from_servos(head.servos)
    assert arrays.low.dtype == arrays.high.dtype == np.int64
    assert [(int(a), int(b)) for a, b in zip(arrays.low, arrays.high, strict=True)] == [
        (s.min, s.max) for s in head.servos
    ]
    # The one rounding rule: half to even, then into the range; huge values cannot wrap.
    m = arrays.size
    lo, hi = arrays.low, arrays.high
    x = np.stack(
        [lo - 0.5, lo + 0.5, lo + 1.5, hi + 0.5, hi - 0.5, np.full(m, 1e300), -np.full(m, 1e300)]
    )
    t = arrays.ticks(x)
    assert t.dtype == np.int64 and np.all((t >= lo) & (t <= hi))
    expected_lo = np.where(lo % 2 == 0, lo, lo + 1)  # lo + 0.5 goes to the even neighbour
    np.testing.assert_array_equal(t[1], expected_lo)
    np.testing.assert_array_equal(t[5], hi)
    np.testing.assert_array_equal(t[6], lo)
    assert arrays.tick(0, 1e300) == int(hi[0]) and arrays.tick(0, -np.inf) == int(lo[0])
    assert (arrays.tick(0, 2048.5), arrays.tick(0, 2049.5)) == (2048, 2050)  # half to even
    # Whatever the planner makes whole, its goals are inside the range.
    limits = PlanLimits.from_head(head)
    rng = np.random.default_rng(1)
    real = rng.normal(2048, 2000, (40, m))
    goals = integer_goals(real, PlanState.at_rest(arrays.neutral), limits)
    assert goals.dtype == np.int64 and np.all((goals >= lo) & (goals <= hi))
    path = ramp(limits, arrays.neutral, np.zeros(m), rng.normal(2048, 4000, m))
    assert np.all((path >= lo) & (path <= hi))
    # The map's float ticks saturate into the same range.
    ticks = ServoMap(head.servos).ticks(rng.normal(0, 3, (40, len(ServoMap(head.servos).names))))
    assert np.all((ticks >= lo) & (ticks <= hi))


def _bang_bang(arrays: ServoArrays, step: np.ndarray, accel: np.ndarray) -> np.ndarray:
    """Goals (n, m) from min: steps growing by ``accel`` to ``step``, held, then shrinking."""
    paths = []
    for i in range(arrays.size):
        up = [*range(int(accel[i]), int(step[i]), int(accel[i])), int(step[i]), int(step[i])]
        paths.append(int(arrays.low[i]) + np.cumsum([0, *up, *up[::-1]]))
    n = max(len(p) for p in paths)
    return np.array([np.pad(p, (0, n - len(p)), mode="edge") for p in paths]).T


@pytest.mark.parametrize("period", [0.02, 0.01, 1 / 30])
def test_goals_at_the_whole_tick_bounds_pass_the_limiter_unclamped(period: float) -> None:
    # From rest at min, each servo speeds up by the step-change bound a frame up to the step
    # bound, holds it, then brakes the same way: every goal exactly at a bound, none beyond.
    wide = [dataclasses.replace(s, min=100, neutral=2048, max=4000) for s in HEAD.servos]
    arrays = ServoArrays.from_servos(wide)
    step, accel = arrays.whole_tick_bounds(period)
    assert np.all(step >= 1) and np.all(accel >= 1)
    goals = _bang_bang(arrays, step, accel)
    assert np.all(goals <= arrays.high), "the path must fit the range"
    limiter = SafetyLimiter(arrays)
    limiter.reset(goals[0])
    for k in range(1, len(goals)):
        np.testing.assert_array_equal(limiter.step(goals[k], period), goals[k])
    assert limiter.counts_by_kind() == {"nonfinite": 0, "range": 0, "rate": 0, "accel": 0}
    # The bounds are tight: the same path two ticks a frame faster is not passed as asked
    # (held to the velocity limit, or to the braking rule where that binds first).
    faster = _bang_bang(arrays, step + 2, accel)
    limiter.reset(faster[0])
    changed = [not np.array_equal(limiter.step(g, period), g) for g in faster[1:]]
    assert any(changed)
    # A jump far past them is held to the limiter's own whole-tick step, trunc(vmax dt).
    limiter.reset(arrays.low)
    first = limiter.step(arrays.high.astype(float), 10.0)  # a long step: velocity-bound
    np.testing.assert_array_equal(
        first - arrays.low, np.minimum(arrays.frame_step(10.0), arrays.high - arrays.low)
    )
