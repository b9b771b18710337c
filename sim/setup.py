"""The simulator's typed setup: which servos, on which bus, with which faults.

:class:`SimSetup` is everything a simulated bus needs, validated on construction; the
simulator never reads a head file itself. The app side builds one from a head
(``talkinghead/stages/simulator.py``: HeadConfig and its ``[sim]`` table -> SimSetup);
``--servos ID:MODEL,...`` builds one here (:func:`setup_from_servo_list`).

One wire runs one protocol: a setup whose models speak different protocols (AX-12A in
Protocol 1.0 next to an XL430 in 2.0) is refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from sim.clock import Clock
from sim.errors import SetupError
from sim.faults import FaultConfig
from sim.models import get_model
from sim.servo import SimServo
from sim.servo1 import SimServo1
from sim.servo_base import SimServoBase

DEFAULT_BAUDRATE = 1_000_000

# Protocol number -> the simulated servo that speaks it.
SERVO_CLASSES: dict[int, type[SimServoBase]] = {2: SimServo, 1: SimServo1}


def new_servo(dxl_id: int, model: str, **kwargs: object) -> SimServoBase:
    """A simulated servo of ``model``: :class:`SimServo` (2.0) or :class:`SimServo1` (1.0)."""
    cls = SERVO_CLASSES[get_model(model).protocol]
    return cls(dxl_id, model, **kwargs)  # type: ignore[arg-type]


@dataclass(frozen=True)
class ServoSpec:
    """One servo to simulate; ``position`` None = the middle of the model's range."""

    id: int
    model: str
    name: str
    position: float | None = None
    ambient_c: float = 25.0
    return_delay_time: int | None = None

    def __post_init__(self) -> None:
        try:
            model = get_model(self.model)
        except ValueError as exc:
            raise SetupError("model", str(exc), "use one of the simulated models") from None
        top = model.wire.max_id
        if isinstance(self.id, bool) or not isinstance(self.id, int) or not 0 <= self.id <= top:
            raise SetupError("id", f"{self.id!r} is not a {model.name} ID", f"use 0..{top}")
        if self.return_delay_time is not None and not 0 <= self.return_delay_time <= 254:
            raise SetupError(
                "return_delay_time",
                f"{self.return_delay_time!r} is outside 0..254 (2 us units)",
                "use 0 (a tuned bus) to 254; 250 is the factory value",
            )


@dataclass(frozen=True)
class SimSetup:
    """Everything needed to start a simulated bus; :class:`SetupError` names a bad key.

    ``source`` says where it came from (a head file's path), for the statistics."""

    servos: tuple[ServoSpec, ...]
    baudrate: int = DEFAULT_BAUDRATE
    wire_timing: bool = False
    seed: int = 0
    faults: FaultConfig = field(default_factory=FaultConfig)
    source: str = "<memory>"

    def __post_init__(self) -> None:
        if not self.servos:
            raise SetupError("servos", "there are none", "give at least one servo to simulate")
        ids = [s.id for s in self.servos]
        duplicates = sorted({i for i in ids if ids.count(i) > 1})
        if duplicates:
            raise SetupError(
                "servos", f"IDs {duplicates} appear more than once", "give each servo its own ID"
            )
        unknown = sorted(set(self.faults.servos) - set(ids))
        if unknown:
            raise SetupError(
                "faults",
                f"a fault names servo ID {', '.join(map(str, unknown))}, which is not on the bus "
                f"(its IDs: {', '.join(map(str, sorted(ids)))})",
                "fix the ID or drop that fault",
            )
        protocols = {get_model(s.model).protocol: s for s in self.servos}
        if len(protocols) > 1:
            one, two = protocols[1], protocols[2]
            raise SetupError(
                "servos",
                f"servo {one.id} ({get_model(one.model).name}) speaks Protocol 1.0 and servo "
                f"{two.id} ({get_model(two.model).name}) Protocol 2.0, and one wire runs one "
                "protocol",
                "simulate them on two buses",
            )
        if isinstance(self.baudrate, bool) or not isinstance(self.baudrate, int):
            raise SetupError("baudrate", f"{self.baudrate!r} is not an integer", "give bits/s")
        for spec in self.servos:
            try:
                get_model(spec.model).baud_register(self.baudrate)
            except ValueError as exc:
                raise SetupError(
                    "baudrate", str(exc), "choose a rate every servo runs at"
                ) from None

    @property
    def protocol(self) -> int:
        """The protocol every servo on this bus speaks (1 or 2)."""
        return get_model(self.servos[0].model).protocol

    def with_overrides(
        self,
        *,
        wire_timing: bool | None = None,
        faults: FaultConfig | None = None,
        seed: int | None = None,
    ) -> SimSetup:
        """This setup with command-line settings laid over it (faults key by key).

        Checked again: a fault naming a servo that is not on the bus is refused, as
        ``--fault``'s error.
        """
        try:
            return self._replaced(wire_timing, faults, seed)
        except SetupError as exc:
            raise ValueError(f"--fault: {exc.problem}; {exc.fix}") from None

    def _replaced(
        self, wire_timing: bool | None, faults: FaultConfig | None, seed: int | None
    ) -> SimSetup:
        return replace(
            self,
            wire_timing=self.wire_timing if wire_timing is None else wire_timing,
            faults=self.faults if faults is None else self.faults.merged(faults),
            seed=self.seed if seed is None else seed,
        )

    def build_servos(self, clock: Clock | None = None) -> list[SimServoBase]:
        """Fresh simulated servos for this setup (faults attached)."""
        return [
            new_servo(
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
        try:
            specs.append(ServoSpec(dxl_id, model.strip(), f"servo{dxl_id}"))
        except SetupError as exc:
            raise ValueError(f"bad servo {item!r} in --servos: {exc.problem}; {exc.fix}") from None
    if not specs:
        raise ValueError("--servos is empty; write e.g. 1:XL430,2:XL330")
    return tuple(specs)


def setup_from_servo_list(
    text: str, *, baudrate: int = DEFAULT_BAUDRATE, faults: FaultConfig | None = None
) -> SimSetup:
    """A setup for ``--servos ID:MODEL,...`` (no head file); errors name ``--servos``."""
    try:
        return SimSetup(parse_servo_list(text), baudrate=baudrate, faults=faults or FaultConfig())
    except SetupError as exc:
        option = {"baudrate": "--baudrate", "faults": "--fault"}.get(exc.key, "--servos")
        raise ValueError(f"{option}: {exc.problem}; {exc.fix}") from None
