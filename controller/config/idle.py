"""The head file's optional ``[idle]`` table: :class:`IdleConfig`, life between sentences."""

from __future__ import annotations

from dataclasses import dataclass

from controller.config.base import ConfigError
from controller.config.fields import setting, validate

_FULL = (1.0, "{value} is over the full range 1", "set {key} <= 1")


@dataclass(frozen=True)
class IdleConfig:
    """Life between sentences (the head file's optional ``[idle]`` table).

    Amplitudes are in the normalized parameter units of :mod:`synthesis.types`: breathing
    moves ``jaw_rotation`` between 0 and ``jaw`` and ``lip_protrusion`` by ``+-lips`` with
    the lips closed (``lip_opening`` stays 0); ``blink_rate_hz`` blinks a second, each
    ``blink_s`` long; the gaze jumps to a new point within ``+-gaze`` every
    ``gaze_interval_s`` on average. ``fade_s`` fades the breathing in after speech. ``seed``
    makes the motion repeat exactly. ``enabled = false`` (or ``serve --idle off``) holds rest.
    """

    enabled: bool = setting(True, kind=bool, fix="enabled = true", doc="false: hold rest")
    breathing_hz: float = setting(
        0.25,
        kind=float,
        positive=True,
        over=(2.0, "{value} Hz is no breathing", "use 0.1 .. 0.5 (0.25 default)"),
        allowed="above 0, at most 2",
        doc="breaths a second",
    )
    jaw: float = setting(
        0.04, kind=float, low=0.0, over=_FULL, allowed="0 .. 1", doc="jaw_rotation at the top"
    )
    lips: float = setting(
        0.05, kind=float, low=0.0, over=_FULL, allowed="0 .. 1", doc="lip_protrusion swing"
    )
    blink_rate_hz: float = setting(0.25, kind=float, low=0.0, doc="blinks a second")
    blink_s: float = setting(
        0.2,
        kind=float,
        positive=True,
        allowed="above 0, at most 1; blink_rate_hz × blink_s < 0.5",
        doc="one blink, seconds",
    )
    gaze: float = setting(
        0.4, kind=float, low=0.0, over=_FULL, allowed="0 .. 1", doc="gaze_x within +-gaze"
    )
    gaze_interval_s: float = setting(
        2.5,
        kind=float,
        positive=True,
        allowed="at least 0.2",
        doc="mean seconds between gaze jumps",
    )
    fade_s: float = setting(
        1.0, kind=float, low=0.0, high=60.0, doc="the breathing fades in over this after speech"
    )
    seed: int = setting(0, kind=int, doc="the same seed, the same motion")

    def __post_init__(self) -> None:
        validate(self)
        blink, gaze_every = float(self.blink_s), float(self.gaze_interval_s)
        if self.blink_rate_hz * blink >= 0.5 or blink > 1.0:
            raise ConfigError(
                "blink_s",
                f"blinks of {blink} s at {self.blink_rate_hz} a second leave the eyes shut",
                "use blink_s about 0.2 and blink_rate_hz under 1",
            )
        if gaze_every < 0.2:
            raise ConfigError("gaze_interval_s", f"{gaze_every} s is too restless", "use 1 .. 5 s")
