"""Thin fakes at the boundaries the unit tests cannot cross for real.

``FakeClock`` stands in for ``time.monotonic``/``time.sleep`` so deadline logic is exact;
``RecordingBus`` stands in for the serial bus (a perfect servo: it is wherever it was last
told to go; ``silent`` servos time out every register transaction, each costing ``work`` on
the fake clock) so the map → safety → bus path and the exit policy's deadline logic can be
checked over many cases. The end-to-end tests use the real dynamixel-sdk on the
simulator's pty instead. ``FullDisk`` stands in for a file on a disk that fills up.
"""

from __future__ import annotations

import errno
import io
from collections.abc import Mapping, Sequence
from typing import Any

from controller.bus import Bus, FaultLog, ServoError, ServoState


class FakeClock:
    """A clock that only moves when slept on (or when told to)."""

    def __init__(self, start: float = 100.0) -> None:
        self.now = start

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += max(seconds, 0.0)


class RecordingBus(Bus):
    """Records every goal written; reports each servo at its last goal."""

    def __init__(
        self,
        names: Sequence[str],
        clock: FakeClock | None = None,
        work: float = 0.0,
        start: Mapping[str, int] | None = None,
    ) -> None:
        self._names = tuple(names)
        self.faults = FaultLog()
        self.clock = clock
        self.work = work  # seconds a frame's write + read takes, on the fake clock
        self.position = dict(start or {n: 2048 for n in names})
        self.sent: list[dict[str, int]] = []
        self.torque = {n: False for n in names}
        self.slow_frames: set[int] = set()
        self.registers: dict[str, dict[str, int]] = {n: {} for n in names}
        self.silent: set[str] = set()  # servos whose register transactions time out
        self.lost_names: list[str] = []
        self.transactions = 0

    @property
    def names(self) -> tuple[str, ...]:
        return self._names

    @property
    def active(self) -> tuple[str, ...]:
        return tuple(n for n in self._names if n not in self.lost_names)

    def connect(self) -> None:
        pass

    def mark_lost(self, name: str, reason: str) -> None:
        self.lost_names.append(name)

    def _register_call(self, name: str) -> None:
        self.transactions += 1
        if self.clock is not None:
            self.clock.now += self.work
        if name in self.silent:
            raise ServoError(name, "timeout", "fake: no reply")

    def read_register(
        self, name: str, register: str, *, retries: int | None = None, alert_ok: bool = False
    ) -> int:
        self._register_call(name)
        if register == "torque_enable":
            return int(self.torque[name])
        return self.registers[name].get(register, 0)

    def write_register(
        self,
        name: str,
        register: str,
        value: int,
        *,
        retries: int | None = None,
        alert_ok: bool = False,
    ) -> None:
        self._register_call(name)
        if register == "torque_enable":
            self.torque[name] = bool(value)
        self.registers[name][register] = int(value)

    def set_position_limits(self, name: str, low: int, high: int) -> bool:
        self.registers[name].update(min_position_limit=low, max_position_limit=high)
        return True

    def write_goals(self, goals: Mapping[str, int]) -> None:
        self.sent.append(dict(goals))
        self.position.update(goals)
        if self.clock is not None:
            extra = 0.05 if len(self.sent) in self.slow_frames else 0.0
            self.clock.now += self.work + extra

    def read_states(self) -> dict[str, ServoState]:
        return {n: ServoState(float(p), 0.0, 0.0) for n, p in self.position.items()}

    def set_torque(self, enabled: bool, names: Sequence[str] | None = None) -> None:
        for n in names or self._names:
            self.torque[n] = enabled

    def read_torque(self, names: Sequence[str] | None = None) -> dict[str, bool]:
        return {n: self.torque[n] for n in names or self._names}

    def ping(self, name: str, *, retries: int | None = None) -> int:
        return 1020

    def read_hardware_error(self, name: str) -> list[str]:
        return []

    def close(self, torque_off: bool | None = None) -> None:
        if torque_off:
            self.set_torque(False)


class FullDisk(io.RawIOBase):
    """Stands in for a file on a full disk: the first ``room`` bytes fit, then ENOSPC."""

    def __init__(self, room: int) -> None:
        self.room = room
        self.buffer = bytearray()

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def tell(self) -> int:
        return len(self.buffer)

    def seek(self, pos: int, whence: int = 0) -> int:
        return len(self.buffer) if whence else pos

    def write(self, data: Any) -> int:
        if len(self.buffer) + len(data) > self.room:
            raise OSError(errno.ENOSPC, "No space left on device")
        self.buffer += bytes(data)
        return len(data)
