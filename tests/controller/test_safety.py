"""Safety as a property: whatever the trajectory holds, every goal sent is in range and no
frame-to-frame step exceeds the servo's velocity limit.

The property is checked twice: on the limiter alone, and through the whole path a frame
takes (timeline → per-servo lead → map → limiter → bus) with ``RecordingBus``, a fake at
the serial boundary that records every goal written (see ``fakes.py``).
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from controller.config import load_head
from controller.mapping import ServoMap
from controller.player import Player
from controller.safety import SafetyLimiter
from synthesis.timeline import Timeline
from synthesis.types import Trajectory
from tests.harness.fakes import FakeClock, RecordingBus

HEAD = load_head()
LOW = np.array([s.min for s in HEAD.servos])
HIGH = np.array([s.max for s in HEAD.servos])
VMAX = np.array([s.velocity_limit for s in HEAD.servos])

wild = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, 4095.0, -5.0]),
    st.floats(-5000, 10000),
)


@settings(max_examples=300, deadline=None)
@given(
    arrays(np.float64, st.tuples(st.integers(1, 40), st.just(6)), elements=wild),
    st.lists(st.sampled_from([0.005, 0.02, 0.04, 0.1]), min_size=40, max_size=40),
    arrays(np.float64, 6, elements=wild),
)
def test_limiter_keeps_range_and_rate(
    targets: np.ndarray, dts: list[float], start: np.ndarray
) -> None:
    lim = SafetyLimiter(HEAD.servos)
    lim.reset(start)
    prev = lim.last
    assert np.all((prev >= LOW) & (prev <= HIGH))
    for row, dt in zip(targets, dts, strict=False):
        goal = lim.step(row, dt)
        assert goal.dtype.kind == "i"
        assert np.all((goal >= LOW) & (goal <= HIGH)), (row, goal)
        assert np.all(np.abs(goal - prev) <= VMAX * dt + 1e-9), (prev, goal, dt)
        prev = goal


def test_clamps_are_counted_by_kind() -> None:
    lim = SafetyLimiter(HEAD.servos)
    lim.reset()
    lim.step(np.array([math.nan, 99999.0, 2048, 2048, 2048, 2048]), 0.02)
    counts = lim.counts_by_servo()
    assert counts["jaw"]["nonfinite"] == 1
    assert counts["lower_lip"]["range"] == 1
    # 99999 clamps to max 2450, 402 ticks away: far beyond 3000 t/s * 0.02 s = 60
    assert counts["lower_lip"]["rate"] + counts["lower_lip"]["accel"] == 1
    assert lim.counts_by_kind()["nonfinite"] == 1


def test_reaches_a_reachable_target_and_holds() -> None:
    lim = SafetyLimiter(HEAD.servos)
    lim.reset()
    target = np.array([2300, 2000, 2000, 2100, 2000, 2100], dtype=float)
    for _ in range(200):
        goal = lim.step(target, 0.02)
    np.testing.assert_array_equal(goal, target)


trajectory_values = arrays(
    np.float64,
    st.tuples(st.integers(2, 30), st.just(4)),
    elements=st.one_of(st.floats(-3, 3), st.sampled_from([1e6, -1e6, 40.0, -40.0])),
)


@settings(max_examples=60, deadline=None)
@given(trajectory_values, st.floats(0.01, 0.2), st.sets(st.integers(1, 40), max_size=5))
def test_every_goal_sent_through_the_player_is_safe(
    values: np.ndarray, step: float, slow: set[int]
) -> None:
    # Trajectory itself must be finite (its type refuses NaN); huge values and steps stand
    # in for garbage here, NaN/inf are covered on the limiter above.
    times = np.arange(values.shape[0]) * step
    timeline = Timeline()
    timeline.append(Trajectory(times, values))
    timeline.close()
    clock = FakeClock()
    bus = RecordingBus(HEAD.names, clock, work=0.002)
    bus.slow_frames = slow  # these frames overrun, so the next slots get skipped
    lim = SafetyLimiter(HEAD.servos)
    lim.reset()
    player = Player(HEAD, bus, ServoMap(HEAD.servos), lim, clock=clock, sleep=clock.sleep)
    rec = player.play(timeline, clock())
    assert bus.sent, "no frame sent"
    prev = np.array([s.neutral for s in HEAD.servos])
    prev_t = -HEAD.bus.period
    for frame, t in zip(bus.sent, rec.times, strict=True):
        goal = np.array([frame[n] for n in HEAD.names])
        assert np.all((goal >= LOW) & (goal <= HIGH))
        dt = t - prev_t
        assert np.all(np.abs(goal - prev) <= VMAX * dt + 1e-6)
        prev, prev_t = goal, t


def test_a_skipped_frame_costs_a_path_at_the_acceleration_limit_nothing() -> None:
    """The player skips a late frame by sending the next one with twice the dt. A jaw path
    whose step changes by 36 ticks a frame (90 % of 100000 t/s^2 * 0.02 s^2 = 40 ticks) is
    followed exactly, with no clamp, when one frame is skipped. Hand-computed: after the
    double step (mean step (14 - 22) / 2 = -4) the next step -58 changes by 54 ticks over
    1.5 frames between the steps' middles, inside 1.5 * 40 = 60; a limiter that took the
    54 ticks over one frame (40) would clamp it."""
    jaw = HEAD.names.index("jaw")
    assert HEAD.servos[jaw].acceleration_limit == 100000.0  # the figures above assume it
    steps = [0, 30, 50, 14, -22, -58, -30, 0]
    path = 2200 + np.cumsum(steps)
    lim = SafetyLimiter(HEAD.servos)
    start = np.array([s.neutral for s in HEAD.servos], dtype=float)
    start[jaw] = 2200
    lim.reset(start)
    skipped = 3  # the frame that ends the step of 14 ticks
    dt = 0.02
    for k, x in enumerate(path):
        if k == skipped:
            continue
        row = start.copy()
        row[jaw] = x
        goal = lim.step(row, 2 * dt if k == skipped + 1 else dt)
        assert goal[jaw] == x, (k, goal[jaw], x)
    assert lim.counts_by_kind() == {"nonfinite": 0, "range": 0, "rate": 0, "accel": 0}


def test_the_acceleration_limit_still_holds_across_a_long_step() -> None:
    """The other side of the same rule: across uneven steps the velocity change never exceeds
    amax * (dt_before + dt) / 2 (the time between the steps' middles), whatever is asked
    inside the range (at a range end the goal may brake harder, see the module)."""
    lim = SafetyLimiter(HEAD.servos)
    lim.reset()
    amax = np.array([s.acceleration_limit for s in HEAD.servos])
    rng = np.random.default_rng(3)
    prev_v = np.zeros(len(HEAD.servos))
    prev_dt: float | None = None
    prev = lim.last
    for _ in range(200):
        dt = float(rng.choice([0.02, 0.04, 0.06]))
        goal = lim.step(rng.uniform(LOW, HIGH), dt)
        v = (goal - prev) / dt
        span = dt if prev_dt is None else 0.5 * (prev_dt + dt)
        # one tick of truncation per step is the only slack (a step rounds toward zero)
        slack = 1.0 / dt + (0.0 if prev_dt is None else 1.0 / prev_dt)
        free = (goal > LOW) & (goal < HIGH)  # a goal stopped at a range end may brake harder
        assert np.all((np.abs(v - prev_v) <= amax * span + slack + 1e-9)[free])
        prev_v, prev_dt, prev = v, dt, goal


@settings(max_examples=100, deadline=None)
@given(
    st.integers(0, len(HEAD.servos) - 1),
    st.one_of(st.floats(-1e6, 1e6), st.just(math.nan)),
    arrays(np.float64, st.tuples(st.integers(1, 20), st.just(6)), elements=wild),
)
def test_a_restarted_servo_resumes_from_its_position_within_the_limits(
    index: int, position: float, targets: np.ndarray
) -> None:
    # A servo that rejoined (controller/recovery.py) starts again where it is measured; the
    # others keep their state, and every goal after it still obeys range and rate.
    lim = SafetyLimiter(HEAD.servos)
    lim.step(np.full(6, 4095.0), 0.02)
    before = lim.last
    lim.restart(index, position)
    start = lim.last
    expected = HEAD.servos[index].neutral if math.isnan(position) else round(position)
    assert start[index] == min(max(expected, LOW[index]), HIGH[index])
    others = np.arange(6) != index
    assert np.array_equal(start[others], before[others])
    assert lim.velocity[index] == 0.0
    prev = start
    for row in targets:
        goal = lim.step(row, 0.02)
        assert np.all((goal >= LOW) & (goal <= HIGH))
        assert np.all(np.abs(goal - prev) <= VMAX * 0.02 + 1e-9)
        prev = goal
