"""Life between sentences: breathing, blinks and gaze as parameter trajectories.

Hardware-agnostic and pure: :class:`IdleMotion` maps times (seconds on any continuous clock)
to parameter vectors, the same for the same :class:`IdleSettings` and seed,
whoever asks and in whatever chunks. Anything that plays it (the live service) sends it
through the same map and safety limiter as speech.

- **Breathing** (one cycle every ``1 / breathing_hz`` s): ``jaw_rotation`` rises from 0 to
  ``jaw`` and back, ``lip_protrusion`` swings by ``+-lips``; ``lip_opening`` stays exactly 0,
  so the lips stay closed (the jaw carries both lips, the lower-lip servo compensates).
  It fades in over ``fade_s`` after ``since`` (when speech handed over), so idle resumes
  from the rest pose instead of jumping to the middle of a breath.
- **Blinks**: one per slot of ``1 / blink_rate_hz`` s, at a seeded place inside the slot,
  each a raised-cosine pulse of ``blink_s`` (``blink`` 0 open ... 1 closed ... 0). This is
  THE blink generator, the face's too (:mod:`face.expressions`): :class:`BlinkTiming` says
  the slot, the phases (close, hold, open, each eased by a half cosine) and the least gap
  between blinks, and :func:`blink_values` evaluates it at any times.
- **Gaze**: a fixation point (``gaze_x`` within ``+-gaze``, ``gaze_y`` within ``+-gaze / 2``)
  held, then a 60 ms saccade (smoothstep) to the next one, about every ``gaze_interval_s``.

Blinks and gaze are functions of the clock alone (no fade), so they run on through speech
and back without a seam. The random numbers come from a counter-based hash (SplitMix64) of
``(seed, stream, slot)``: any time can be evaluated without the history before it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

IDLE_EXPRESSIONS: tuple[str, ...] = ("blink", "gaze_x", "gaze_y")
"""The expression parameters idle motion drives (units in :mod:`synthesis.types`)."""

BREATHING: tuple[str, ...] = ("jaw_rotation", "lip_protrusion")
"""The articulatory parameters breathing moves (``lip_opening`` is never touched)."""

SACCADE_S = 0.06
"""Duration of one gaze shift (human saccades take 30-80 ms)."""

_GAZE_Y_SCALE = 0.5  # eyes wander less vertically than horizontally

Array = NDArray[np.float64]


class IdleSettings(Protocol):
    """What :class:`IdleMotion` reads (the head file's ``[idle]`` table is one:
    :class:`controller.config.IdleConfig`; synthesis imports no controller)."""

    @property
    def breathing_hz(self) -> float: ...
    @property
    def jaw(self) -> float: ...
    @property
    def lips(self) -> float: ...
    @property
    def blink_rate_hz(self) -> float: ...
    @property
    def blink_s(self) -> float: ...
    @property
    def gaze(self) -> float: ...
    @property
    def gaze_interval_s(self) -> float: ...
    @property
    def fade_s(self) -> float: ...
    @property
    def seed(self) -> int: ...


def _unit_hash(seed: int, stream: int, index: NDArray[np.int64]) -> Array:
    """Uniform numbers in [0, 1), one per ``index`` (n,): SplitMix64 of (seed, stream, index)."""
    with np.errstate(over="ignore"):
        z = index.astype(np.uint64) + np.uint64((seed & 0xFFFFF) << 20) + np.uint64(stream << 44)
        z = z + np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return np.asarray((z >> np.uint64(11)).astype(np.float64) / float(2**53))


def _smoothstep(x: Array) -> Array:
    s = np.clip(x, 0.0, 1.0)
    return np.asarray(s * s * (3.0 - 2.0 * s))


@dataclass(frozen=True)
class BlinkTiming:
    """When and how blinks happen (seconds).

    Time is cut into slots of ``interval_s`` (the mean interval); each slot holds one blink,
    which closes over ``close_s``, stays shut for ``hold_s`` and opens over ``open_s``, starting
    at a seeded place that leaves ``gap_s / 2`` free at both ends of the slot, so that at least
    ``gap_s`` lies between one blink's end and the next one's start. No blink starts before
    ``quiet_s`` when given (a clip does not open with closed eyes).
    """

    interval_s: float
    close_s: float
    open_s: float
    hold_s: float = 0.0
    gap_s: float = 0.0
    quiet_s: float | None = None

    def __post_init__(self) -> None:
        for name in ("interval_s", "close_s", "open_s", "hold_s", "gap_s", "quiet_s"):
            value = getattr(self, name)
            if value is None:
                continue
            low_ok = value > 0 if name in ("interval_s", "close_s", "open_s") else value >= 0
            if not (math.isfinite(value) and low_ok):
                raise ValueError(f"blink {name} must be a finite number of seconds, got {value!r}")
        if self.duration_s + self.gap_s > self.interval_s:
            raise ValueError(
                f"a blink ({self.duration_s:g} s) plus its gap ({self.gap_s:g} s) must fit in "
                f"its interval_s ({self.interval_s:g} s): lengthen the interval"
            )

    @property
    def duration_s(self) -> float:
        """One blink, closing, held and opening."""
        return self.close_s + self.hold_s + self.open_s

    @classmethod
    def symmetric(cls, rate_hz: float, blink_s: float) -> BlinkTiming:
        """``rate_hz`` blinks a second, each a raised-cosine pulse of ``blink_s`` (the head's:
        half closing, half opening, no hold, no gap)."""
        return cls(1.0 / rate_hz, blink_s / 2, blink_s / 2)


def blink_slot_starts(timing: BlinkTiming, seed: int, slot: NDArray[np.int64]) -> Array:
    """The start time (n,) of the blink in each ``slot`` (n,), seeded."""
    slot_len = timing.interval_s
    b = timing.duration_s
    # Written so that with gap_s = 0 it is the head's formula of before to the last bit.
    free = 1.0 - (b + timing.gap_s) / slot_len
    lead = timing.gap_s / (2.0 * slot_len)
    return np.asarray((slot + lead + _unit_hash(seed, 1, slot) * free) * slot_len)


def blink_shape(since: ArrayLike, timing: BlinkTiming) -> Array:
    """Lid closure (n,) in [0, 1] at ``since`` (n,) seconds after a blink's start; 0 outside.

    A phase runs 0 -> 1/2 while closing, stays 1/2 while held and runs 1/2 -> 1 while opening;
    the closure is ``(1 - cos(2 pi phase)) / 2``: a half cosine in and out of each phase.
    """
    b = timing.duration_s
    x = np.asarray(since, dtype=np.float64) / b
    kc, ko = timing.close_s / b, timing.open_s / b
    # With close = open = b/2 and no hold both branches give phase = x exactly (the head).
    phase = np.where(
        x <= kc,
        x / (2.0 * kc),
        np.where(x < kc + timing.hold_s / b, 0.5, 1.0 - (1.0 - x) / (2.0 * ko)),
    )
    inside = (x >= 0.0) & (x <= 1.0)
    return np.asarray(np.where(inside, 0.5 * (1.0 - np.cos(2.0 * np.pi * phase)), 0.0))


def blink_values(t: ArrayLike, timing: BlinkTiming, seed: int, until: float | None = None) -> Array:
    """The ``blink`` value (n,) at times ``t`` (n,) seconds: one blink per slot, none starting
    before ``timing.quiet_s`` or after ``until`` (None: no start, no end). A blink lies inside
    its slot, so each time sees only its own slot's."""
    ts = np.asarray(t, dtype=np.float64)
    slot = np.floor(ts / timing.interval_s).astype(np.int64)
    start = blink_slot_starts(timing, seed, slot)
    out = blink_shape(ts - start, timing)
    if timing.quiet_s is not None:
        out = np.where(start >= timing.quiet_s, out, 0.0)
    if until is not None:
        out = np.where(start <= until, out, 0.0)
    return np.asarray(out)


class IdleMotion:
    """Idle parameter values on the columns ``names`` (e.g. PARAMETERS + IDLE_EXPRESSIONS).

    Columns idle motion does not drive are 0 (the rest pose). Shapes: ``t`` (n,) gives
    (n, len(names)); a scalar gives (len(names),).
    """

    def __init__(self, config: IdleSettings, names: Sequence[str]) -> None:
        self.config = config
        self.names = tuple(names)
        self._col = {n: i for i, n in enumerate(self.names)}

    def _times(self, t: float | ArrayLike) -> Array:
        ts = np.atleast_1d(np.asarray(t, dtype=np.float64))
        if ts.ndim != 1 or not np.all(np.isfinite(ts)):
            raise ValueError(f"t must be finite seconds, scalar or shape (n,), got {t!r}")
        return ts

    def values(
        self, t: float | ArrayLike, since: float | None = None, breathing: bool = True
    ) -> Array:
        """Breathing (faded in from ``since``; off with ``breathing=False``) plus expressions."""
        ts = self._times(t)
        out = self.expressions(ts)
        if breathing:
            out += self.breathing(ts, since)
        return out[0] if np.ndim(t) == 0 else out

    def breathing(self, t: float | ArrayLike, since: float | None = None) -> Array:
        """The breathing offsets (n, len(names)): jaw in [0, jaw], protrusion in [-lips, lips]."""
        ts = self._times(t)
        c = self.config
        out = np.zeros((ts.size, len(self.names)))
        phase = 2.0 * np.pi * c.breathing_hz * ts
        envelope: Array = np.ones_like(ts)
        if since is not None:
            late = ts - since
            envelope = (
                _smoothstep(late / c.fade_s) if c.fade_s > 0 else np.asarray(late >= 0, float)
            )
        if "jaw_rotation" in self._col:
            out[:, self._col["jaw_rotation"]] = envelope * c.jaw * 0.5 * (1.0 - np.cos(phase))
        if "lip_protrusion" in self._col:
            out[:, self._col["lip_protrusion"]] = envelope * c.lips * np.sin(phase)
        return out

    def expressions(self, t: float | ArrayLike) -> Array:
        """Blink and gaze (n, len(names)); other columns 0."""
        ts = self._times(t)
        out = np.zeros((ts.size, len(self.names)))
        if "blink" in self._col:
            out[:, self._col["blink"]] = self.blink(ts)
        gx, gy = self.gaze(ts)
        if "gaze_x" in self._col:
            out[:, self._col["gaze_x"]] = gx
        if "gaze_y" in self._col:
            out[:, self._col["gaze_y"]] = gy
        return out

    def blink(self, t: ArrayLike) -> Array:
        """Lid closure (n,) in [0, 1]: raised-cosine pulses of ``blink_s``, one per slot."""
        ts = self._times(t)
        c = self.config
        if c.blink_rate_hz <= 0:
            return np.zeros_like(ts)
        return blink_values(ts, BlinkTiming.symmetric(c.blink_rate_hz, c.blink_s), c.seed)

    def _fixation(self, slot: NDArray[np.int64]) -> tuple[Array, Array]:
        c = self.config
        x = c.gaze * (2.0 * _unit_hash(c.seed, 2, slot) - 1.0)
        y = c.gaze * _GAZE_Y_SCALE * (2.0 * _unit_hash(c.seed, 3, slot) - 1.0)
        return x, y

    def _shift_time(self, slot: NDArray[np.int64]) -> Array:
        # The shift into fixation j happens in the first half of slot j, at a seeded place.
        g = self.config.gaze_interval_s
        return np.asarray((slot + 0.5 * _unit_hash(self.config.seed, 4, slot)) * g)

    def gaze(self, t: ArrayLike) -> tuple[Array, Array]:
        """Gaze ``(x (n,), y (n,))``: fixations joined by smoothstep saccades."""
        ts = self._times(t)
        if self.config.gaze <= 0:
            return np.zeros_like(ts), np.zeros_like(ts)
        j = np.floor(ts / self.config.gaze_interval_s).astype(np.int64)
        shifted = ts >= self._shift_time(j)
        cur = np.where(shifted, j, j - 1)  # the fixation being moved into (or held)
        progress = _smoothstep((ts - self._shift_time(cur)) / SACCADE_S)
        x1, y1 = self._fixation(cur)
        x0, y0 = self._fixation(cur - 1)
        return x0 + (x1 - x0) * progress, y0 + (y1 - y0) * progress
