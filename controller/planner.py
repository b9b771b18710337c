"""Servo goals each servo can follow: a constrained least-squares plan over a window of frames.

The model of one servo (``a = exp(-T / tau)``, frame period ``T``, lag time constant
``tau``, dead time ``delay``): goal ``g_k``, written at frame ``k``, holds for one frame;
the horn follows it through a first-order lag, exactly for a held goal,

    x_{k+1} = a x_k + (1 - a) g_k,

in servo time (real time minus ``delay``). The plan chooses the goals so that the horn
``x`` follows the ideal servo position ``y`` (the map of the ideal trajectory at
``t + delay``) in weighted least squares, subject to exactly the limits the
:class:`~controller.safety.SafetyLimiter` enforces, so that it has nothing to clamp:

- range: ``min <= g_k <= max``;
- velocity: ``|g_k - g_{k-1}| <= S`` with ``S = min(v_max T, 2 a_max T^2)`` (the second
  term is the limiter's braking rule, ``|v| <= sqrt(2 a_max |step|)``);
- acceleration: ``|g_k - 2 g_{k-1} + g_{k-2}| <= a_max T^2``;
- a window may be asked to end at rest (the last two steps 0).

The horn positions are the unknowns (``g_k = (x_{k+1} - a x_k) / (1 - a)`` is then a
two-term difference), so every term is banded: tracking is diagonal, each constraint row
touches at most four consecutive unknowns. The constraints are enforced by an exact
penalty of weight ``PENALTY`` solved by finite Newton: for the constraints violated at the
current point, solve the banded normal equations (one ``solveh_banded`` for all servos,
whose blocks do not couple), step with a backtracking line search, stop when the violated
set repeats, which makes the point the exact minimizer of the penalized problem. The
remaining violation (of order multiplier / penalty) is far below a tick; the goals are then
made whole ticks by :func:`integer_goals`, which keeps every integer step and step change
inside the limiter's bounds exactly.

Weights (:func:`frame_weights`) rise at the centres of the phones whose targets matter
(:mod:`controller.key_targets`), on the servos those targets are read from, so the plan
moves early and late elsewhere to reach them: that is the anticipation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.config import HeadConfig
from controller.plan_qp import SMOOTHING, TrackingQP
from controller.servo_arrays import ServoArrays, lag_time_constant, whole

__all__ = [
    "Plan",
    "PlanLimits",
    "PlanState",
    "frame_weights",
    "holdable",
    "integer_goals",
    "lag_time_constant",
    "predict",
    "ramp",
    "solve",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlanLimits:
    """The plan's view of ``m`` servos at frame period ``period`` (arrays of shape (m,)).

    ``step`` and ``accel`` are the limiter's bounds on a goal step and a step change in
    ticks per frame (``step_int``, ``accel_int``: the whole-tick bounds the integer goals
    keep, :meth:`ServoArrays.whole_tick_bounds`); ``lag`` is ``a = exp(-T / tau)``;
    ``delay`` seconds of dead time. ``arrays`` are the servos' :class:`ServoArrays`, the
    limiter's own for the same head.
    """

    names: tuple[str, ...]
    period: float
    low: Array
    high: Array
    step: Array
    accel: Array
    step_int: NDArray[np.int64]
    accel_int: NDArray[np.int64]
    lag: Array
    delay: Array
    arrays: ServoArrays

    @classmethod
    def from_head(cls, head: HeadConfig, period: float | None = None) -> PlanLimits:
        """Limits of ``head``'s servos; ValueError if a limit allows no motion at this rate."""
        T = head.bus.period if period is None else float(period)
        return cls.from_arrays(ServoArrays.from_servos(head.servos), T)

    @classmethod
    def from_arrays(cls, arrays: ServoArrays, period: float) -> PlanLimits:
        """Limits of the servos of ``arrays`` at frame period ``period`` s."""
        T = float(period)
        step_int, accel_int = arrays.whole_tick_bounds(T)
        for i, s in enumerate(arrays.servos):
            if step_int[i] < 1 or accel_int[i] < 1:
                raise ValueError(
                    f"servo {s.name}: velocity_limit {s.velocity_limit} ticks/s and "
                    f"acceleration_limit {s.acceleration_limit} ticks/s^2 allow no whole-tick "
                    f"motion in a {T * 1e3:.1f} ms frame; raise them or lower update_rate_hz"
                )
        # The real-valued plan keeps a tick of room, so rounding it stays inside.
        step = np.maximum(step_int - 1.0, 0.5 * step_int)
        accel = np.maximum(accel_int - 1.0, 0.5 * accel_int)
        tau = arrays.lag_time_constants(T)
        with np.errstate(divide="ignore"):
            lag = np.where(tau > 0, np.exp(-T / np.where(tau > 0, tau, 1.0)), 0.0)
        return cls(
            names=arrays.names,
            period=T,
            low=arrays.low.astype(np.float64),
            high=arrays.high.astype(np.float64),
            step=step,
            accel=accel,
            step_int=step_int,
            accel_int=accel_int,
            lag=lag,
            delay=arrays.delay.copy(),
            arrays=arrays,
        )

    @property
    def size(self) -> int:
        """Number of servos ``m``."""
        return len(self.names)


@dataclass(frozen=True)
class PlanState:
    """Where a plan starts, per servo (m,): the horn ``position`` when the first planned
    goal takes effect, the last ``goal`` sent before it and that goal's ``step``."""

    position: Array
    goal: Array
    step: Array

    @classmethod
    def at_rest(cls, goals: ArrayLike, step: ArrayLike | None = None) -> PlanState:
        """The horn at the last goals (m,), moving by ``step`` ticks a frame (default 0)."""
        g = np.asarray(goals, dtype=np.float64).copy()
        s = np.zeros_like(g) if step is None else np.asarray(step, dtype=np.float64).copy()
        return cls(g.copy(), g, s)


@dataclass(frozen=True)
class Plan:
    """A solved window of ``n`` frames for ``m`` servos.

    ``goals`` (n, m) whole ticks; ``positions`` (n + 1, m) the model's horn positions,
    row 0 the start state's; ``iterations`` Newton steps; ``converged`` whether the set of
    active constraints settled; ``violation`` the worst bound excess of the real-valued
    goals before rounding, in ticks.
    """

    goals: NDArray[np.int64]
    positions: Array
    iterations: int
    converged: bool
    violation: float


def holdable(state: PlanState, limits: PlanLimits) -> PlanState:
    """``state`` with each step (m,) cut, where need be, to one the plan's bounds can brake
    from without leaving the range: at most ``step + accel`` in size, and toward the nearer
    end of the range no faster than stopping within ``accel`` a frame allows (a tick kept).

    The limiter brakes at its own bounds, the plan a tick inside them (so that its rounded
    goals pass): a ramp the limiter was running at full speed, cut short just before a
    range end (an utterance starting during the ramp to rest), would otherwise leave the
    plan no feasible first step. A start that can brake in time is returned unchanged.
    """
    step = np.asarray(state.step, dtype=np.float64)
    a = limits.accel
    toward_low = step < 0
    room = np.maximum(np.where(toward_low, state.goal - limits.low, limits.high - state.goal), 0.0)
    # Braking by a a frame after a step u covers j u - a j (j + 1) / 2 ticks more, j the
    # frames still moving; the fastest u that stops within ``room``:
    j = np.floor((1.0 + np.sqrt(1.0 + 8.0 * room / a)) / 2.0)
    fastest = (room + a * j * (j + 1.0) / 2.0) / j - 1.0
    cap = np.minimum(np.maximum(fastest, 0.0), limits.step + a - 1.0)
    held = np.clip(step, -cap, cap)
    if np.array_equal(held, step):
        return state
    return PlanState(state.position.copy(), np.asarray(state.goal, dtype=np.float64), held)


def solve(
    ideal: ArrayLike,
    weights: ArrayLike,
    state: PlanState,
    limits: PlanLimits,
    *,
    end_at_rest: bool = True,
    smoothing: float = SMOOTHING,
) -> Plan:
    """Plan goals for ``n`` frames: ``ideal`` (n, m) horn targets in ticks for the horn
    positions x_1..x_n (frame k's goal is judged where it has acted, one frame on), with
    ``weights`` (n, m) > 0, from ``state``, within ``limits``.

    Returns whole-tick goals the limiter passes unchanged when played one frame apart.
    """
    y = np.asarray(ideal, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    m = limits.size
    if y.ndim != 2 or y.shape[1] != m or w.shape != y.shape:
        raise ValueError(f"ideal and weights must be (n, {m}), got {y.shape} and {w.shape}")
    if y.shape[0] == 0:
        return Plan(np.zeros((0, m), np.int64), state.position[None, :].copy(), 0, True, 0.0)
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(w)) and np.all(w > 0)):
        raise ValueError("ideal must be finite and weights finite and positive")
    y = np.clip(y, limits.low, limits.high)
    # The problem starts from a step its bounds can brake from; the whole-tick goals below
    # follow the true state again (within the limiter's own, slightly wider, bounds).
    held = holdable(state, limits)
    # A start near the feasible set saves the interior-point method most of its iterations.
    start = predict(_follow_all(_lag_compensated(y, held, limits), held, limits), held, limits)
    problem = TrackingQP(
        y.T,
        w.T,
        lag=limits.lag,
        bounds=(limits.low, limits.high, limits.step, limits.accel),
        state=(held.position, held.goal, held.step),
        end_at_rest=end_at_rest,
        smoothing=smoothing,
    )
    result = problem.solve(start[1:].T)
    real = result.goals.T
    if end_at_rest and real.shape[0] >= 3:
        # The penalty leaves the last steps a fraction of a tick: make them exactly none
        # (the step before is within the step-change bound of ~0, so this stays feasible).
        real = real.copy()
        real[-2:] = real[-3]
    goals = integer_goals(real, state, limits)
    return Plan(
        goals,
        predict(goals, state, limits),
        result.iterations,
        result.converged,
        result.violation,
    )


def _follow(
    want: list[float], last: float, step: float, vmax: float, amax: float, low: float, high: float
) -> list[float]:
    """Goals as close to ``want`` as the bounds allow, frame by frame, from ``last`` moving by
    ``step``: each step within ``amax`` of the last and within ``vmax``, each goal in
    [low, high] (the limiter's rule, without its look-ahead)."""
    out = []
    for target in want:
        s = target - last
        if s < step - amax:
            s = step - amax
        elif s > step + amax:
            s = step + amax
        if s < -vmax:
            s = -vmax
        elif s > vmax:
            s = vmax
        nxt = last + s
        if nxt < low:
            nxt = low
        elif nxt > high:
            nxt = high
        step, last = nxt - last, nxt
        out.append(nxt)
    return out


def _lag_compensated(y: Array, state: PlanState, limits: PlanLimits) -> Array:
    """Goals (n, m) that would put the horn exactly on ``y`` (n, m): the model inverted."""
    a = limits.lag
    prev = np.concatenate([state.position[None, :], y[:-1]])
    return (y - a * prev) / (1.0 - a)


def _follow_all(want: Array, state: PlanState, limits: PlanLimits) -> Array:
    """Real goals (n, m) following ``want`` (n, m) as closely as the bounds allow."""
    return np.array(
        [
            _follow(
                want[:, i].tolist(),
                float(state.goal[i]),
                float(state.step[i]),
                float(limits.step[i]),
                float(limits.accel[i]),
                float(limits.low[i]),
                float(limits.high[i]),
            )
            for i in range(limits.size)
        ]
    ).T


def integer_goals(goals: ArrayLike, state: PlanState, limits: PlanLimits) -> NDArray[np.int64]:
    """Whole-tick goals (n, m) closest to real ``goals`` (n, m), frame by frame, inside the
    limiter's bounds: each integer step within ``step_int``, each step change within
    ``accel_int``, every goal in [min, max]. A rounding error is carried into the next
    frame, never accumulated (the real goals are inside slightly tighter bounds, so the
    integer ones follow them within a tick)."""
    arrays = limits.arrays
    # The one rounding rule (ServoArrays.ticks) with the range left to the follow, which
    # clips every goal into it: clipping the targets first would change no goal.
    g = np.rint(np.asarray(goals, dtype=np.float64))
    n, m = g.shape
    start, moving = whole(state.goal), whole(state.step)
    out = np.empty((n, m), dtype=np.int64)
    for i in range(m):
        out[:, i] = _follow(
            g[:, i].tolist(),
            float(start[i]),
            float(moving[i]),
            float(limits.step_int[i]),
            float(limits.accel_int[i]),
            float(arrays.low[i]),
            float(arrays.high[i]),
        )
    return out


def _stopping(speed: int, accel: int) -> int:
    """Ticks still covered after a step of ``speed`` ticks while braking ``accel`` a frame."""
    q = speed // accel
    return q * speed - accel * q * (q + 1) // 2


def _ramp_1d(
    start: int, step: int, target: int, vmax: int, amax: int, low: int, high: int
) -> list[int]:
    """Whole-tick goals from ``start`` (moving ``step`` a frame) to rest at ``target``, as
    fast as |step| <= vmax and |step change| <= amax allow, every goal in [low, high].

    Each frame takes the largest step toward the target from which it can still brake to a
    stop exactly there. Where none exists (moving away from the target, or toward it too
    fast to stop in time) it brakes as hard as allowed: the step that slows the current
    motion most. From a state that can stop, it always can again, one tick closer at least,
    so the path reaches the target; before that it moves away from it at most the braking
    distance of ``step`` (:func:`_stopping`). A goal past a range end is held at that end
    (only a start moving into the end too fast to stop inside needs it).
    """
    if not low <= target <= high:
        raise ValueError(f"ramp target {target} is outside the range {low}..{high}")
    out: list[int] = []
    pos, s = min(max(start, low), high), step
    # Far beyond any path: braking takes |step| / amax frames, then at least a tick a frame
    # over at most the range plus the overshoot. Reaching it would be a bug: raise, never
    # hand back a path that does not end at the target.
    guard = 4 * (abs(step) // max(amax, 1) + 2) + 2 * (high - low + 2 * abs(step) + 2)
    for _ in range(guard):
        rem = target - pos
        if rem == 0 and s == 0:
            return out
        toward = 1 if rem > 0 else -1 if rem < 0 else (-1 if s > 0 else 1)
        lo, hi = max(s - amax, -vmax), min(s + amax, vmax)
        if lo > hi:  # moving faster than vmax + amax: the velocity limit binds first
            lo = hi = vmax if s > 0 else -vmax
        order = range(hi, lo - 1, -1) if toward > 0 else range(lo, hi + 1)
        chosen = lo if s > 0 else hi  # nothing stops in time: brake as hard as allowed
        for c in order:
            if toward * c >= 0 and toward * (rem - c) >= _stopping(abs(c), amax):
                chosen = c
                break
        nxt = min(max(pos + chosen, low), high)
        pos, s = nxt, nxt - pos
        out.append(pos)
    raise RuntimeError(
        f"ramp from {start} (step {step}) to {target} did not converge within {guard} frames"
    )


def ramp(
    limits: PlanLimits, goal: ArrayLike, step: ArrayLike, target: ArrayLike
) -> NDArray[np.int64]:
    """Whole-tick goals (n, m) from the last ``goal`` (m,) moving ``step`` (m,) ticks a frame
    to rest at ``target`` (m,) (clipped into each range), time optimal within the
    limiter's bounds, so that it passes them unchanged; every servo holds once there."""
    arrays = limits.arrays
    low, high = arrays.low, arrays.high
    aim = arrays.ticks(target)
    start = whole(goal)
    moving = whole(step)
    paths = [
        _ramp_1d(
            int(start[i]),
            int(moving[i]),
            int(aim[i]),
            int(limits.step_int[i]),
            int(limits.accel_int[i]),
            int(low[i]),
            int(high[i]),
        )
        for i in range(limits.size)
    ]
    n = max((len(p) for p in paths), default=0)
    out = np.empty((n, limits.size), dtype=np.int64)
    for i, p in enumerate(paths):
        out[: len(p), i] = p
        out[len(p) :, i] = p[-1] if p else start[i]
    return np.clip(out, low, high)


def predict(goals: ArrayLike, state: PlanState, limits: PlanLimits) -> Array:
    """The model's horn positions (n + 1, m) under ``goals`` (n, m), row 0 the start."""
    g = np.asarray(goals, dtype=np.float64)
    out = np.empty((g.shape[0] + 1, g.shape[1]))
    out[0] = state.position
    for i, a in enumerate(limits.lag.tolist()):
        x, b = float(state.position[i]), 1.0 - a
        column = out[1:, i]
        for k, goal in enumerate(g[:, i].tolist()):
            x = a * x + b * goal  # x_{k+1} = a x_k + (1 - a) g_k
            column[k] = x
    return out


def frame_weights(
    times: ArrayLike,
    centres: Sequence[tuple[float, NDArray[np.bool_]]],
    n_servos: int,
    key_weight: float,
    width: float,
) -> Array:
    """Weights (n, m): 1 everywhere, up to ``1 + key_weight`` near each key phone centre.

    ``times`` (n,) are the real times the planned horn positions stand for; ``centres``
    pairs a phone's centre time with the servos (m,) bool its target is read from. The
    bump is triangular, ``width`` seconds each side.
    """
    t = np.asarray(times, dtype=np.float64)
    w = np.ones((t.size, n_servos))
    for centre, servos in centres:
        bump = np.clip(1.0 - np.abs(t - centre) / width, 0.0, None)
        if bump.any():
            w[:, servos] = np.maximum(w[:, servos], 1.0 + key_weight * bump[:, None])
    return w
