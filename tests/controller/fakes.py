"""Thin fakes at two boundaries the unit tests cannot cross for real.

``FakeClock`` stands in for ``time.monotonic``/``time.sleep`` so deadline logic is exact;
``RecordingBus`` stands in for the serial bus (a perfect servo: it is wherever it was last
told to go) so the map → safety → bus path can be checked over thousands of hypothesis
cases. The end-to-end tests use the real dynamixel-sdk on the simulator's pty instead.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from controller.bus import Bus, FaultLog, ServoState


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

    @property
    def names(self) -> tuple[str, ...]:
        return self._names

    @property
    def active(self) -> tuple[str, ...]:
        return self._names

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

    def ping(self, name: str) -> int:
        return 1020

    def read_hardware_error(self, name: str) -> list[str]:
        return []

    def close(self, torque_off: bool | None = None) -> None:
        if torque_off:
            self.set_torque(False)
