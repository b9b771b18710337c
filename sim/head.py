"""Build the simulated bus from a head file (TOML) or a ``--servos`` list.

The simulator reads only a subset of the head file, with ``tomllib`` (it never imports
controller code): ``[bus] baudrate``, each ``[[servos]]`` ``name``/``id``/``model`` (and
``neutral``, the horn's starting position), and its own optional ``[sim]`` table, whose
schema is documented in ``sim/README.md``. With no path it reads the default head that
ships with the controller package (``controller/heads/default.toml``).
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from sim.clock import Clock
from sim.faults import (
    BUS_KEYS,
    SERVO_KEYS,
    BusFaults,
    FaultConfig,
    ServoFaults,
    faults_from_table,
)
from sim.models import get_model
from sim.servo import SimServo

SIM_KEYS = ("seed", "wire_timing", "return_delay_time", "ambient_c", "faults", "servos")
SERVO_EXTRA_KEYS = ("initial_position", "ambient_c", "return_delay_time")
DEFAULT_BAUDRATE = 1_000_000


@dataclass(frozen=True)
class ServoSpec:
    """One servo to simulate."""

    id: int
    model: str
    name: str
    position: float = 2048.0
    ambient_c: float = 25.0
    return_delay_time: int | None = None

    def __post_init__(self) -> None:
        if not 0 <= self.id <= 252:
            raise ValueError(f"servo {self.name!r}: id must be 0..252, got {self.id}")
        get_model(self.model)  # raises ValueError naming the model and the known ones


@dataclass(frozen=True)
class SimSetup:
    """Everything needed to start a simulated bus."""

    servos: tuple[ServoSpec, ...]
    baudrate: int = DEFAULT_BAUDRATE
    wire_timing: bool = False
    seed: int = 0
    faults: FaultConfig = field(default_factory=FaultConfig)
    source: str = "<memory>"

    def __post_init__(self) -> None:
        if not self.servos:
            raise ValueError(f"{self.source}: no servos to simulate")
        ids = [s.id for s in self.servos]
        duplicates = sorted({i for i in ids if ids.count(i) > 1})
        if duplicates:
            raise ValueError(f"{self.source}: servo IDs {duplicates} appear more than once")
        unknown = sorted(set(self.faults.servos) - set(ids))
        if unknown:
            raise ValueError(f"{self.source}: faults name servo IDs {unknown}, not on the bus")

    def build_servos(self, clock: Clock | None = None) -> list[SimServo]:
        """Fresh :class:`SimServo` objects for this setup (faults attached)."""
        return [
            SimServo(
                spec.id,
                spec.model,
                name=spec.name,
                position=spec.position,
                clock=clock,
                baudrate=self.baudrate,
                return_delay_time=spec.return_delay_time,
                ambient_c=spec.ambient_c,
                faults=self.faults.for_servo(spec.id),
            )
            for spec in self.servos
        ]


def default_head_path() -> Path:
    """The default head file shipped in the controller package (heads/default.toml)."""
    return Path(str(resources.files("controller").joinpath("heads/default.toml")))


def load_setup(head: str | Path | Mapping[str, Any] | None = None) -> SimSetup:
    """Read a head file (a path, parsed TOML, or None for the default head)."""
    if head is None:
        head = default_head_path()
    if isinstance(head, Mapping):
        return setup_from_dict(head)
    path = Path(head)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ValueError(f"head file {str(path)!r} not found; give an existing .toml") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"head file {str(path)!r} is not valid TOML: {exc}") from None
    return setup_from_dict(data, str(path))


def load_servos_from_head(
    head: str | Path | Mapping[str, Any] | None = None, clock: Clock | None = None
) -> list[SimServo]:
    """The simulated servos of a head file, with the per-servo ``[sim]`` settings applied.

    Bus-wide settings (wire timing, bus faults, seed) are not carried by servos; use
    :meth:`sim.PtyServer.from_head` to get them too.
    """
    return load_setup(head).build_servos(clock)


def _table(data: Mapping[str, Any], key: str, source: str) -> Mapping[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, Mapping):
        raise ValueError(f"{source}: [{key}] must be a table")
    return value


def setup_from_dict(data: Mapping[str, Any], source: str = "<memory>") -> SimSetup:
    """Build a :class:`SimSetup` from parsed head-file TOML; errors name the key."""
    bus = _table(data, "bus", source)
    baudrate = bus.get("baudrate", DEFAULT_BAUDRATE)
    if isinstance(baudrate, bool) or not isinstance(baudrate, int) or baudrate <= 0:
        raise ValueError(f"{source}: [bus] baudrate must be a positive integer, got {baudrate!r}")
    sim = _table(data, "sim", source)
    unknown = sorted(set(sim) - set(SIM_KEYS))
    if unknown:
        raise ValueError(f"{source}: [sim] has unknown keys {unknown}; known: {list(SIM_KEYS)}")
    raw_servos = data.get("servos", [])
    if not isinstance(raw_servos, list) or not raw_servos:
        raise ValueError(f"{source}: needs at least one [[servos]] table with id and model")
    sim_servos = _table(sim, "servos", f"{source} [sim]")
    default_rdt = sim.get("return_delay_time")
    default_ambient = float(sim.get("ambient_c", 25.0))
    specs: list[ServoSpec] = []
    faults: dict[int, ServoFaults] = {}
    names: dict[str, int] = {}
    for index, entry in enumerate(raw_servos):
        where = f"{source}: [[servos]] #{index + 1}"
        if not isinstance(entry, Mapping) or "id" not in entry or "model" not in entry:
            raise ValueError(f"{where} needs an id and a model")
        dxl_id = entry["id"]
        if isinstance(dxl_id, bool) or not isinstance(dxl_id, int):
            raise ValueError(f"{where}: id must be an integer, got {dxl_id!r}")
        name = str(entry.get("name", f"servo{dxl_id}"))
        names[name] = dxl_id
        specs.append(
            ServoSpec(
                dxl_id,
                str(entry["model"]),
                name,
                float(entry.get("neutral", 2048)),
                default_ambient,
                default_rdt,
            )
        )
    by_id = {spec.id: spec for spec in specs}
    for key, table in sim_servos.items():
        where = f"[sim.servos.{key}]"
        if not isinstance(table, Mapping):
            raise ValueError(f"{source}: {where} must be a table")
        dxl_id = names.get(key)
        if dxl_id is None and key.isdigit() and int(key) in by_id:
            dxl_id = int(key)
        if dxl_id is None:
            raise ValueError(
                f"{source}: {where} names no servo; use a [[servos]] name "
                f"({', '.join(names)}) or an ID"
            )
        extra = {k: table[k] for k in SERVO_EXTRA_KEYS if k in table}
        for k, v in extra.items():
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ValueError(f"{source}: {where} {k} = {v!r}: must be a number")
        settings = faults_from_table(
            {k: v for k, v in table.items() if k not in SERVO_EXTRA_KEYS},
            f"sim.servos.{key}",
            SERVO_KEYS,
        )
        faults[dxl_id] = ServoFaults(**settings)  # type: ignore[arg-type]
        spec = by_id[dxl_id]
        by_id[dxl_id] = ServoSpec(
            spec.id,
            spec.model,
            spec.name,
            float(extra.get("initial_position", spec.position)),
            float(extra.get("ambient_c", spec.ambient_c)),
            int(extra["return_delay_time"])
            if "return_delay_time" in extra
            else spec.return_delay_time,
        )
    bus_faults = faults_from_table(_table(sim, "faults", f"{source} [sim]"), "sim.faults", BUS_KEYS)
    wire_timing = sim.get("wire_timing", False)
    if not isinstance(wire_timing, bool):
        raise ValueError(f"{source}: [sim] wire_timing must be true or false")
    seed = sim.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ValueError(f"{source}: [sim] seed must be an integer, got {seed!r}")
    return SimSetup(
        tuple(by_id[spec.id] for spec in specs),
        baudrate=baudrate,
        wire_timing=wire_timing,
        seed=seed,
        faults=FaultConfig(BusFaults(**bus_faults), faults),
        source=source,
    )


def parse_servo_list(text: str) -> tuple[ServoSpec, ...]:
    """``"1:XL430,2:XM430-W350-T"`` -> servo specs (ValueError naming a bad item)."""
    specs: list[ServoSpec] = []
    for item in (part.strip() for part in text.split(",")):
        if not item:
            continue
        ident, sep, model = item.partition(":")
        if not sep or not ident.strip().isdigit() or not model.strip():
            raise ValueError(f"bad servo {item!r} in --servos; write ID:MODEL, e.g. 1:XL430")
        dxl_id = int(ident)
        specs.append(ServoSpec(dxl_id, model.strip(), f"servo{dxl_id}"))
    if not specs:
        raise ValueError("--servos is empty; write e.g. 1:XL430,2:XL330")
    return tuple(specs)


def setup_from_servo_list(
    text: str, *, baudrate: int = DEFAULT_BAUDRATE, faults: FaultConfig | None = None
) -> SimSetup:
    """A setup for ``--servos ID:MODEL,...`` (no head file)."""
    return SimSetup(
        parse_servo_list(text),
        baudrate=baudrate,
        faults=faults or FaultConfig(),
        source="--servos",
    )
