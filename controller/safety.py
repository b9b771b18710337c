"""The last gate before the bus: every goal inside its calibrated range, every step rate limited.

Guarantees, whatever the input holds (NaN, +-inf, huge values, steps): each goal returned
by :meth:`SafetyLimiter.step` is an integer in ``[min, max]`` of its servo, and differs
from the previous goal by at most ``velocity_limit * dt`` ticks. The acceleration limit is
honoured too (with braking before the target), except where only breaking it keeps a goal
inside the range. A step's velocity belongs to the middle of its interval, so a velocity
change is spread over the time between two middles, ``(dt_before + dt) / 2``: a frame the
player skipped (one step of ``2 * dt``) then costs a path planned at the acceleration limit
nothing, neither at the long step nor at the short one after it. Every intervention is
counted, per servo and kind.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.config import ServoConfig
from controller.servo_arrays import ServoArrays

CLAMP_KINDS: tuple[str, ...] = ("nonfinite", "range", "rate", "accel")
"""What a clamp was for: a NaN/inf/huge request held, a request outside [min, max], a step
above the velocity limit, a velocity change above the acceleration limit."""

_HUGE = 1e9  # ticks; anything beyond is garbage, treated like NaN (held)


class SafetyLimiter:
    """Stateful per-frame limiter for one head's servos (in head order)."""

    def __init__(self, servos: Sequence[ServoConfig] | ServoArrays) -> None:
        arrays = servos if isinstance(servos, ServoArrays) else ServoArrays.from_servos(servos)
        self.arrays = arrays  # the planner's bounds come from the same arrays
        self.names = arrays.names
        self.low, self.high, self.neutral = arrays.low, arrays.high, arrays.neutral
        self.vmax, self.amax = arrays.vmax, arrays.amax
        m = arrays.size
        self.counts: NDArray[np.int64] = np.zeros((m, len(CLAMP_KINDS)), dtype=np.int64)
        self._last = self.neutral.copy()
        self._vel = np.zeros(m, dtype=np.float64)
        self._dt: float | None = None  # the last step's dt; None at rest (after a reset)

    @property
    def last(self) -> NDArray[np.int64]:
        """The last goals returned (or the reset positions), shape (m,)."""
        return self._last.copy()

    @property
    def velocity(self) -> NDArray[np.float64]:
        """The velocity (m,) ticks/s of the last goals returned (0 after a reset)."""
        return self._vel.copy()

    def reset(self, positions: ArrayLike | None = None) -> None:
        """Start from ``positions`` (m,) ticks, at rest; unknown (NaN) or ``None``: neutral.

        Positions outside the range start from the nearest end, so even the first goal
        is inside it.
        """
        if positions is None:
            start = self.neutral.astype(np.float64)
        else:
            start = np.asarray(positions, dtype=np.float64).copy()
            if start.shape != self._last.shape:
                raise ValueError(f"positions must have shape {self._last.shape}, got {start.shape}")
            bad = ~np.isfinite(start)
            start[bad] = self.neutral[bad]
        self._last = self.arrays.ticks(start)
        self._vel[:] = 0.0
        self._dt = None

    def restart(self, index: int, position: float) -> None:
        """Restart servo ``index`` alone from ``position`` ticks, at rest (a servo that
        rejoined: its next goals start where it is). Clipped into its range; NaN: neutral."""
        if not 0 <= index < len(self.names):
            raise ValueError(f"servo index {index} is not in 0..{len(self.names) - 1}")
        start = float(position) if np.isfinite(position) else float(self.neutral[index])
        self._last[index] = self.arrays.tick(index, start)
        self._vel[index] = 0.0

    def step(self, targets: ArrayLike, dt: float) -> NDArray[np.int64]:
        """The safe goals (m,) int for requested ``targets`` (m,) after ``dt`` seconds."""
        if not (isinstance(dt, int | float) and np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
        t = np.array(targets, dtype=np.float64, copy=True)
        if t.shape != self._last.shape:
            raise ValueError(f"targets must have shape {self._last.shape}, got {t.shape}")
        last = self._last.astype(np.float64)
        with np.errstate(invalid="ignore"):
            bad = ~np.isfinite(t) | (np.abs(t) > _HUGE)
        t[bad] = last[bad]
        out = (t < self.low) | (t > self.high)
        t = np.clip(t, self.low, self.high)

        err = t - last
        v_want = err / dt
        # Fastest speed that can still stop at the target under the acceleration limit.
        v_brake = np.sign(err) * np.sqrt(2.0 * self.amax * np.abs(err))
        v = np.where(np.abs(v_want) > np.abs(v_brake), v_brake, v_want)
        dv = self.amax * (dt if self._dt is None else 0.5 * (self._dt + dt))
        v_acc = np.clip(v, self._vel - dv, self._vel + dv)
        accel = v_acc != v
        v_lim = np.clip(v_acc, -self.vmax, self.vmax)
        rate = np.abs(v_acc) > self.vmax
        # Truncation toward zero keeps |step| <= vmax * dt exactly, in whole ticks (at most
        # ServoArrays.frame_step(dt)).
        step = np.trunc(v_lim * dt)
        goal = np.clip(self._last + step.astype(np.int64), self.low, self.high)

        self.counts[:, 0] += bad
        self.counts[:, 1] += out & ~bad
        self.counts[:, 2] += rate
        self.counts[:, 3] += accel & ~rate
        self._vel = (goal - self._last) / dt
        self._dt = dt
        self._last = goal
        return goal.copy()

    def counts_by_kind(self) -> dict[str, int]:
        """Total clamps of each kind over all servos."""
        return {k: int(self.counts[:, j].sum()) for j, k in enumerate(CLAMP_KINDS)}

    def counts_by_servo(self) -> dict[str, dict[str, int]]:
        """Clamps of each kind for each servo."""
        return {
            n: {k: int(self.counts[i, j]) for j, k in enumerate(CLAMP_KINDS)}
            for i, n in enumerate(self.names)
        }
