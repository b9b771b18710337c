"""The head file: typed, validated dataclasses filled from TOML.

A head file (see ``controller/heads/default.toml``) has a ``[head]`` table, a ``[bus]`` table
and one ``[[servos]]`` table per servo, and optionally ``[idle]`` (life between sentences);
an optional ``[sim]`` table belongs to the simulator and is kept here unread. Any other
top-level table is refused (a misspelled ``[buss]`` would otherwise leave the defaults in
force). Every error is a :class:`ConfigError` naming the file, the key and the fix; every
number is checked against a stated range.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any, Literal, cast

from controller.calibration_data import Calibration
from controller.config_base import ConfigError, check_known, integer, number, read_toml
from controller.control_table import MODELS, canonical_model
from synthesis.types import EXPRESSIONS, PARAMETERS

__all__ = [
    "EXIT_ACTIONS",
    "SDK_BAUDRATES",
    "TOP_LEVEL_TABLES",
    "BusConfig",
    "ConfigError",
    "ExitAction",
    "HeadConfig",
    "ServoConfig",
    "default_head_path",
    "head_from_dict",
    "load_head",
]

ExitAction = Literal["hold", "neutral", "torque_off"]
EXIT_ACTIONS: tuple[str, ...] = ("hold", "neutral", "torque_off")

HardwareErrorAction = Literal["limp", "reboot"]
HARDWARE_ERROR_ACTIONS: tuple[str, ...] = ("limp", "reboot")
"""What a servo reporting a hardware error gets: left limp (lost for the run), or rebooted
after ``reboot_cooldown_s`` (Protocol 2.0 REBOOT; 1.0 has none, and writing Torque Limit(34)
back clears an overload alarm), its limits written again and its torque restored."""

PROTOCOLS: tuple[float, ...] = (1.0, 2.0)

TOP_LEVEL_TABLES: tuple[str, ...] = ("head", "bus", "servos", "idle", "sim")
"""The tables a head file may have (``[sim]`` is the simulator's)."""

SDK_BAUDRATES: tuple[int, ...] = (
    9600,
    19200,
    38400,
    57600,
    115200,
    230400,
    460800,
    500000,
    576000,
    921600,
    1000000,
    1152000,
    2000000,
    2500000,
    3000000,
    3500000,
    4000000,
)
"""Baud rates dynamixel-sdk's PortHandler accepts."""

MAX_LATENCY_TIMER_MS = 255.0
"""An FTDI adapter's latency timer is 1..255 ms; nothing needs a longer receive allowance."""

MAX_VELOCITY_LIMIT = 20_000.0
"""ticks/s (about 290 rpm): above every X-series no-load speed, below nonsense."""

MAX_ACCELERATION_LIMIT = 10_000_000.0
"""ticks/s^2."""

MIN_WATCHDOG_FRAMES = 5
"""A Bus Watchdog shorter than this many frame periods would trip on a late frame."""


@dataclass(frozen=True)
class BusConfig:
    """The serial bus: ``port`` is ``"sim"`` or a device path such as ``/dev/ttyUSB0``.

    ``latency_timer_ms`` is the receive allowance dynamixel-sdk adds to every packet
    timeout (16 ms suits an FTDI adapter at its default latency timer; a pty needs far
    less; at most 255). It bounds every bus call: one attempt waits at most the packet's
    wire time plus ``2 * latency_timer_ms + 2`` ms. ``retries`` is how many times a failed
    transaction is repeated; a servo that fails ``lost_after`` frames in a row is marked
    lost and skipped.

    ``protocol`` is 1.0 (AX-12A, AX-18A, MX-28) or 2.0 (X series, the PWM node): one wire
    runs one protocol, so every servo's model must speak it.

    Recovery (:mod:`controller.recovery`): a servo lost to silence is pinged every
    ``rejoin_interval_s`` (0: never) and rejoins when it answers; one with a hardware error
    is left limp, or with ``on_hardware_error = "reboot"`` rebooted ``reboot_cooldown_s``
    after the error, at most ``max_recoveries`` times a run. A servo rejoins at most
    ``max_rejoins_per_minute`` times in any 60 s; lost again past that, it stays lost.

    ``fast_read``: on a Protocol 2.0 bus of X-series servos, read the state with one
    FAST_SYNC_READ (or FAST_BULK_READ where the models' Indirect Data addresses differ) of
    position, velocity, load and temperature through Indirect Data; false: plain sync read.

    ``exit_deadline_s`` bounds the exit policy (``on_exit``/``on_fault``): each servo is
    retried until it confirms its torque state or the deadline passes. ``allow_degraded``
    lets the head run (exit status 0) when a servo cannot be set up; by default that is
    an error after the run.

    ``bus_watchdog_ms``: the X series' Bus Watchdog(98) (:mod:`controller.bus_watchdog`),
    written at connect and cleared at close: a servo that hears nothing from the controller
    this long stops where it is (0: off). A multiple of 20 ms, at most 2540, and at least
    :data:`MIN_WATCHDOG_FRAMES` frame periods (and 100 ms) so normal traffic never trips it.
    """

    port: str = "sim"
    baudrate: int = 1_000_000
    protocol: float = 2.0
    update_rate_hz: float = 50.0
    on_exit: ExitAction = "neutral"
    on_fault: ExitAction = "hold"
    latency_timer_ms: float = 16.0
    retries: int = 1
    lost_after: int = 3
    exit_deadline_s: float = 2.0
    allow_degraded: bool = False
    on_hardware_error: HardwareErrorAction = "limp"
    reboot_cooldown_s: float = 2.0
    max_recoveries: int = 3
    rejoin_interval_s: float = 0.5
    max_rejoins_per_minute: int = 5
    fast_read: bool = True
    bus_watchdog_ms: int = 500

    def __post_init__(self) -> None:
        if not isinstance(self.port, str) or not self.port:
            raise ConfigError(
                "port",
                f"must be 'sim' or a device path, got {self.port!r}",
                'set port = "sim" or port = "/dev/ttyUSB0"',
            )
        if integer("baudrate", self.baudrate) not in SDK_BAUDRATES:
            raise ConfigError(
                "baudrate",
                f"{self.baudrate} is not a rate dynamixel-sdk accepts",
                f"use one of {', '.join(map(str, SDK_BAUDRATES))}",
            )
        if isinstance(self.protocol, bool) or self.protocol not in PROTOCOLS:
            raise ConfigError(
                "protocol",
                f"Protocol 1.0 and 2.0 are supported, got {self.protocol!r}",
                "set protocol = 2.0 (X series) or protocol = 1.0 (AX-12A, AX-18A, MX-28)",
            )
        object.__setattr__(self, "protocol", float(self.protocol))
        number(
            "update_rate_hz",
            self.update_rate_hz,
            low=1.0,
            high=1000.0,
            fix="use 10 to 200 (50 is the default)",
        )
        for key in ("on_exit", "on_fault"):
            if getattr(self, key) not in EXIT_ACTIONS:
                raise ConfigError(
                    key,
                    f"unknown action {getattr(self, key)!r}",
                    f"use one of {', '.join(EXIT_ACTIONS)}",
                )
        number(
            "latency_timer_ms",
            self.latency_timer_ms,
            low=0.0,
            high=MAX_LATENCY_TIMER_MS,
            fix="use the adapter's latency timer: 16 for an FTDI default, 1 after tuning it",
        )
        integer("retries", self.retries, low=0, high=10)
        integer("lost_after", self.lost_after, low=1, high=1000)
        number("exit_deadline_s", self.exit_deadline_s, low=0.1, high=30.0)
        if not isinstance(self.allow_degraded, bool):
            raise ConfigError(
                "allow_degraded",
                f"must be true or false, got {self.allow_degraded!r}",
                "set allow_degraded = true to let the head run without a servo that fails setup",
            )
        if self.on_hardware_error not in HARDWARE_ERROR_ACTIONS:
            raise ConfigError(
                "on_hardware_error",
                f"unknown action {self.on_hardware_error!r}",
                f"use one of {', '.join(HARDWARE_ERROR_ACTIONS)}",
            )
        number(
            "reboot_cooldown_s",
            self.reboot_cooldown_s,
            low=0.0,
            high=600.0,
            fix="give the servo time to cool: 1 to 30 s",
        )
        integer("max_recoveries", self.max_recoveries, low=0, high=100)
        integer("max_rejoins_per_minute", self.max_rejoins_per_minute, low=0, high=1000)
        if not isinstance(self.fast_read, bool):
            raise ConfigError(
                "fast_read",
                f"must be true or false, got {self.fast_read!r}",
                "set fast_read = false to read the servos by plain sync read",
            )
        number(
            "rejoin_interval_s",
            self.rejoin_interval_s,
            low=0.0,
            high=60.0,
            fix="ping a lost servo every 0.2 to 2 s (0: never)",
        )
        self._check_watchdog()

    def _check_watchdog(self) -> None:
        fix = "use 0 (off) or a multiple of 20 ms from 100 to 2540 (500 is the default)"
        value = integer("bus_watchdog_ms", self.bus_watchdog_ms, low=0, high=2540)
        if value % 20:
            raise ConfigError("bus_watchdog_ms", f"{value} is not in 20 ms steps", fix)
        shortest = max(100.0, MIN_WATCHDOG_FRAMES * 1000.0 / self.update_rate_hz)
        if 0 < value < shortest:
            raise ConfigError(
                "bus_watchdog_ms",
                f"{value} ms would trip between frames at {self.update_rate_hz:g} Hz "
                f"(at least {shortest:g} ms)",
                fix,
            )

    @property
    def protocol_number(self) -> int:
        """1 or 2."""
        return int(self.protocol)

    @property
    def period(self) -> float:
        """Seconds between servo frames."""
        return 1.0 / self.update_rate_hz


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

    name: str
    id: int
    model: str
    neutral: int
    min: int
    max: int
    direction: int = 1
    velocity_limit: float = 3000.0
    acceleration_limit: float = 50000.0
    lead_time: float = 0.0
    map: Mapping[str, float] = field(default_factory=dict)
    curve: tuple[tuple[float, float], ...] | None = None
    time_constant: float | None = None
    delay: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ConfigError(
                "name",
                f"must be an identifier like 'jaw', got {self.name!r}",
                "use letters, digits and underscores",
            )
        integer("id", self.id, low=0, high=252)
        # An alias ("XL430") or another case is stored as the canonical name, so every
        # MODELS[servo.model] downstream holds.
        model = canonical_model(self.model) if isinstance(self.model, str) else None
        if model is None:
            raise ConfigError(
                "model", f"unknown model {self.model!r}", f"use one of {', '.join(MODELS)}"
            )
        object.__setattr__(self, "model", model)
        lo, hi = MODELS[self.model].position_range
        for key in ("neutral", "min", "max"):
            value = integer(key, getattr(self, key))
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
        if self.direction not in (1, -1):
            raise ConfigError(
                "direction", f"must be 1 or -1, got {self.direction!r}", "set direction = 1 or -1"
            )
        number("velocity_limit", self.velocity_limit, positive=True, high=MAX_VELOCITY_LIMIT)
        number(
            "acceleration_limit",
            self.acceleration_limit,
            positive=True,
            high=MAX_ACCELERATION_LIMIT,
        )
        number(
            "lead_time",
            self.lead_time,
            low=0.0,
            high=0.5,
            fix="use the servo's lag, typically 0.01..0.1 s",
        )
        for key in ("time_constant", "delay"):
            value = getattr(self, key)
            if value is None:
                continue
            number(
                key,
                value,
                low=0.0,
                high=0.5,
                fix="measure it with 'talkinghead calibrate --lag' (typically 0.001..0.1 s)",
            )
            object.__setattr__(self, key, float(value))
        if not isinstance(self.map, Mapping) or not self.map:
            raise ConfigError(
                "map",
                "must be a non-empty table of parameter weights",
                "e.g. map = { jaw_rotation = 1.0 }",
            )
        for param, weight in self.map.items():
            if param not in PARAMETERS and param not in EXPRESSIONS:
                raise ConfigError(
                    f"map.{param}",
                    "not an articulatory or expression parameter",
                    f"use one of {', '.join(PARAMETERS + EXPRESSIONS)}",
                )
            number(f"map.{param}", weight, low=-10.0, high=10.0)
        object.__setattr__(self, "map", {p: float(w) for p, w in self.map.items()})
        if self.curve is not None:
            object.__setattr__(self, "curve", _check_curve(self.curve))

    @property
    def weights(self) -> tuple[float, ...]:
        """The map as a vector in :data:`synthesis.types.PARAMETERS` order."""
        return tuple(self.map.get(p, 0.0) for p in PARAMETERS)


def _check_curve(curve: object) -> tuple[tuple[float, float], ...]:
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
class IdleConfig:
    """Life between sentences (the head file's optional ``[idle]`` table).

    Amplitudes are in the normalized parameter units of :mod:`synthesis.types`: breathing
    moves ``jaw_rotation`` between 0 and ``jaw`` and ``lip_protrusion`` by ``+-lips`` with
    the lips closed (``lip_opening`` stays 0); ``blink_rate_hz`` blinks a second, each
    ``blink_s`` long; the gaze jumps to a new point within ``+-gaze`` every
    ``gaze_interval_s`` on average. ``fade_s`` fades the breathing in after speech. ``seed``
    makes the motion repeat exactly. ``enabled = false`` (or ``serve --idle off``) holds rest.
    """

    enabled: bool = True
    breathing_hz: float = 0.25
    jaw: float = 0.04
    lips: float = 0.05
    blink_rate_hz: float = 0.25
    blink_s: float = 0.2
    gaze: float = 0.4
    gaze_interval_s: float = 2.5
    fade_s: float = 1.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ConfigError(
                "enabled", f"must be true or false, got {self.enabled!r}", "enabled = true"
            )
        integer("seed", self.seed)
        rate = number("breathing_hz", self.breathing_hz, positive=True)
        if rate > 2.0:
            raise ConfigError(
                "breathing_hz", f"{rate} Hz is no breathing", "use 0.1 .. 0.5 (0.25 default)"
            )
        for key in ("jaw", "lips", "gaze"):
            value = number(key, getattr(self, key), low=0.0)
            if value > 1.0:
                raise ConfigError(key, f"{value} is over the full range 1", f"set {key} <= 1")
        number("blink_rate_hz", self.blink_rate_hz, low=0.0)
        blink = number("blink_s", self.blink_s, positive=True)
        gaze_every = number("gaze_interval_s", self.gaze_interval_s, positive=True)
        if self.blink_rate_hz * blink >= 0.5 or blink > 1.0:
            raise ConfigError(
                "blink_s",
                f"blinks of {blink} s at {self.blink_rate_hz} a second leave the eyes shut",
                "use blink_s about 0.2 and blink_rate_hz under 1",
            )
        if gaze_every < 0.2:
            raise ConfigError("gaze_interval_s", f"{gaze_every} s is too restless", "use 1 .. 5 s")
        number("fade_s", self.fade_s, low=0.0, high=60.0)


@dataclass(frozen=True)
class HeadConfig:
    """A whole head: its name, its bus and its servos (names and IDs unique)."""

    name: str
    bus: BusConfig
    servos: tuple[ServoConfig, ...]
    source: str = "<memory>"
    calibration: str | None = None
    sim: Mapping[str, Any] = field(default_factory=dict)
    idle: IdleConfig = field(default_factory=lambda: IdleConfig())

    def __post_init__(self) -> None:
        if not self.servos:
            raise ConfigError("servos", "no servos", "add at least one [[servos]] table")
        protocol = self.bus.protocol_number
        for i, servo in enumerate(self.servos):
            if MODELS[servo.model].protocol != protocol:
                other = [n for n, m in MODELS.items() if m.protocol == protocol]
                raise ConfigError(
                    f"servos[{i}]({servo.name}).model",
                    f"{servo.model} speaks Protocol {MODELS[servo.model].protocol}.0 and the "
                    f"bus runs Protocol {protocol}.0 (one wire runs one protocol)",
                    f"set [bus] protocol = {MODELS[servo.model].protocol}.0, or use a model "
                    f"of Protocol {protocol}.0: {', '.join(other)}",
                )
        for attr in ("name", "id"):
            seen: dict[object, int] = {}
            for i, servo in enumerate(self.servos):
                value = getattr(servo, attr)
                if value in seen:
                    raise ConfigError(
                        f"servos[{i}].{attr}",
                        f"{value!r} is also servo {seen[value]}'s",
                        f"give each servo its own {attr}",
                    )
                seen[value] = i

    def servo(self, name: str) -> ServoConfig:
        """The servo called ``name``."""
        for servo in self.servos:
            if servo.name == name:
                return servo
        raise ValueError(f"head {self.name!r} has no servo {name!r}; it has {self.names}")

    @property
    def names(self) -> tuple[str, ...]:
        """Servo names in file order."""
        return tuple(s.name for s in self.servos)

    def with_port(self, port: str) -> HeadConfig:
        """A copy whose bus uses ``port``."""
        return self.with_bus(port=port)

    def with_bus(self, **changes: Any) -> HeadConfig:
        """A copy with bus settings changed (validated again)."""
        try:
            return replace(self, bus=replace(self.bus, **changes))
        except ConfigError as exc:
            raise exc.at(self.source, "bus") from None


_SERVO_KEYS = {f for f in ServoConfig.__dataclass_fields__}
_BUS_KEYS = {f for f in BusConfig.__dataclass_fields__}
_IDLE_KEYS = {f for f in IdleConfig.__dataclass_fields__}


def _table(data: Mapping[str, Any], key: str) -> dict[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise ConfigError(key, f"must be a table, got {value!r}", f"write it as [{key}]")
    return value


def head_from_dict(data: Mapping[str, Any], source: str = "<memory>") -> HeadConfig:
    """Build a :class:`HeadConfig` from parsed TOML; errors name ``source`` and the key."""
    try:
        check_known(data, TOP_LEVEL_TABLES, "", "table")
        head = _table(data, "head")
        check_known(head, {"name", "calibration"}, "head", "key")
        bus_table = _table(data, "bus")
        check_known(bus_table, _BUS_KEYS, "bus", "key")
    except ConfigError as exc:
        raise exc.at(source) from None
    try:
        bus = BusConfig(**bus_table)
    except ConfigError as exc:
        raise exc.at(source, "bus") from None
    raw_servos = data.get("servos")
    if not isinstance(raw_servos, list) or not raw_servos:
        raise ConfigError("servos", "missing or empty", "add [[servos]] tables", source)
    servos = []
    for i, raw in enumerate(raw_servos):
        prefix = f"servos[{i}]"
        try:
            if not isinstance(raw, dict):
                raise ConfigError("", f"must be a table, got {raw!r}", "write it as [[servos]]")
            check_known(raw, _SERVO_KEYS, "", "key")
            missing = [
                k for k in ("name", "id", "model", "neutral", "min", "max", "map") if k not in raw
            ]
            if missing:
                raise ConfigError(missing[0], "is missing", f"add {missing[0]} = ... to this servo")
            values = dict(raw)
            if "curve" in values:
                values["curve"] = _check_curve(values["curve"])
            servos.append(ServoConfig(**values))
        except ConfigError as exc:
            name = raw.get("name") if isinstance(raw, dict) else None
            label = f"{prefix}({name})" if isinstance(name, str) else prefix
            raise exc.at(source, label) from None
    name = head.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise ConfigError(
            "head.name", f"must be a string, got {name!r}", 'name = "my-head"', source
        )
    calibration = head.get("calibration")
    if calibration is not None and not isinstance(calibration, str):
        raise ConfigError(
            "head.calibration",
            f"must be a path, got {calibration!r}",
            'calibration = "my-head.calibration.toml"',
            source,
        )
    sim = data.get("sim", {})
    try:
        idle_table = _table(data, "idle")
        check_known(idle_table, _IDLE_KEYS, "idle", "key")
        idle = IdleConfig(**idle_table)
    except ConfigError as exc:
        raise exc.at(source, "" if exc.key.startswith("idle") else "idle") from None
    try:
        return HeadConfig(name, bus, tuple(servos), source, calibration, cast(dict, sim), idle)
    except ConfigError as exc:
        raise exc.at(source) from None


def default_head_path() -> Path:
    """The default head file shipped with the package."""
    return Path(str(resources.files("controller") / "heads" / "default.toml"))


def load_head(path: str | Path | None = None, *, apply_calibration: bool = True) -> HeadConfig:
    """Read and validate a head file (``None``: the default head).

    If the head names a calibration file (``[head] calibration``, relative to the head
    file) and ``apply_calibration`` is true, its limits replace the head file's.
    """
    p = default_head_path() if path is None else Path(path)
    data = read_toml(p, "head file", "pass an existing file to --head")
    head = head_from_dict(data, str(p))
    if apply_calibration and head.calibration:
        cal_path = Path(head.calibration)
        if not cal_path.is_absolute():
            cal_path = p.parent / cal_path
        try:
            head = Calibration.load(cal_path).apply(head)
        except ConfigError as exc:
            raise exc.at(exc.source or str(cal_path)) from None
    return head
