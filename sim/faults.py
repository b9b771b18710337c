"""Fault injection: what can go wrong on the simulated bus, how it is configured, and counted.

Faults apply to the whole bus or to one servo, drawn from one seeded random generator so a
run can be repeated exactly. Every injected fault is counted (:class:`FaultCounter`) so a
test can compare what the client saw with what the simulator did.

Reply faults (bus-wide and per servo; a servo's rate combines with the bus's as two
independent chances):

- ``drop``: fraction of status packets never sent;
- ``corrupt``: fraction of status packets with one byte flipped (the client sees a bad CRC);
- ``jitter_ms``: each reply is delayed by a uniform random extra time in [0, jitter_ms].

Servo conditions:

- ``stop_after``: after this many packets addressed to it, the servo is dead: it neither
  acts on nor answers anything (counted as ``silenced`` packets);
- ``silent_at`` / ``silent_for``: from ``silent_at`` seconds after start, for ``silent_for``
  seconds (for good without it), the servo is dead in the same way (a loose connector),
  then hears and answers again as before (``silent_for`` alone does nothing);
- ``stall_at``: seconds after start, the horn jams where it is; a goal away from there
  saturates the motor and trips the overload error, which drops torque; with
  ``stall_for`` the jam clears that many seconds later (``stall_for`` alone does nothing);
- ``overheat_at`` / ``overheat_rate``: seconds after start, the temperature starts
  climbing by ``overheat_rate`` degC/s until the overheating error drops torque;
- ``obstacle``: a hard stop at this position (ticks) from the start;
- ``rest_position``: where the horn settles with torque off (gravity), ticks.

Bus condition: ``unplug_at``: seconds after start the whole bus goes away (the pty closes).

Command-line form (``--fault``, repeatable): ``KIND=VALUE`` for the bus, ``ID:KIND=VALUE``
for one servo, e.g. ``drop=0.1``, ``3:stop-after=200``, ``2:stall=1.5``,
``2:stall-for=1s``, ``3:silent-at=1s``, ``3:silent-for=2s``, ``jitter=2ms``,
``unplug=30s``. The head file's ``[sim]`` table has the same keys (see ``sim/README.md``).
"""

from __future__ import annotations

import math
import random
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import TypeVar

from sim.errors import SetupError

_F = TypeVar("_F", bound="ReplyFaults")

REPLY_KEYS = ("drop", "corrupt", "jitter_ms")
SERVO_KEYS = (
    *REPLY_KEYS,
    "stop_after",
    "silent_at",
    "silent_for",
    "stall_at",
    "stall_for",
    "overheat_at",
    "overheat_rate",
    "obstacle",
    "rest_position",
)
BUS_KEYS = (*REPLY_KEYS, "unplug_at")

# Command-line spellings -> keys (values with a unit suffix are converted).
_ALIASES = {
    "drop": "drop",
    "corrupt": "corrupt",
    "jitter": "jitter_ms",
    "jitter_ms": "jitter_ms",
    "stop_after": "stop_after",
    "stall": "stall_at",
    "stall_at": "stall_at",
    "stall_for": "stall_for",
    "silent_at": "silent_at",
    "silent": "silent_at",
    "silent_for": "silent_for",
    "overheat": "overheat_at",
    "overheat_at": "overheat_at",
    "overheat_rate": "overheat_rate",
    "obstacle": "obstacle",
    "rest": "rest_position",
    "rest_position": "rest_position",
    "unplug": "unplug_at",
    "unplug_at": "unplug_at",
}


def _finite(key: str, value: float | None) -> None:
    if value is not None and not math.isfinite(value):
        raise SetupError(key, f"{value!r} is not a finite number", f"give {key} a number")


def _fraction(key: str, value: float) -> float:
    _finite(key, value)
    if not 0.0 <= value <= 1.0:
        raise SetupError(key, f"{value!r} is not a fraction", f"set {key} between 0 and 1")
    return value


def _non_negative(key: str, value: float | None) -> None:
    _finite(key, value)
    if value is not None and not value >= 0.0:
        raise SetupError(key, f"{value!r} is negative", f"set {key} >= 0")


@dataclass(frozen=True)
class ReplyFaults:
    """Faults on the status packets of the bus or of one servo."""

    drop: float = 0.0
    corrupt: float = 0.0
    jitter_ms: float = 0.0

    def __post_init__(self) -> None:
        _fraction("drop", self.drop)
        _fraction("corrupt", self.corrupt)
        _non_negative("jitter_ms", self.jitter_ms)


@dataclass(frozen=True)
class ServoFaults(ReplyFaults):
    """Reply faults plus the conditions of one servo (see the module docstring)."""

    stop_after: int | None = None
    silent_at: float | None = None
    silent_for: float | None = None
    stall_at: float | None = None
    stall_for: float | None = None
    overheat_at: float | None = None
    overheat_rate: float = 2.0
    obstacle: float | None = None
    rest_position: float | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.stop_after is not None and self.stop_after < 0:
            raise SetupError("stop_after", f"{self.stop_after!r} is negative", "set it >= 0")
        _non_negative("stall_at", self.stall_at)
        _non_negative("stall_for", self.stall_for)
        _non_negative("silent_at", self.silent_at)
        _non_negative("silent_for", self.silent_for)
        _non_negative("overheat_at", self.overheat_at)
        _non_negative("overheat_rate", self.overheat_rate)
        _finite("obstacle", self.obstacle)
        _finite("rest_position", self.rest_position)


@dataclass(frozen=True)
class BusFaults(ReplyFaults):
    """Reply faults of the whole bus plus the unplug time."""

    unplug_at: float | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        _non_negative("unplug_at", self.unplug_at)


@dataclass(frozen=True)
class FaultConfig:
    """Every fault of one run: the bus's and each servo's (by ID)."""

    bus: BusFaults = field(default_factory=BusFaults)
    servos: Mapping[int, ServoFaults] = field(default_factory=dict)
    # The settings written out explicitly, as (servo ID or None for the bus, key): what
    # merged() lays over another config. Empty = every non-default setting counts.
    given: frozenset[tuple[int | None, str]] = frozenset()

    def for_servo(self, dxl_id: int) -> ServoFaults:
        """The faults of servo ``dxl_id`` (none configured = no faults)."""
        return self.servos.get(dxl_id, ServoFaults())

    def merged(self, other: FaultConfig) -> FaultConfig:
        """This config with ``other``'s settings laid over it, key by key.

        A setting of ``other`` counts if it was given explicitly (``--fault drop=0``
        turns a head file's drop off), or, for a config built in code, if it is not
        the default.
        """
        bus = _overlay(self.bus, other.bus, other._keys(None))
        servos = dict(self.servos)
        for dxl_id, faults in other.servos.items():
            base = servos.get(dxl_id, ServoFaults())
            servos[dxl_id] = _overlay(base, faults, other._keys(dxl_id))
        return FaultConfig(bus, servos, self.given | other.given)

    def _keys(self, target: int | None) -> frozenset[str] | None:
        if not self.given:
            return None
        return frozenset(key for where, key in self.given if where == target)

    @property
    def active(self) -> bool:
        """True if anything at all is configured."""
        return self.bus != BusFaults() or any(f != ServoFaults() for f in self.servos.values())


def _overlay(base: _F, top: _F, keys: frozenset[str] | None) -> _F:
    default = type(top)()
    changes = {
        f.name: getattr(top, f.name)
        for f in fields(top)
        if (
            f.name in keys if keys is not None else getattr(top, f.name) != getattr(default, f.name)
        )
    }
    return replace(base, **changes)


def _number(key: str, text: str) -> float:
    raw = text.strip().lower()
    scale = 1.0
    if key == "jitter_ms" and raw.endswith("ms"):
        raw = raw[:-2]
    elif key == "jitter_ms" and raw.endswith("s"):
        raw, scale = raw[:-1], 1000.0
    elif key.endswith(("_at", "_for")) and raw.endswith("ms"):
        raw, scale = raw[:-2], 0.001
    elif key.endswith(("_at", "_for")) and raw.endswith("s"):
        raw = raw[:-1]
    try:
        value = float(raw) * scale
    except ValueError:
        raise ValueError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{text!r} is not a finite number; give a real value")
    return value


def parse_fault_specs(specs: Sequence[str]) -> FaultConfig:
    """Build a :class:`FaultConfig` from ``--fault`` strings (``[ID:]KIND=VALUE``)."""
    bus: dict[str, float | int] = {}
    servos: dict[int, dict[str, float | int]] = {}
    for spec in specs:
        target, _, assignment = spec.rpartition(":") if ":" in spec else ("", "", spec)
        kind, eq, value = assignment.partition("=")
        key = _ALIASES.get(kind.strip().lower().replace("-", "_"))
        if not eq or key is None:
            kinds = ", ".join(sorted({k.replace("_", "-") for k in _ALIASES}))
            raise ValueError(f"bad fault {spec!r}: write [ID:]KIND=VALUE with KIND one of {kinds}")
        try:
            number: float | int = _number(key, value)
        except ValueError as exc:
            raise ValueError(f"bad fault {spec!r}: {exc}") from None
        if key == "stop_after":
            if number != int(number):
                raise ValueError(
                    f"bad fault {spec!r}: stop-after counts packets; give a whole number"
                )
            number = int(number)
        if target:
            try:
                dxl_id = int(target)
            except ValueError:
                raise ValueError(f"bad fault {spec!r}: {target!r} is not a servo ID") from None
            if key not in SERVO_KEYS:
                raise ValueError(f"bad fault {spec!r}: {kind} applies to the whole bus only")
            kind_class: type[ReplyFaults] = ServoFaults
            servos.setdefault(dxl_id, {})[key] = number
        else:
            if key not in BUS_KEYS:
                raise ValueError(f"bad fault {spec!r}: {kind} needs a servo, as ID:{assignment}")
            kind_class = BusFaults
            bus[key] = number
        try:
            kind_class(**{key: number})  # checks this one value, so the error names the spec
        except SetupError as exc:
            raise ValueError(f"bad fault {spec!r}: {exc.problem}; {exc.fix}") from None
    given: set[tuple[int | None, str]] = {(None, key) for key in bus}
    given.update((dxl_id, key) for dxl_id, kw in servos.items() for key in kw)
    return FaultConfig(
        BusFaults(**bus),
        {i: ServoFaults(**kw) for i, kw in servos.items()},  # type: ignore[arg-type]
        frozenset(given),
    )


REPLY_FAULT_KINDS = ("drop", "corrupt", "jitter", "silenced")
"""Faults counted per expected status packet (one each), per servo."""
FAULT_KINDS = (*REPLY_FAULT_KINDS, "stall", "overheat", "unplug")


class FaultCounter:
    """Counts of every fault injected, for the whole bus and per servo."""

    def __init__(self) -> None:
        self.total: Counter[str] = Counter()
        self.per_servo: dict[int, Counter[str]] = {}

    def count(self, kind: str, dxl_id: int | None = None, amount: int = 1) -> None:
        """Record ``amount`` injections of ``kind`` (on servo ``dxl_id`` if given)."""
        self.total[kind] += amount
        if dxl_id is not None:
            self.per_servo.setdefault(dxl_id, Counter())[kind] += amount

    def as_dict(self) -> dict[str, int]:
        """The bus-wide counts, every kind present (0 when none)."""
        out = {kind: int(self.total.get(kind, 0)) for kind in FAULT_KINDS}
        out.update({k: int(v) for k, v in self.total.items() if k not in out})
        return out


class ReplyInjector:
    """Applies drop / corrupt / jitter to status packets with a seeded generator."""

    def __init__(self, config: FaultConfig, seed: int, counter: FaultCounter) -> None:
        self.config = config
        self.counter = counter
        self._rng = random.Random(seed)

    def apply(self, dxl_id: int, servo: ReplyFaults, packet: bytes) -> tuple[bytes | None, float]:
        """``(packet or None if dropped, extra delay in seconds)`` for one reply."""
        bus = self.config.bus
        rng = self._rng
        drop = 1.0 - (1.0 - bus.drop) * (1.0 - servo.drop)
        if drop and rng.random() < drop:
            self.counter.count("drop", dxl_id)
            return None, 0.0
        corrupt = 1.0 - (1.0 - bus.corrupt) * (1.0 - servo.corrupt)
        if corrupt and rng.random() < corrupt:
            damaged = bytearray(packet)
            index = rng.randrange(len(damaged))
            damaged[index] ^= 1 << rng.randrange(8)
            packet = bytes(damaged)
            self.counter.count("corrupt", dxl_id)
        jitter = bus.jitter_ms + servo.jitter_ms
        delay = 0.0
        if jitter:
            delay = rng.uniform(0.0, jitter) / 1000.0
            self.counter.count("jitter", dxl_id)
        return packet, delay
