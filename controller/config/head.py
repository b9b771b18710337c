"""The head file: typed, validated dataclasses filled from TOML.

A head file (see ``controller/heads/default.toml``) has a ``[head]`` table, a ``[bus]`` table
and one ``[[servos]]`` table per servo, and optionally ``[idle]`` (life between sentences);
an optional ``[sim]`` table belongs to the simulator and is kept here unread. Any other
top-level table is refused (a misspelled ``[buss]`` would otherwise leave the defaults in
force). Every error is a :class:`ConfigError` naming the file, the key and the fix; every
number is checked against a stated range (the fields' metadata, :mod:`.fields`). The keys a
table knows, and those it must give, come from its dataclass.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any, cast

from controller.config.base import ConfigError, check_known, read_toml
from controller.config.bus import BusConfig
from controller.config.fields import required_keys
from controller.config.idle import IdleConfig
from controller.config.servo import ServoConfig, check_curve
from controller.control_table import MODELS

TOP_LEVEL_TABLES: tuple[str, ...] = ("head", "bus", "servos", "idle", "sim")
"""The tables a head file may have (``[sim]`` is the simulator's)."""

HEAD_KEYS: tuple[str, ...] = ("name", "calibration")
"""The keys of the ``[head]`` table."""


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


def _table(data: Mapping[str, Any], key: str) -> dict[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise ConfigError(key, f"must be a table, got {value!r}", f"write it as [{key}]")
    return value


def _keys(cls: type) -> set[str]:
    return {f.name for f in fields(cls)}


def _servo(raw: object) -> ServoConfig:
    if not isinstance(raw, dict):
        raise ConfigError("", f"must be a table, got {raw!r}", "write it as [[servos]]")
    check_known(raw, _keys(ServoConfig), "", "key")
    missing = [k for k in required_keys(ServoConfig) if k not in raw]
    if missing:
        raise ConfigError(missing[0], "is missing", f"add {missing[0]} = ... to this servo")
    values = dict(raw)
    if "curve" in values:  # a bad curve is named before the keys checked after it
        values["curve"] = check_curve(values["curve"])
    return ServoConfig(**values)


def _servos(data: Mapping[str, Any], source: str) -> tuple[ServoConfig, ...]:
    raw_servos = data.get("servos")
    if not isinstance(raw_servos, list) or not raw_servos:
        raise ConfigError("servos", "missing or empty", "add [[servos]] tables", source)
    servos = []
    for i, raw in enumerate(raw_servos):
        try:
            servos.append(_servo(raw))
        except ConfigError as exc:
            name = raw.get("name") if isinstance(raw, dict) else None
            label = f"servos[{i}]({name})" if isinstance(name, str) else f"servos[{i}]"
            raise exc.at(source, label) from None
    return tuple(servos)


def _head_table(head: Mapping[str, Any], source: str) -> tuple[str, str | None]:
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
    return name, calibration


def head_from_dict(data: Mapping[str, Any], source: str = "<memory>") -> HeadConfig:
    """Build a :class:`HeadConfig` from parsed TOML; errors name ``source`` and the key."""
    try:
        check_known(data, TOP_LEVEL_TABLES, "", "table")
        head = _table(data, "head")
        check_known(head, HEAD_KEYS, "head", "key")
        bus_table = _table(data, "bus")
        check_known(bus_table, _keys(BusConfig), "bus", "key")
    except ConfigError as exc:
        raise exc.at(source) from None
    try:
        bus = BusConfig(**bus_table)
    except ConfigError as exc:
        raise exc.at(source, "bus") from None
    servos = _servos(data, source)
    name, calibration = _head_table(head, source)
    sim = data.get("sim", {})
    try:
        idle_table = _table(data, "idle")
        check_known(idle_table, _keys(IdleConfig), "idle", "key")
        idle = IdleConfig(**idle_table)
    except ConfigError as exc:
        raise exc.at(source, "" if exc.key.startswith("idle") else "idle") from None
    try:
        return HeadConfig(name, bus, servos, source, calibration, cast(dict, sim), idle)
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
    # Imported here: the calibration file's reader imports controller.config.base, so a
    # top-level import would make the two packages import each other.
    from controller.calibration_data import Calibration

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
