"""A head for the simulator: :class:`HeadConfig` (and its ``[sim]`` table) -> :class:`sim.SimSetup`,
and :func:`start_sim`, the simulator of a head started on a pty.

The simulator takes a typed setup and never reads a head file; this module, on the app
side, is the one place a head becomes one. Every problem is a
:class:`controller.config.ConfigError` naming the file, the key and the fix, the error
type of the rest of the head file.

What it reads: ``[bus] baudrate``; each servo's ``name``, ``id``, ``model`` and
``neutral`` (the horn's starting position); and the optional ``[sim]`` table, which the
controller keeps unread (schema in ``sim/README.md``)::

    [sim]                     seed, wire_timing, return_delay_time, ambient_c
    [sim.faults]              drop, corrupt, jitter_ms, unplug_at          (the whole bus)
    [sim.servos.NAME_OR_ID]   drop, corrupt, jitter_ms, stop_after, silent_at, silent_for,
                              stall_at, stall_for, overheat_at, overheat_rate, obstacle,
                              rest_position, initial_position, ambient_c, return_delay_time
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from controller.config import ConfigError, HeadConfig, load_head
from sim.errors import SetupError
from sim.faults import BUS_KEYS, SERVO_KEYS, BusFaults, FaultConfig, ServoFaults
from sim.setup import ServoSpec, SimSetup

if TYPE_CHECKING:
    from sim.pty_server import PtyServer

SIM_LATENCY_MS = 8.0
"""Receive allowance on the simulator's pty: no USB latency timer to wait for."""

SIM_KEYS = ("seed", "wire_timing", "return_delay_time", "ambient_c", "faults", "servos")
SERVO_EXTRA_KEYS = ("initial_position", "ambient_c", "return_delay_time")
_INTEGER_KEYS = ("stop_after", "return_delay_time", "seed")


def _table(data: Mapping[str, Any], key: str, where: str, source: str) -> Mapping[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, Mapping):
        raise ConfigError(
            f"{where}.{key}", f"must be a table, got {value!r}", f"write [{where}.{key}]", source
        )
    return value


def _numbers(
    table: Mapping[str, Any], allowed: tuple[str, ...], where: str, source: str
) -> dict[str, float | int]:
    """The table's settings, checked: known keys, finite numbers (whole where counted)."""
    out: dict[str, float | int] = {}
    for name, value in table.items():
        key = f"{where}.{name}"
        if name not in allowed:
            raise ConfigError(
                key, "unknown key", f"remove it or use one of {', '.join(allowed)}", source
            )
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            raise ConfigError(
                key, f"must be a finite number, got {value!r}", f"set {name} to a number", source
            )
        if name in _INTEGER_KEYS:
            if value != int(value):
                raise ConfigError(
                    key,
                    f"must be a whole number, got {value!r}",
                    f"set {name} = {int(value)}",
                    source,
                )
            out[name] = int(value)
        else:
            out[name] = float(value)
    return out


def _faults(
    cls: type[BusFaults] | type[ServoFaults],
    values: dict[str, float | int],
    where: str,
    source: str,
) -> Any:
    try:
        return cls(**values)  # type: ignore[arg-type]
    except SetupError as exc:
        raise ConfigError(f"{where}.{exc.key}", exc.problem, exc.fix, source) from None


def sim_setup(head: HeadConfig) -> SimSetup:
    """The simulated bus for ``head``: its servos, bus rate and ``[sim]`` table."""
    source = head.source
    sim = head.sim if isinstance(head.sim, Mapping) else {}
    for name in sim:
        if name not in SIM_KEYS:
            raise ConfigError(
                f"sim.{name}",
                "unknown key",
                f"remove it or use one of {', '.join(SIM_KEYS)}",
                source,
            )
    top = {k: v for k, v in sim.items() if k not in ("faults", "servos", "wire_timing")}
    general = _numbers(top, ("seed", "return_delay_time", "ambient_c"), "sim", source)
    wire_timing = sim.get("wire_timing", False)
    if not isinstance(wire_timing, bool):
        raise ConfigError(
            "sim.wire_timing",
            f"must be true or false, got {wire_timing!r}",
            "set wire_timing = true",
            source,
        )
    names = {servo.name: servo.id for servo in head.servos}
    per_servo: dict[int, Mapping[str, Any]] = {}
    for key, table in _table(sim, "servos", "sim", source).items():
        where = f"sim.servos.{key}"
        if not isinstance(table, Mapping):
            raise ConfigError(where, f"must be a table, got {table!r}", f"write [{where}]", source)
        dxl_id = names.get(key)
        if dxl_id is None and key.isdigit() and int(key) in names.values():
            dxl_id = int(key)
        if dxl_id is None:
            raise ConfigError(
                where, "names no servo", f"use a servo name ({', '.join(names)}) or an ID", source
            )
        per_servo[dxl_id] = table
    specs: list[ServoSpec] = []
    faults: dict[int, ServoFaults] = {}
    for index, servo in enumerate(head.servos):
        where = f"sim.servos.{servo.name}"
        settings = _numbers(
            per_servo.get(servo.id, {}), (*SERVO_KEYS, *SERVO_EXTRA_KEYS), where, source
        )
        extra = {k: settings.pop(k) for k in SERVO_EXTRA_KEYS if k in settings}
        if settings:
            faults[servo.id] = _faults(ServoFaults, settings, where, source)
        rdt = extra.get("return_delay_time", general.get("return_delay_time"))
        try:
            specs.append(
                ServoSpec(
                    servo.id,
                    servo.model,
                    servo.name,
                    float(extra.get("initial_position", servo.neutral)),
                    float(extra.get("ambient_c", general.get("ambient_c", 25.0))),
                    None if rdt is None else int(rdt),
                )
            )
        except SetupError as exc:
            prefix = where if exc.key == "return_delay_time" else f"servos[{index}]({servo.name})"
            raise ConfigError(f"{prefix}.{exc.key}", exc.problem, exc.fix, source) from None
    bus = _faults(
        BusFaults,
        _numbers(_table(sim, "faults", "sim", source), BUS_KEYS, "sim.faults", source),
        "sim.faults",
        source,
    )
    try:
        return SimSetup(
            tuple(specs),
            baudrate=head.bus.baudrate,
            wire_timing=wire_timing,
            seed=int(general.get("seed", 0)),
            faults=FaultConfig(bus, faults),
            source=source,
        )
    except SetupError as exc:
        key = {"baudrate": "bus.baudrate", "faults": "sim.servos"}.get(exc.key, exc.key)
        raise ConfigError(key, exc.problem, exc.fix, source) from None


def server_for_head(
    head: HeadConfig | str | Path | None = None,
    *,
    wire_timing: bool | None = None,
    faults: FaultConfig | None = None,
    seed: int | None = None,
    client_in_process: bool = True,
) -> PtyServer:
    """A simulator server for a head (a :class:`HeadConfig`, a head file, or None for the
    default head); ``wire_timing``, ``faults`` (laid over the head's, key by key) and
    ``seed`` override its ``[sim]`` table."""
    from sim.pty_server import PtyServer

    if not isinstance(head, HeadConfig):
        head = load_head(head)
    return PtyServer.from_setup(
        sim_setup(head),
        wire_timing=wire_timing,
        faults=faults,
        seed=seed,
        client_in_process=client_in_process,
    )


def start_sim(head: HeadConfig, options: dict[str, Any]) -> tuple[PtyServer, HeadConfig]:
    """Start the simulator for ``head`` (its servos and ``[sim]`` table: faults, wire timing;
    ``options`` as :func:`server_for_head` takes them).

    Returns the running server and the head re-pointed at its pty, with the receive
    allowance of a pty (no USB latency timer).
    """
    server = server_for_head(head, **options)
    path = server.start()
    latency = min(head.bus.latency_timer_ms, SIM_LATENCY_MS)
    return server, head.with_bus(port=path, latency_timer_ms=latency)
