"""The small bus interface the rest of the controller talks to (named servos, ticks, seconds).

Only :mod:`controller.dynamixel` implements it over dynamixel-sdk; tests may implement it
with a recording fake. Faults are exceptions from this module: a single servo's trouble is
a :class:`ServoError` (the caller skips that servo), the bus itself going away is
:class:`BusDisconnected` (the caller stops).
"""

from __future__ import annotations

import abc
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field


class BusError(RuntimeError):
    """A bus failure; ``kind`` is the fault's name in reports."""

    kind = "bus_error"


class BusDisconnected(BusError):
    """The port is gone (adapter unplugged, pty closed) or no servo answers any more."""

    kind = "bus_disconnected"


class ServoError(BusError):
    """One servo failed a transaction after its retries; ``kind`` says how."""

    def __init__(self, servo: str, kind: str, message: str) -> None:
        super().__init__(f"servo {servo}: {message}")
        self.servo = servo
        self.kind = kind


@dataclass(frozen=True)
class ServoState:
    """What one servo reported: position in ticks, velocity in ticks/s, effort in [-1, 1]."""

    position: float
    velocity: float
    effort: float


@dataclass(frozen=True)
class FoundServo:
    """One servo answering a scan."""

    id: int
    baudrate: int
    model_number: int
    model: str
    firmware: int


@dataclass
class FaultLog:
    """Every fault seen on the bus: counts by kind, and the events in order (capped)."""

    counts: dict[str, int] = field(default_factory=dict)
    events: list[dict[str, object]] = field(default_factory=list)
    max_events: int = 200

    def add(self, kind: str, servo: str | None, message: str, t: float | None = None) -> None:
        """Count one fault of ``kind`` (on ``servo``, if one), with a message."""
        self.counts[kind] = self.counts.get(kind, 0) + 1
        if len(self.events) < self.max_events:
            self.events.append({"kind": kind, "servo": servo, "message": message, "t": t})


class Bus(abc.ABC):
    """A servo bus with named servos. ``close()`` leaves torque off unless told otherwise."""

    faults: FaultLog

    @property
    @abc.abstractmethod
    def names(self) -> tuple[str, ...]:
        """All servo names of the head, in head order."""

    @property
    @abc.abstractmethod
    def active(self) -> tuple[str, ...]:
        """The servos still in use (not lost), in head order."""

    @abc.abstractmethod
    def write_goals(self, goals: Mapping[str, int]) -> None:
        """Sync-write goal positions (ticks) of the given active servos."""

    @abc.abstractmethod
    def read_states(self) -> dict[str, ServoState]:
        """Sync-read position, velocity and effort of the active servos that answered."""

    @abc.abstractmethod
    def set_torque(self, enabled: bool, names: Sequence[str] | None = None) -> None:
        """Torque on or off for ``names`` (default: every active servo)."""

    @abc.abstractmethod
    def read_torque(self, names: Sequence[str] | None = None) -> dict[str, bool]:
        """Torque Enable of the servos that answered."""

    @abc.abstractmethod
    def ping(self, name: str) -> int:
        """The model number of servo ``name``; raises :class:`ServoError` if it is silent."""

    @abc.abstractmethod
    def read_hardware_error(self, name: str) -> list[str]:
        """Names of the hardware error bits servo ``name`` reports (empty: healthy)."""

    @abc.abstractmethod
    def close(self, torque_off: bool | None = None) -> None:
        """Close the port; ``torque_off`` overrides the bus's configured choice."""

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
