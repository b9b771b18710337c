"""Per-channel calibration of a hobby PWM servo, and the goal-ticks <-> pulse-width map.

Positions on the bus are X-series ticks (4096 a turn, 2048 = centre, 0.088 deg a tick), so the
controller treats a PWM channel like any Dynamixel. A hobby servo turns ``range_deg`` degrees
between the pulse widths ``min_us`` and ``max_us``; the channel's tick range is the part of the
turn those pulses reach, centred on 2048::

    us(ticks) = centre_us + direction * (ticks - 2048) * us_per_tick
    us_per_tick = (max_us - min_us) / (range_deg / DEG_PER_TICK)

so a 180 deg servo on 500..2500 us covers ticks 1024..3072 at 0.977 us a tick. Every pulse is
clamped into ``[min_us, max_us]`` whatever the goal, so no input drives the horn past its
calibrated end stops.

MicroPython-compatible: plain classes, no typing at runtime, no dataclasses.
"""

import math

TICKS_PER_REV = 4096
CENTRE_TICKS = 2048
DEG_PER_TICK = 360.0 / TICKS_PER_REV

# The pulse widths any hobby servo accepts; a calibration outside them is a typo, not a servo.
PULSE_FLOOR_US = 300
PULSE_CEILING_US = 2700

SAFE_HOLD = "hold"
SAFE_NEUTRAL = "neutral"
SAFE_RELEASE = "release"
SAFE_ACTIONS = (SAFE_HOLD, SAFE_NEUTRAL, SAFE_RELEASE)

# The keys a calibration dict (JSON config) may hold, with their defaults: a 180 deg micro
# servo (SG90 class: about 0.1 s per 60 deg, i.e. 600 deg/s unloaded; 400 deg/s loaded).
DEFAULTS = {
    "min_us": 500,
    "max_us": 2500,
    "range_deg": 180.0,
    "direction": 1,
    "neutral": CENTRE_TICKS,
    "rate_us_per_s": 4000.0,
    "slew_deg_per_s": 400.0,
    "safe_action": SAFE_NEUTRAL,
}


class CalibrationError(ValueError):
    """A calibration value that no servo can have; the message names the key and the fix."""


def _number(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CalibrationError("calibration %s=%r: expected a number" % (name, value))
    if value != value or value in (float("inf"), float("-inf")):
        raise CalibrationError("calibration %s=%r: expected a finite number" % (name, value))
    return value


class Calibration:
    """How one channel's ticks become pulse widths, how fast the pulse may move, what is safe.

    ``min_us``/``max_us``: pulse widths at the two end stops (300..2700 us, min < max).
    ``range_deg``: degrees the horn turns between them (1..360).
    ``direction``: 1, or -1 when the horn turns the other way for rising ticks.
    ``neutral``: the rest position in ticks (inside the tick range); the watchdog's
    ``neutral`` action and the goal after boot go there.
    ``rate_us_per_s``: the most the pulse width changes per second (the pulse rate limit).
    ``slew_deg_per_s``: how fast the horn follows the pulse (the servo's own speed); the
    present position is estimated from it, since a hobby servo reports nothing.
    ``safe_action``: what the watchdog does to this channel: hold, neutral or release.
    """

    def __init__(
        self,
        min_us=DEFAULTS["min_us"],
        max_us=DEFAULTS["max_us"],
        range_deg=DEFAULTS["range_deg"],
        direction=DEFAULTS["direction"],
        neutral=DEFAULTS["neutral"],
        rate_us_per_s=DEFAULTS["rate_us_per_s"],
        slew_deg_per_s=DEFAULTS["slew_deg_per_s"],
        safe_action=DEFAULTS["safe_action"],
    ):
        min_us = _number("min_us", min_us)
        max_us = _number("max_us", max_us)
        if not PULSE_FLOOR_US <= min_us < max_us <= PULSE_CEILING_US:
            raise CalibrationError(
                "calibration min_us=%r max_us=%r: need %d <= min_us < max_us <= %d"
                % (min_us, max_us, PULSE_FLOOR_US, PULSE_CEILING_US)
            )
        range_deg = _number("range_deg", range_deg)
        if not 1 <= range_deg <= 360:
            raise CalibrationError("calibration range_deg=%r: need 1..360" % (range_deg,))
        if direction not in (1, -1) or isinstance(direction, bool):
            raise CalibrationError("calibration direction=%r: use 1 or -1" % (direction,))
        for name, value in (("rate_us_per_s", rate_us_per_s), ("slew_deg_per_s", slew_deg_per_s)):
            if _number(name, value) <= 0:
                raise CalibrationError("calibration %s=%r: need > 0" % (name, value))
        if safe_action not in SAFE_ACTIONS:
            raise CalibrationError(
                "calibration safe_action=%r: use one of %s" % (safe_action, ", ".join(SAFE_ACTIONS))
            )
        self.min_us = min_us
        self.max_us = max_us
        self.range_deg = float(range_deg)
        self.direction = direction
        self.rate_us_per_s = float(rate_us_per_s)
        self.slew_deg_per_s = float(slew_deg_per_s)
        self.safe_action = safe_action
        self.centre_us = (min_us + max_us) / 2.0
        span_ticks = self.range_deg / DEG_PER_TICK
        self.us_per_tick = (max_us - min_us) / span_ticks
        half = span_ticks / 2.0
        # Round inwards so both ends map inside [min_us, max_us].
        self.min_ticks = max(0, math.ceil(CENTRE_TICKS - half))
        self.max_ticks = min(TICKS_PER_REV - 1, math.floor(CENTRE_TICKS + half))
        neutral = _number("neutral", neutral)
        if neutral != int(neutral) or not self.min_ticks <= neutral <= self.max_ticks:
            raise CalibrationError(
                "calibration neutral=%r: need a whole tick in %d..%d (the range the pulses reach)"
                % (neutral, self.min_ticks, self.max_ticks)
            )
        self.neutral = int(neutral)
        # The horn speed in pulse-width units, so estimate and pulse share one scale.
        self.slew_us_per_s = self.slew_deg_per_s / DEG_PER_TICK * self.us_per_tick

    def clamp_us(self, us):
        """``us`` limited to the calibrated pulse range."""
        if us < self.min_us:
            return float(self.min_us)
        if us > self.max_us:
            return float(self.max_us)
        return float(us)

    def us_from_ticks(self, ticks):
        """The pulse width (us, float) for a goal in ticks, clamped to ``[min_us, max_us]``."""
        return self.clamp_us(
            self.centre_us + self.direction * (ticks - CENTRE_TICKS) * self.us_per_tick
        )

    def ticks_from_us(self, us):
        """The tick (int, rounded) a pulse width stands for; the inverse of ``us_from_ticks``."""
        ticks = CENTRE_TICKS + self.direction * (us - self.centre_us) / self.us_per_tick
        return int(ticks + 0.5) if ticks >= 0 else -int(-ticks + 0.5)

    def ticks_per_s_from_us(self, us_per_s):
        """A pulse-width speed (us/s) in ticks/s, sign following ``direction``."""
        return self.direction * us_per_s / self.us_per_tick

    def us_per_s_from_ticks(self, ticks_per_s):
        """A speed in ticks/s as a pulse-width speed (us/s, unsigned)."""
        return abs(ticks_per_s) * self.us_per_tick

    def to_dict(self):
        """The calibration as a plain dict (the JSON config form)."""
        return {
            "min_us": self.min_us,
            "max_us": self.max_us,
            "range_deg": self.range_deg,
            "direction": self.direction,
            "neutral": self.neutral,
            "rate_us_per_s": self.rate_us_per_s,
            "slew_deg_per_s": self.slew_deg_per_s,
            "safe_action": self.safe_action,
        }

    def __repr__(self):
        return "Calibration(%s)" % ", ".join(
            "%s=%r" % (key, value) for key, value in sorted(self.to_dict().items())
        )


def calibration_from_dict(data, where="calibration"):
    """A :class:`Calibration` from a dict; unknown keys raise, naming ``where`` and the key."""
    if not isinstance(data, dict):
        raise CalibrationError("%s: expected a table of calibration keys, got %r" % (where, data))
    for key in data:
        if key not in DEFAULTS:
            raise CalibrationError(
                "%s: unknown key %r; valid keys: %s" % (where, key, ", ".join(sorted(DEFAULTS)))
            )
    kwargs = {}
    for key in DEFAULTS:
        kwargs[key] = data.get(key, DEFAULTS[key])
    try:
        return Calibration(**kwargs)
    except CalibrationError as exc:
        raise CalibrationError("%s: %s" % (where, exc.args[0])) from None
