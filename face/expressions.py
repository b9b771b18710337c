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

Automatic blinks (:func:`blink_track`) come from the head's idle generator
(:func:`synthesis.idle.blink_values`, one blink generator for the head and the face) with the
face's :data:`BLINKS`: one blink per slot of ``MEAN_INTERVAL_S`` (a rate of about 17 a minute,
the resting rate reported for adults) at a seeded place, at least ``MIN_INTERVAL_S`` between
one blink's end and the next one's start, none in the first ``QUIET_S``; each blink a fast
close, a short hold and a slower opening (about 0.1, 0.03 and 0.2 s).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from synthesis.idle import BlinkTiming, blink_slot_starts, blink_values
from synthesis.idle import blink_shape as _blink_shape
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
QUIET_S = 1.0
"""Blink timing: the mean interval, the least gap between blinks, one blink's phases, and the
time at the start of a clip without blinks."""

BLINKS = BlinkTiming(
    interval_s=MEAN_INTERVAL_S,
    close_s=CLOSE_S,
    hold_s=HOLD_S,
    open_s=OPEN_S,
    gap_s=MIN_INTERVAL_S,
    quiet_s=QUIET_S,
)
"""The face's blinks for :mod:`synthesis.idle`'s generator."""

assert set(EXPRESSION_UNITS) == set(EXPRESSIONS), "one entry per expression parameter"


def blink_starts(duration: float, seed: int = 0) -> FloatArray:
    """Start times (k,) of automatic blinks within ``[0, duration]`` seconds, seeded.

    None starts in the first ``QUIET_S``, so a clip does not open with closed eyes.
    """
    if not (np.isfinite(duration) and duration >= 0):
        raise ValueError(f"duration must be a non-negative number of seconds, got {duration!r}")
    slots = np.arange(int(duration // BLINKS.interval_s) + 1, dtype=np.int64)
    starts = blink_slot_starts(BLINKS, seed, slots)
    return np.asarray(starts[(starts >= QUIET_S) & (starts <= duration)])


def blink_shape(since: ArrayLike) -> FloatArray:
    """Lid closure 0..1 at ``since`` seconds after a blink's start (0 outside the blink)."""
    return _blink_shape(since, BLINKS)


def blink_track(times: ArrayLike, seed: int = 0, duration: float | None = None) -> FloatArray:
    """The automatic ``blink`` value (m,) at ``times`` (m,) seconds, seeded.

    ``duration`` (default the last time) ends the blinks: none starts after it. The same seed
    gives the same blinks whatever the frame rate.
    """
    t = np.atleast_1d(np.asarray(times, dtype=np.float64))
    if t.size == 0:
        return np.zeros(0)
    end = float(t.max()) if duration is None else float(duration)
    return blink_values(t, BLINKS, seed, until=end)


class BlinkClock:
    """Automatic blinks on a running clock (the live window's): ``value(t)`` is the lid
    closure ``t`` seconds after the clock started, for blinks from ``seed`` starting within
    ``horizon`` seconds."""

    def __init__(self, seed: int = 0, horizon: float = 6 * 3600.0) -> None:
        self.seed = seed
        self.horizon = horizon

    def value(self, t: float) -> float:
        """The ``blink`` value (0..1) at ``t`` seconds."""
        return float(blink_values(np.asarray([t]), BLINKS, self.seed, until=self.horizon)[0])
