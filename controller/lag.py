"""Lag calibration: each servo's dead time and time constant, measured with small steps.

The model (the planner's, :mod:`controller.planner`): a goal written at time ``w`` takes
effect at ``w + delay``; the horn follows the goal through a first-order lag of time
constant ``tau``. So after goal changes ``dg_j`` written at ``w_j``,

    x(t) = b + sum_j dg_j * (1 - exp(-(t - w_j - delay) / tau))   for t > w_j + delay,

with ``b`` the position the horn rested at. :func:`measure_lag` moves one servo by single
steps (each as large as one frame's acceleration allows, so the limiter passes it
unchanged), up and down around a centre inside its range, holding each; it timestamps every
write and reads Present Position as fast as the bus answers in between. :func:`fit_lag`
fits ``delay``, ``tau`` and ``b`` to those samples by least squares (the model is simulated
with the exact write times, so irregular timing does no harm).

Times are stamped on the controller's clock just before each write and each read, as the
player stamps its frames, so ``delay`` is the dead time the player sees (bus transfer
included). The lead time that cancels the lag of a goal ramp sampled at frame period
``T`` is ``delay + T / (1 - exp(-T / tau))`` (:meth:`LagFit.lead_time`): for a ramp the
first-order recursion ``x_{k+1} = a x_k + (1 - a) g_k`` settles at ``g_k - x_k = step /
(1 - a)``, that many frames behind.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from controller import control_table as ct
from controller.bus import Bus, ServoError
from controller.calibration_data import Calibration, ServoCalibration
from controller.config import HeadConfig, ServoConfig
from controller.planner import PlanLimits, ramp
from controller.safety import SafetyLimiter

MAX_DELAY_S = 0.1
MAX_TIME_CONSTANT_S = 0.5
MAX_MISSED = 50  # readings a measurement may lose on the bus before it gives up


@dataclass(frozen=True)
class LagFit:
    """A servo's measured lag: ``delay`` and ``time_constant`` (s), the fit's ``rms``
    residual (ticks) over ``samples`` readings."""

    delay: float
    time_constant: float
    rms: float
    samples: int

    def lead_time(self, period: float) -> float:
        """Seconds ahead a servo must be commanded to cancel its lag on a ramp at frame
        ``period`` (see the module docstring)."""
        if self.time_constant <= 0:
            return self.delay + period
        return self.delay + period / (1.0 - math.exp(-period / self.time_constant))


def step_response(
    t: NDArray[np.float64],
    write_times: NDArray[np.float64],
    jumps: NDArray[np.float64],
    delay: float,
    tau: float,
    base: float,
) -> NDArray[np.float64]:
    """The model's positions at times ``t`` (n,) after goal ``jumps`` (J,) written at
    ``write_times`` (J,)."""
    since = t[:, None] - write_times[None, :] - delay  # (n, J)
    rise = np.where(since > 0, -np.expm1(-np.maximum(since, 0.0) / max(tau, 1e-6)), 0.0)
    return base + rise @ jumps


def fit_lag(
    write_times: ArrayLike,
    goals: ArrayLike,
    previous_goal: float,
    sample_times: ArrayLike,
    positions: ArrayLike,
) -> LagFit:
    """Fit delay, time constant and rest position to ``positions`` (n,) read at
    ``sample_times`` (n,), after ``goals`` (J,) were written at ``write_times`` (J,), the
    goal before them being ``previous_goal``. Raises ValueError if there is no motion to
    fit."""
    w = np.asarray(write_times, dtype=np.float64)
    g = np.asarray(goals, dtype=np.float64)
    t = np.asarray(sample_times, dtype=np.float64)
    x = np.asarray(positions, dtype=np.float64)
    ok = np.isfinite(x)
    t, x = t[ok], x[ok]
    jumps = np.diff(np.concatenate([[previous_goal], g]))
    moved = jumps != 0
    w, jumps = w[moved], jumps[moved]
    if jumps.size == 0 or t.size < 10 or np.ptp(x) < 2.0:
        raise ValueError(
            f"no motion to fit a lag to ({jumps.size} goal changes, {t.size} readings, "
            f"{np.ptp(x) if x.size else 0:.1f} ticks of travel); is the servo's torque on?"
        )
    base0 = float(x[t < w[0]].mean()) if np.any(t < w[0]) else float(previous_goal)

    def residual(p: NDArray[np.float64]) -> NDArray[np.float64]:
        return step_response(t, w, jumps, p[0], p[1], p[2]) - x

    # A coarse grid of (delay, tau) first: the least squares is not convex in them.
    best, best_cost = (0.0, 0.02), np.inf
    for d in np.linspace(0.0, 0.03, 7):
        for tau in (0.005, 0.01, 0.02, 0.04, 0.08, 0.16):
            cost = float(np.sum(residual(np.array([d, tau, base0])) ** 2))
            if cost < best_cost:
                best, best_cost = (float(d), tau), cost
    fit = least_squares(
        residual,
        np.array([best[0], best[1], base0]),
        bounds=([0.0, 1e-4, -np.inf], [MAX_DELAY_S, MAX_TIME_CONSTANT_S, np.inf]),
        x_scale=np.array([0.005, 0.01, 1.0]),
    )
    delay, tau, _ = (float(v) for v in fit.x)
    rms = float(np.sqrt(np.mean(fit.fun**2)))
    return LagFit(delay, tau, rms, int(t.size))


def measure_lag(
    bus: Bus,
    head: HeadConfig,
    name: str,
    *,
    steps: int = 8,
    hold: float = 0.25,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> LagFit:
    """Step servo ``name`` ``steps`` times (up, back, down, back, ...; ``hold`` s each) and
    fit its lag. Goals go out every frame through a :class:`SafetyLimiter` of its own, and
    each step is as large as one frame's acceleration allows from rest, so it passes
    unchanged. Between frames Present Position is read as fast as the bus answers. Torque is
    turned on for the measurement and left on."""
    servo = head.servo(name)
    limits = PlanLimits.from_head(HeadConfig(head.name, head.bus, (servo,), head.source))
    jump = int(limits.accel_int[0])
    period = limits.period
    limiter = SafetyLimiter([servo])
    bus.write_register(name, "torque_enable", 1)
    limiter.reset([_read(bus, name)])
    centre = _centre(servo, jump)
    hold_frames = max(1, round(hold / period))
    # Ramp to the centre (planned, so the limiter passes it), rest there, then the steps.
    lead_in = [int(g) for g in ramp(limits, limiter.last, [0.0], [centre])[:, 0]]
    lead_in += [centre] * hold_frames
    pattern = (1, 0, -1, 0)
    excitation = [centre + pattern[k % 4] * jump for k in range(steps) for _ in range(hold_frames)]
    write_times: list[float] = []
    goals: list[int] = []
    sample_times: list[float] = []
    positions: list[float] = []
    recording_from = len(lead_in) - 3  # a few settled frames before the first step
    previous = centre
    missed = 0
    deadline = clock()
    for frame, target in enumerate(lead_in + excitation):
        safe = int(limiter.step([target], period)[0])
        stamp = clock()
        bus.write_goals({name: safe})
        if frame >= recording_from and safe != previous:
            write_times.append(stamp)
            goals.append(safe)
        if frame >= recording_from - 1:
            previous = safe
        deadline += period
        while (now := clock()) < deadline - 0.001:
            if frame >= recording_from:
                try:
                    position = _read(bus, name)
                except ServoError as exc:
                    # A reading lost on the bus is a missing sample, not a failed fit.
                    missed += 1
                    if missed > MAX_MISSED:
                        raise ServoError(name, exc.kind, f"{missed} readings lost: {exc}") from exc
                    continue
                sample_times.append(now)
                positions.append(position)
            sleep(0.0005)  # let an in-process simulator answer
        if (left := deadline - clock()) > 0:
            sleep(left)
    return fit_lag(write_times, goals, centre, sample_times, positions)


def calibrate_lag(
    bus: Bus,
    head: HeadConfig,
    tell: Callable[[str], None],
    names: Sequence[str] | None = None,
    *,
    steps: int = 8,
    hold: float = 0.25,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> dict[str, LagFit]:
    """Measure the lag of each servo (``names``, default all that answer), one at a time;
    each is back at rest with torque off afterwards. A servo that fails is reported and
    skipped. ``clock`` and ``sleep`` as :func:`measure_lag`'s."""
    fits: dict[str, LagFit] = {}
    for name in names or bus.active:
        try:
            fit = measure_lag(bus, head, name, steps=steps, hold=hold, clock=clock, sleep=sleep)
        except (ServoError, ValueError) as exc:
            tell(f"{name}: lag not measured ({exc})")
            continue
        finally:
            try:
                bus.write_register(name, "torque_enable", 0)
            except ServoError as exc:
                tell(f"{name}: could not turn torque off ({exc})")
        fits[name] = fit
        lead = fit.lead_time(head.bus.period)
        tell(
            f"{name}: delay {fit.delay * 1e3:.2f} ms, time constant "
            f"{fit.time_constant * 1e3:.2f} ms, lead time {lead * 1e3:.1f} ms at "
            f"{head.bus.update_rate_hz:g} Hz (fit rms {fit.rms:.2f} ticks, {fit.samples} readings)"
        )
    return fits


def with_lag(
    head: HeadConfig, fits: dict[str, LagFit], existing: Calibration | None = None
) -> Calibration:
    """``existing`` (or the head's own ranges) with the measured lags written in: lead time
    for the head's frame rate, time constant and delay."""
    servos = dict(existing.servos) if existing is not None else {}
    for name, fit in fits.items():
        servo = head.servo(name)
        base = servos.get(name) or ServoCalibration(servo.min, servo.max, servo.neutral)
        servos[name] = replace(
            base,
            lead_time=round(fit.lead_time(head.bus.period), 6),
            time_constant=round(fit.time_constant, 6),
            delay=round(fit.delay, 6),
        )
    return Calibration(existing.head if existing is not None else head.name, servos)


def _centre(servo: ServoConfig, jump: int) -> int:
    """A position with room for a step either side: the neutral, moved inside if needed."""
    low, high = servo.min + jump, servo.max - jump
    if low > high:
        raise ValueError(
            f"servo {servo.name}: its range {servo.min}..{servo.max} is too small for a "
            f"{jump}-tick step each side; widen min/max"
        )
    return min(max(servo.neutral, low), high)


def _read(bus: Bus, name: str) -> float:
    return float(ct.to_signed(bus.read_register(name, "present_position"), 4))
