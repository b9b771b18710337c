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
  each a raised-cosine pulse of ``blink_s`` (``blink`` 0 open ... 1 closed ... 0).
- **Gaze**: a fixation point (``gaze_x`` within ``+-gaze``, ``gaze_y`` within ``+-gaze / 2``)
  held, then a 60 ms saccade (smoothstep) to the next one, about every ``gaze_interval_s``.

Blinks and gaze are functions of the clock alone (no fade), so they run on through speech
and back without a seam. The random numbers come from a counter-based hash (SplitMix64) of
``(seed, stream, slot)``: any time can be evaluated without the history before it.
"""

from __future__ import annotations

from collections.abc import Sequence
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
        slot_len = 1.0 / c.blink_rate_hz
        slot = np.floor(ts / slot_len).astype(np.int64)
        start = (slot + _unit_hash(c.seed, 1, slot) * (1.0 - c.blink_s / slot_len)) * slot_len
        x = (ts - start) / c.blink_s
        inside = (x >= 0.0) & (x <= 1.0)
        return np.where(inside, 0.5 * (1.0 - np.cos(2.0 * np.pi * x)), 0.0)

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
