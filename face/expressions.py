"""The expression layer: blinks, gaze, brows, smile and frown on top of the speech schema.

Speech goes through the paper's schema (feature points, curves, zones). Expressions do not:
each is a per-vertex displacement made from MakeHuman's Face Units (CC0, Mika Suominen;
ARKit-named facial actions shipped in ``face/data/makehuman_head.npz``) that ADDS to what
the schema does, so the two never fight: a smile during "u" still rounds, because the
protrusion's share of every vertex is unchanged and the smile's is added on top. Gaze also
turns the eyeballs rigidly about their centres (a :class:`face.model.Rotation` each).

The parameter names and units are :data:`synthesis.types.EXPRESSIONS`'s (one place):
``blink`` 0 open .. 1 closed; ``gaze_x`` -1 .. 1 (+1 toward the head's left, +x);
``gaze_y`` -1 down .. 1 up; ``brow_raise``, ``smile``, ``frown`` 0 neutral .. 1 full.

Automatic blinks (:func:`blink_track`) are seeded random: intervals of ``MIN_INTERVAL_S``
plus an exponential with mean ``MEAN_INTERVAL_S - MIN_INTERVAL_S`` (a rate of about 17 a
minute, the resting rate reported for adults), each blink a fast close and a slower opening
(about 0.1 s and 0.2 s).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from synthesis.types import EXPRESSIONS

FloatArray = NDArray[np.float64]

EXPRESSION_UNITS: dict[str, dict[str, float]] = {
    "blink": {"eyeBlinkLeft": 1.0, "eyeBlinkRight": 1.0},
    # Gaze is symmetric in the parameter: +1 takes the Face Units for looking toward +x
    # (left eye out, right eye in), -1 those for -x; half of each, since a linear parameter
    # cannot switch between them.
    "gaze_x": {
        "eyeLookOutLeft": 0.5,
        "eyeLookInLeft": -0.5,
        "eyeLookInRight": 0.5,
        "eyeLookOutRight": -0.5,
    },
    "gaze_y": {
        "eyeLookUpLeft": 0.5,
        "eyeLookDownLeft": -0.5,
        "eyeLookUpRight": 0.5,
        "eyeLookDownRight": -0.5,
    },
    "brow_raise": {"browInnerUp": 1.0, "browOuterUpLeft": 1.0, "browOuterUpRight": 1.0},
    "smile": {"mouthSmileLeft": 1.0, "mouthSmileRight": 1.0},
    "frown": {
        "mouthFrownLeft": 1.0,
        "mouthFrownRight": 1.0,
        "browDownLeft": 0.7,
        "browDownRight": 0.7,
    },
}
"""Which Face Units, with what weights, make each expression parameter at 1."""

GAZE_DEG = {"gaze_x": 15.0, "gaze_y": 10.5}
"""How far the eyeballs turn at gaze ±1: the turn of the hm08 helper eyes that the Face Units
eyeLookIn/Out (14.8 and 15.2 degrees) and eyeLookUp/Down (9.9 and 11.3) imply, fitted by least
squares as a small rotation, averaged."""

MEAN_INTERVAL_S = 3.5
MIN_INTERVAL_S = 1.2
CLOSE_S = 0.09
HOLD_S = 0.03
OPEN_S = 0.19
"""Blink timing: mean and shortest interval between blinks, and one blink's phases."""

assert set(EXPRESSION_UNITS) == set(EXPRESSIONS), "one entry per expression parameter"


def blink_starts(duration: float, seed: int = 0) -> FloatArray:
    """Start times (k,) of automatic blinks within ``[0, duration]`` seconds, seeded.

    The first blink comes after one interval, so a clip does not open with closed eyes.
    """
    if not (np.isfinite(duration) and duration >= 0):
        raise ValueError(f"duration must be a non-negative number of seconds, got {duration!r}")
    rng = np.random.default_rng(seed)
    starts: list[float] = []
    t = 0.0
    while True:
        t += MIN_INTERVAL_S + rng.exponential(MEAN_INTERVAL_S - MIN_INTERVAL_S)
        if t > duration:
            return np.asarray(starts)
        starts.append(t)


def blink_shape(since: ArrayLike) -> FloatArray:
    """Lid closure 0..1 at ``since`` seconds after a blink's start (0 outside the blink)."""
    s = np.asarray(since, dtype=np.float64)
    closing = np.clip(s / CLOSE_S, 0.0, 1.0)
    opening = np.clip(1.0 - (s - CLOSE_S - HOLD_S) / OPEN_S, 0.0, 1.0)
    value = np.minimum(closing, opening)
    # Smooth in and out of each phase (a cosine ease), as lids accelerate and settle.
    out = 0.5 - 0.5 * np.cos(np.pi * value)
    return np.asarray(np.where((s >= 0) & (s <= CLOSE_S + HOLD_S + OPEN_S), out, 0.0))


def blink_track(times: ArrayLike, seed: int = 0, duration: float | None = None) -> FloatArray:
    """The automatic ``blink`` value (m,) at ``times`` (m,) seconds, seeded.

    ``duration`` defaults to the last time; the same seed and duration give the same blinks
    whatever the frame rate.
    """
    t = np.atleast_1d(np.asarray(times, dtype=np.float64))
    if t.size == 0:
        return np.zeros(0)
    end = float(t.max()) if duration is None else float(duration)
    out = np.zeros_like(t)
    for start in blink_starts(end, seed):
        out = np.maximum(out, blink_shape(t - start))
    return out


class BlinkClock:
    """Automatic blinks on a running clock (the live window's): ``value(t)`` is the lid
    closure ``t`` seconds after the clock started, for blinks scheduled ``horizon`` seconds
    ahead from ``seed``."""

    def __init__(self, seed: int = 0, horizon: float = 6 * 3600.0) -> None:
        self.starts = blink_starts(horizon, seed)

    def value(self, t: float) -> float:
        """The ``blink`` value (0..1) at ``t`` seconds."""
        k = int(np.searchsorted(self.starts, t)) - 1
        return float(blink_shape(t - self.starts[k])) if k >= 0 else 0.0
