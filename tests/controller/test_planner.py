"""The planner's numerics: feasible goals the limiter passes, optimality, anticipation, ramps."""

from __future__ import annotations

import copy
import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import LinearConstraint, minimize

from controller.config import ConfigError, HeadConfig, ServoConfig, load_head
from controller.lag import LagFit
from controller.planner import (
    PlanLimits,
    PlanState,
    frame_weights,
    holdable,
    integer_goals,
    lag_time_constant,
    predict,
    ramp,
    solve,
)
from controller.safety import SafetyLimiter

HEAD = load_head()
T = HEAD.bus.period


def one_servo(**changes: object) -> HeadConfig:
    """The default head's jaw alone, with ``changes``."""
    servo = replace(HEAD.servo("jaw"), **changes)  # type: ignore[arg-type]
    return replace(HEAD, servos=(servo,))


def passes_limiter(goals: np.ndarray, head: HeadConfig, start: np.ndarray) -> bool:
    """Whether a fresh limiter at rest at ``start`` returns ``goals`` unchanged, unclamped."""
    lim = SafetyLimiter(head.servos)
    lim.reset(start)
    sent = np.array([lim.step(g, head.bus.period) for g in goals.astype(float)])
    sent = sent.reshape(goals.shape)
    return bool(np.array_equal(sent, goals) and sum(lim.counts_by_kind().values()) == 0)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 120),
    amplitude=st.floats(0.0, 1.5),
    speed=st.floats(0.2, 12.0),
)
def test_any_ideal_gives_goals_the_limiter_passes_unchanged(
    seed: int, n: int, amplitude: float, speed: float
) -> None:
    # Random ideals, some far beyond what the servos can follow (and beyond their ranges):
    # whatever the plan does, the limiter must have nothing to clamp.
    rng = np.random.default_rng(seed)
    lim = PlanLimits.from_head(HEAD)
    t = np.arange(1, n + 1) * T
    phase = rng.uniform(0, 2 * np.pi, HEAD.servos.__len__())
    centre = (lim.low + lim.high) / 2
    span = (lim.high - lim.low) / 2
    ideal = centre + amplitude * span * np.sin(2 * np.pi * speed * t[:, None] + phase)
    ideal += rng.normal(0, 20, ideal.shape)
    start = np.clip(centre + rng.normal(0, 50, centre.shape), lim.low, lim.high).round()
    plan = solve(ideal, np.ones_like(ideal), PlanState.at_rest(start), lim)
    assert plan.converged
    assert plan.goals.shape == ideal.shape
    assert passes_limiter(plan.goals, HEAD, start)
    # and it ends at rest: the last two steps are zero
    if n >= 3:
        assert np.all(plan.goals[-1] == plan.goals[-2])


def test_a_followable_ideal_is_followed_exactly() -> None:
    # A slow sine well inside every limit, starting where the servo rests: the best plan
    # puts the horn on it (error 0 up to whole-tick rounding), with the goals of the
    # inverted lag model, g_k = (y_{k+1} - a y_k) / (1 - a).
    lim = PlanLimits.from_head(HEAD)
    n = 100
    t = np.arange(n + 1) * T
    y = 2100.0 + 60.0 * (1 - np.cos(2 * np.pi * 1.0 * t))  # inside every range; at rest
    ideal = np.repeat(y[1:, None], len(HEAD.servos), axis=1)
    plan = solve(
        ideal, np.ones_like(ideal), PlanState.at_rest(np.full(6, 2100.0)), lim, end_at_rest=False
    )
    assert plan.converged
    assert np.max(np.abs(plan.positions[1:] - ideal)) < 1.5
    a = lim.lag[0]
    inverse = (y[1:] - a * y[:-1]) / (1 - a)
    assert np.max(np.abs(plan.goals[:, 0] - inverse)) <= 1.0


def test_the_optimum_matches_an_independent_solver() -> None:
    # The same problem written in the goals (not the horn positions), x = F g + f, and
    # solved by scipy's trust-constr: both must find the same minimum of sum (x - y)^2.
    head = one_servo()
    lim = PlanLimits.from_head(head)
    y = 2048.0 + np.array([0, 40, 160, 260, 300, 300, 150, 60, 60, 200, 280, 120, 40, 0.0])
    n = y.size
    state = PlanState.at_rest([2048.0])
    plan = solve(y[:, None], np.ones((n, 1)), state, lim, end_at_rest=False, smoothing=0.0)
    a = float(lim.lag[0])
    # x_{k+1} = a x_k + (1 - a) g_k from x_0 = 2048: x = F g + a^(k+1) 2048
    F = np.array([[(1 - a) * a ** (k - j) if j <= k else 0.0 for j in range(n)] for k in range(n)])
    f = 2048.0 * a ** (np.arange(n) + 1)
    D1 = np.eye(n) - np.eye(n, k=-1)  # steps, g_{-1} = 2048 (constant folded into bounds)
    D2 = D1 @ D1
    c1 = np.zeros(n)
    c1[0] = -2048.0
    c2 = D1 @ c1
    c2[0] -= 0.0  # the step before g_0 is 0
    cons = [
        LinearConstraint(D1, -lim.step[0] - c1, lim.step[0] - c1),
        LinearConstraint(D2, -lim.accel[0] - c2, lim.accel[0] - c2),
        LinearConstraint(np.eye(n), lim.low[0], lim.high[0]),
    ]
    ref = minimize(
        lambda g: float(np.sum((F @ g + f - y) ** 2)),
        np.full(n, 2048.0),
        jac=lambda g: 2 * F.T @ (F @ g + f - y),
        hess=lambda g: 2 * F.T @ F,
        constraints=cons,
        method="trust-constr",
        options={"maxiter": 5000, "gtol": 1e-10, "xtol": 1e-12},
    )
    real_cost = float(ref.fun)
    ours = float(np.sum((predict(plan.goals, state, lim)[1:, 0] - y) ** 2))
    assert real_cost > 1000  # the ideal is out of reach: the bounds matter here
    # Our goals are whole ticks inside bounds a tick tighter: a little above the optimum.
    assert real_cost * 0.999 <= ours <= real_cost * 1.05


def test_key_weights_make_the_plan_reach_a_target_early() -> None:
    # The ideal jumps 300 ticks at frame 50 and holds: more than the servo can do in a
    # frame. With a key target two frames into the plateau (a phone's centre), the plan
    # starts moving before the jump (anticipation) and is much closer there than without.
    head = one_servo()
    lim = PlanLimits.from_head(head)
    n = 100
    ideal = np.full((n, 1), 2100.0)
    ideal[50:] = 2400.0
    state = PlanState.at_rest([2100.0])
    t = (np.arange(n) + 1) * T
    plain = solve(ideal, np.ones_like(ideal), state, lim)
    w = frame_weights(t, [(t[52], np.array([True]))], 1, 200.0, 1.5 * T)
    keyed = solve(ideal, w, state, lim)
    first_move = int(np.argmax(keyed.goals[:, 0] != 2100))
    assert first_move < int(np.argmax(plain.goals[:, 0] != 2100))  # earlier than unweighted
    assert first_move < 48  # and at least two frames before the jump
    err_plain = abs(plain.positions[53, 0] - 2400.0)
    err_keyed = abs(keyed.positions[53, 0] - 2400.0)
    assert err_keyed < 0.5 * err_plain
    assert err_keyed < 30.0


def can_stop(goal: int, step: float, servo: ServoConfig) -> bool:
    """Whether braking at the limiter's acceleration from ``step`` ticks a frame stops
    before the range end it moves toward (frame by frame, as the limiter would)."""
    brake = servo.acceleration_limit * T * T
    room = goal - servo.min if step < 0 else servo.max - goal
    speed, covered = abs(step) - brake, 0.0
    while speed > 0:
        covered, speed = covered + speed, speed - brake
    return covered <= room


@pytest.mark.parametrize("target", ["rest", "open"])
def test_a_plan_starts_anywhere_on_the_limiters_ramp_to_rest(target: str) -> None:
    # The live service starts an utterance's plan from the limiter's goals and velocity,
    # also mid-ramp: at full speed a frame short of the range end (jaw 2068 moving -60 a
    # frame toward its min 2048), which the plan's bounds, a tick inside the limiter's,
    # could not brake from (the solver diverged, NaN). From every state of a real ramp the
    # plan must now solve, and the limiter continuing from that state pass it unclamped.
    lim = SafetyLimiter(HEAD.servos)
    lim.reset([s.max for s in HEAD.servos])
    rest = np.array([s.neutral for s in HEAD.servos], dtype=np.float64)
    aim = rest if target == "rest" else np.array([s.max for s in HEAD.servos], dtype=float)
    limits = PlanLimits.from_head(HEAD)
    states = clean = 0
    while not np.array_equal(lim.last, rest) or np.any(lim.velocity):
        lim.step(rest, T)
        state = PlanState.at_rest(lim.last, lim.velocity * T)
        plan = solve(np.repeat(aim[None], 40, axis=0), np.ones((40, 6)), state, limits)
        assert np.all(np.isfinite(plan.positions))
        assert np.all((plan.goals >= limits.low) & (plan.goals <= limits.high))
        after = copy.deepcopy(lim)
        sent = np.array([after.step(g.astype(float), T) for g in plan.goals])
        assert np.array_equal(sent, plan.goals)
        clamps = after.counts - lim.counts
        # Only a state the limiter's own ramp left still moving into the range end, so
        # that even braking at its full rate cannot stop inside, costs one accel clamp.
        forced = [
            not can_stop(g, v * T, s)
            for g, v, s in zip(lim.last, lim.velocity, HEAD.servos, strict=True)
        ]
        assert np.all(clamps[~np.array(forced)] == 0), (lim.last, lim.velocity, clamps)
        assert np.all(clamps[:, :3] == 0) and np.all(clamps[:, 3] <= 1)
        clean += int(not any(forced))
        states += 1
    assert states > 5 and clean >= states - 2
    # the state of the failure: its step is cut to the fastest one that stops in the range
    # (20 ticks left, braking 38 a frame: 20 + 38 = 58, less the tick kept), the rest kept
    stuck = PlanState.at_rest([2068, 2048, 2100, 2048, 2048, 2048], [-60, 0, 30, 0, 0, 0])
    held = holdable(stuck, limits)
    assert limits.accel[0] == 38.0
    assert held.step.tolist() == [-57.0, 0, 30, 0, 0, 0]
    assert holdable(PlanState.at_rest(rest, np.zeros(6)), limits).step.tolist() == [0] * 6


def test_integer_goals_keep_the_whole_tick_bounds_and_follow() -> None:
    # Real goals inside the real-valued bounds (a tick tighter than the whole-tick ones):
    # the whole-tick goals keep the limiter's bounds exactly and stay within a tick.
    # A cosine per servo, from rest, as fast as those bounds allow: |step| <= amp w T,
    # |change| <= amp (w T)^2, both at the real bounds.
    lim = PlanLimits.from_head(HEAD)
    centre = np.round((lim.low + lim.high) / 2)
    amp = 0.4 * (lim.high - lim.low) / 2
    omega = 0.999 * np.minimum(lim.step / (amp * T), np.sqrt(lim.accel / amp) / T)
    t = np.arange(1, 301) * T
    real = centre - amp * np.cos(omega * t[:, None])  # from rest at centre - amp
    start = centre - amp
    goals = integer_goals(real, PlanState.at_rest(start), lim)
    assert np.max(np.abs(goals - real)) <= 1.0
    int_steps = np.diff(np.concatenate([start[None], start[None], goals]), axis=0)
    assert np.all(np.abs(int_steps) <= lim.step_int)
    assert np.all(np.abs(np.diff(int_steps, axis=0)) <= lim.accel_int)
    assert passes_limiter(goals, HEAD, start)


@pytest.mark.parametrize("distance", [0, 1, 39, 40, 200, -350, 500])
def test_a_ramp_is_time_optimal_and_passes_the_limiter(distance: int) -> None:
    head = one_servo(min=1500, max=2600, neutral=2048)
    lim = PlanLimits.from_head(head)
    path = ramp(lim, [2048.0], [0.0], [2048.0 + distance])
    assert path.shape[0] == 0 or path[-1, 0] == 2048 + distance
    assert passes_limiter(path, head, np.array([2048.0]))
    # Closed form for the fastest stop-to-stop move with |step| <= S, |step change| <= A:
    # a symmetric speed profile A, 2A, ..., then cruise at S. It covers D ticks in at
    # least the frames of the triangle/trapezoid that fits D (plus the final 0 step).
    S, A, D = int(lim.step_int[0]), int(lim.accel_int[0]), abs(distance)
    frames, covered, speed = 0, 0, 0
    while covered < D:  # greedy bound: can't beat accelerating fully then braking fully
        speed = min(speed + A, S)
        covered += speed
        frames += 1
    lower = max(math.ceil(2 * math.sqrt(D / A)) - 1, math.ceil(D / S)) if D else 0
    assert path.shape[0] >= lower
    assert path.shape[0] <= 2 * frames + 2


def test_limits_that_allow_no_motion_are_refused() -> None:
    head = one_servo(acceleration_limit=100.0)  # 0.04 ticks a frame of speed change
    with pytest.raises(ValueError, match="jaw.*acceleration_limit"):
        PlanLimits.from_head(head)


def test_time_constant_falls_back_to_the_lead_time() -> None:
    # Without a measured time constant, the lead time is read as the lag of the model:
    # lead = T / (1 - exp(-T / tau)), the inverse of LagFit.lead_time with no delay.
    servo = replace(HEAD.servo("jaw"), time_constant=None, delay=0.0, lead_time=0.045)
    tau = lag_time_constant(servo, T)
    assert LagFit(0.0, tau, 0.0, 0).lead_time(T) == pytest.approx(0.045, rel=1e-9)
    assert lag_time_constant(replace(servo, lead_time=0.01), T) == 0.0  # under a frame: none
    assert lag_time_constant(replace(servo, time_constant=0.033), T) == 0.033


@pytest.mark.parametrize("key,value", [("time_constant", -0.01), ("delay", 0.9), ("delay", "x")])
def test_bad_lag_fields_in_a_head_are_refused(key: str, value: object) -> None:
    fields = {f: getattr(HEAD.servo("jaw"), f) for f in ServoConfig.__dataclass_fields__}
    fields[key] = value
    with pytest.raises(ConfigError, match=key):
        ServoConfig(**fields)
