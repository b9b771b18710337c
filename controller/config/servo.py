"""The head file's ``[[servos]]`` tables: :class:`ServoConfig`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from controller.config.base import ConfigError, number
from controller.config.fields import setting, validate
from controller.control_table import MODELS, canonical_model
from synthesis.types import EXPRESSIONS, PARAMETERS

MAX_VELOCITY_LIMIT = 20_000.0
"""ticks/s (about 290 rpm): above every X-series no-load speed, below nonsense."""

MAX_ACCELERATION_LIMIT = 10_000_000.0
"""ticks/s^2."""

_LAG_FIX = "measure it with 'talkinghead calibrate --lag' (typically 0.001..0.1 s)"
_POSITION = "whole ticks in the model's position range (0..4095 X series and MX-28, 0..1023 AX)"


def _known_model(value: object) -> bool:
    return isinstance(value, str) and canonical_model(value) is not None


def _canonical(value: str) -> str:
    # An alias ("XL430") or another case is stored as the canonical name, so every
    # MODELS[servo.model] downstream holds.
    return str(canonical_model(value))


def check_curve(curve: object) -> tuple[tuple[float, float], ...]:
    """``curve`` as increasing ``(u, response)`` pairs; ConfigError naming the bad point."""
    fix = "give at least two [u, response] pairs, both increasing, e.g. [[0,0],[0.5,0.3],[1,1]]"
    if not isinstance(curve, list | tuple) or len(curve) < 2:
        raise ConfigError("curve", f"must be a list of [u, response] pairs, got {curve!r}", fix)
    points: list[tuple[float, float]] = []
    for i, pair in enumerate(curve):
        if not isinstance(pair, list | tuple) or len(pair) != 2:
            raise ConfigError(f"curve[{i}]", f"must be a pair [u, response], got {pair!r}", fix)
        points.append((number(f"curve[{i}]", pair[0]), number(f"curve[{i}]", pair[1])))
    for i in range(1, len(points)):
        if points[i][0] <= points[i - 1][0] or points[i][1] <= points[i - 1][1]:
            raise ConfigError(
                f"curve[{i}]",
                f"{points[i]} does not increase from {points[i - 1]} in both u and response",
                fix,
            )
    return tuple(points)


@dataclass(frozen=True)
class ServoConfig:
    """One servo: identity, calibration, limits and its map from articulatory parameters.

    The servo's drive ``u`` is ``sum(map[p] * params[p])``, passed through ``curve`` (a
    piecewise-linear response, points ``(u, u')`` with increasing ``u`` and ``u'``) if
    given. ``u = 0`` is ``neutral``; ``u = 1`` is full travel in the servo's positive sense
    (``max`` for ``direction = 1``, ``min`` for ``-1``); ``u = -1`` the opposite end. Goals
    saturate into ``[min, max]``.

    ``time_constant`` and ``delay`` (s) are the servo's measured lag, a first-order lag after
    a dead time (``talkinghead calibrate --lag``); the planner models the servo with them.
    Without ``time_constant`` it infers one from ``lead_time``.
    """

    name: str = setting(
        check=lambda v: isinstance(v, str) and v.isidentifier(),
        problem="must be an identifier like 'jaw', got {value!r}",
        fix="use letters, digits and underscores",
        allowed="an identifier",
        doc="the servo's name",
    )
    id: int = setting(kind=int, low=0, high=252, doc="its Dynamixel ID")
    model: str = setting(
        check=_known_model,
        problem="unknown model {value!r}",
        fix=f"use one of {', '.join(MODELS)}",
        coerce=_canonical,
        allowed="a name, an alias (XL430, AX12, MX-28AT) or a Model Number, any case",
        doc="the Dynamixel model (dynamixel/models.py), stored as its full name",
    )
    neutral: int = setting(kind=int, allowed=_POSITION, doc="ticks at rest (drive 0)")
    min: int = setting(kind=int, allowed=_POSITION, doc="lowest goal, ticks")
    max: int = setting(kind=int, allowed=_POSITION, doc="highest goal, ticks")
    direction: int = setting(
        1,
        choices=(1, -1),
        typename="int",
        problem="must be 1 or -1, got {value!r}",
        fix="set direction = 1 or -1",
        doc="1: drive 1 is max; -1: drive 1 is min",
    )
    velocity_limit: float = setting(
        3000.0,
        kind=float,
        positive=True,
        high=MAX_VELOCITY_LIMIT,
        doc="ticks/s; also written to the servo's own profile",
    )
    acceleration_limit: float = setting(
        50000.0,
        kind=float,
        positive=True,
        high=MAX_ACCELERATION_LIMIT,
        doc="ticks/s^2; also written to the servo's own profile",
    )
    lead_time: float = setting(
        0.0,
        kind=float,
        low=0.0,
        high=0.5,
        fix="use the servo's lag, typically 0.01..0.1 s",
        doc="seconds it is commanded ahead (say --plan off)",
    )
    map: Mapping[str, float] = setting(
        factory=dict,
        check=lambda v: isinstance(v, Mapping) and bool(v),
        problem="must be a non-empty table of parameter weights",
        fix="e.g. map = {{ jaw_rotation = 1.0 }}",  # a format string: braces doubled
        required=True,
        typename="table",
        allowed="{ parameter = weight, ... }, each weight -10..10",
        doc="articulatory and expression parameter weights (synthesis/types.py)",
    )
    curve: tuple[tuple[float, float], ...] | None = setting(
        None,
        optional=True,
        coerce=check_curve,
        typename="array of pairs",
        allowed="[[u, response], ...], both increasing",
        doc="a piecewise-linear response of the drive",
    )
    time_constant: float | None = setting(
        None,
        kind=float,
        low=0.0,
        high=0.5,
        fix=_LAG_FIX,
        optional=True,
        coerce=float,
        doc="the measured lag's time constant, s (calibrate --lag)",
    )
    delay: float = setting(
        0.0,
        kind=float,
        low=0.0,
        high=0.5,
        fix=_LAG_FIX,
        optional=True,
        coerce=float,
        typename="float",
        doc="the measured lag's dead time, s (calibrate --lag)",
    )

    def __post_init__(self) -> None:
        validate(self)
        self._check_positions()
        self._check_map()

    def _check_positions(self) -> None:
        lo, hi = MODELS[self.model].position_range
        for key in ("neutral", "min", "max"):
            value = getattr(self, key)
            if not lo <= value <= hi:
                raise ConfigError(
                    key,
                    f"{value} is outside the {self.model}'s position range {lo}..{hi}",
                    f"set {key} between {lo} and {hi}",
                )
        if not self.min <= self.neutral <= self.max or self.min == self.max:
            raise ConfigError(
                "neutral",
                f"need min <= neutral <= max and min < max, got "
                f"min={self.min} neutral={self.neutral} max={self.max}",
                "run 'talkinghead calibrate' or fix min/neutral/max",
            )

    def _check_map(self) -> None:
        for param, weight in self.map.items():
            if param not in PARAMETERS and param not in EXPRESSIONS:
                raise ConfigError(
                    f"map.{param}",
                    "not an articulatory or expression parameter",
                    f"use one of {', '.join(PARAMETERS + EXPRESSIONS)}",
                )
            number(f"map.{param}", weight, low=-10.0, high=10.0)
        object.__setattr__(self, "map", {p: float(w) for p, w in self.map.items()})

    @property
    def weights(self) -> tuple[float, ...]:
        """The map as a vector in :data:`synthesis.types.PARAMETERS` order."""
        return tuple(self.map.get(p, 0.0) for p in PARAMETERS)
