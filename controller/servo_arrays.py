"""One head's per-servo figures as numpy arrays, built once, with one rounding rule.

The map (:mod:`controller.mapping`), the limiter (:mod:`controller.safety`), the planner
(:mod:`controller.planner`) and the player (:mod:`controller.player`) all read their
per-servo arrays from a :class:`ServoArrays`, so a range, a rate limit or a rounding is
written down once:

- **one rounding rule**, :meth:`ServoArrays.ticks`: ``clip(rint(x), min, max)``, round half
  to even (as ``np.rint`` and Python's ``round`` do); the limiter's reset and restart, the
  planner's whole-tick goals and its ramp use it;
- **whole-tick bounds**, :meth:`ServoArrays.whole_tick_bounds`: the most whole ticks a goal
  may step, and a step may change, in a frame, strictly inside the limiter's checks (which
  are strict ``>`` on floats), so that goals kept within them pass the limiter unclamped;
  :meth:`ServoArrays.frame_step` is the limiter's own truncated bound on one step.

:meth:`ServoArrays.from_servos` returns one (read-only) object for equal servo figures, so
a limiter and a planner made for the same head share it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.config import ServoConfig

Ints = NDArray[np.int64]
Floats = NDArray[np.float64]

WHOLE_TICK_SHRINK = 1.0 - 1e-9
"""A whole-tick bound is taken a hair under the real one: the limiter's checks are strict
``>`` on floats, so a bound that is itself a whole number must not be reached from above."""


def whole(x: ArrayLike) -> Ints:
    """``x`` rounded to whole ticks, half to even (the one rounding rule), as int64."""
    return np.rint(np.asarray(x, dtype=np.float64)).astype(np.int64)


def lag_time_constant(servo: ServoConfig, period: float) -> float:
    """The servo's lag time constant (s): measured if the head has it, else from its lead time.

    Without a measured ``time_constant`` the lead time is read as the ramp lag of the
    first-order model with no dead time, ``lead = T / (1 - exp(-T / tau))``; a lead time of
    at most one frame means no lag at all (0).
    """
    if servo.time_constant is not None:
        return float(servo.time_constant)
    lead = servo.lead_time - servo.delay
    if lead <= period:
        return 0.0
    return -period / math.log(1.0 - period / lead)


def _ints(values: list[int]) -> Ints:
    array = np.array(values, dtype=np.int64)
    array.setflags(write=False)  # shared by every user of the head: never written
    return array


def _floats(values: list[float] | list[int]) -> Floats:
    array = np.array(values, dtype=np.float64)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class ServoArrays:
    """Per-servo arrays (each (m,), head order) of ``m`` servos.

    ``neutral``, ``low`` (``min``), ``high`` (``max``) and ``ids`` are whole ticks (int64);
    ``direction`` is +-1.0; ``vmax`` (ticks/s) and ``amax`` (ticks/s^2) the rate limits;
    ``lead`` and ``delay`` seconds. ``servos`` are the configs they came from (their own
    figures, as written, name a servo in an error).
    """

    servos: tuple[ServoConfig, ...]
    names: tuple[str, ...]
    ids: Ints
    neutral: Ints
    low: Ints
    high: Ints
    direction: Floats
    vmax: Floats
    amax: Floats
    lead: Floats
    delay: Floats

    @classmethod
    def from_servos(cls, servos: Sequence[ServoConfig]) -> ServoArrays:
        """The arrays of ``servos``: one shared object for equal servo figures."""
        servos = tuple(servos)
        return _build(_key(servos), servos)

    @property
    def size(self) -> int:
        """Number of servos ``m``."""
        return len(self.names)

    def ticks(self, x: ArrayLike) -> Ints:
        """Whole-tick goals (..., m) for tick values ``x`` (..., m): the one rounding rule,
        ``clip(rint(x), low, high)``, clipped before the cast (a huge ``x`` cannot wrap)."""
        rounded = np.rint(np.asarray(x, dtype=np.float64))
        return np.clip(rounded, self.low, self.high).astype(np.int64)

    def tick(self, index: int, x: float) -> int:
        """:meth:`ticks` of servo ``index`` alone."""
        return int(np.clip(np.rint(x), self.low[index], self.high[index]))

    def frame_step(self, dt: float) -> Floats:
        """The most whole ticks (m,) the limiter lets a goal move in a step of ``dt`` s:
        ``trunc(vmax dt)``, its truncation toward zero."""
        return np.trunc(self.vmax * dt)

    def whole_tick_bounds(self, period: float) -> tuple[Ints, Ints]:
        """``(step, accel)`` (m,) int: the most whole ticks a goal may step, and a step may
        change, in one frame of ``period`` s inside the limiter's checks. A step is bounded
        by the velocity limit and by the limiter's braking rule (``|v| <= sqrt(2 a |step|)``:
        ``2 amax T^2``), a step change by ``amax T^2``."""
        T = float(period)
        step = np.floor(np.minimum(self.vmax * T, 2.0 * self.amax * T * T) * WHOLE_TICK_SHRINK)
        accel = np.floor(self.amax * T * T * WHOLE_TICK_SHRINK)
        return step.astype(np.int64), accel.astype(np.int64)

    def lag_time_constants(self, period: float) -> Floats:
        """Each servo's :func:`lag_time_constant` (m,) at frame period ``period``."""
        return np.array([lag_time_constant(s, period) for s in self.servos])


_Key = tuple[tuple[object, ...], ...]


def _key(servos: tuple[ServoConfig, ...]) -> _Key:
    return tuple(
        (
            s.name,
            s.id,
            s.neutral,
            s.min,
            s.max,
            s.direction,
            s.velocity_limit,
            s.acceleration_limit,
            s.lead_time,
            s.delay,
            s.time_constant,
        )
        for s in servos
    )


_BUILT: dict[_Key, ServoArrays] = {}
_MAX_BUILT = 64


def _build(key: _Key, servos: tuple[ServoConfig, ...]) -> ServoArrays:
    found = _BUILT.get(key)
    if found is not None:
        return found
    arrays = ServoArrays(
        servos=servos,
        names=tuple(s.name for s in servos),
        ids=_ints([s.id for s in servos]),
        neutral=_ints([s.neutral for s in servos]),
        low=_ints([s.min for s in servos]),
        high=_ints([s.max for s in servos]),
        direction=_floats([s.direction for s in servos]),
        vmax=_floats([s.velocity_limit for s in servos]),
        amax=_floats([s.acceleration_limit for s in servos]),
        lead=_floats([s.lead_time for s in servos]),
        delay=_floats([s.delay for s in servos]),
    )
    if len(_BUILT) >= _MAX_BUILT:  # a long-lived process sees a few heads; forget the oldest
        _BUILT.pop(next(iter(_BUILT)))
    _BUILT[key] = arrays
    return arrays
