"""Per-servo telemetry of the live service: what ``GET /status`` and ``WS /live`` show.

Position and load come with every frame's read-back (the player's sync read); so does the
temperature where the read is a fast read through Indirect Data (X series). The hardware
error status, and the temperature where the read-back lacks it, cost a register read each,
so one of them is read per frame, round robin over the answering servos (every servo's
pair is fresh within 2 × servos frames, a quarter second for six servos at 50 Hz). Only the
motion thread touches the bus; readers get a copy under the lock.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from controller.bus import BusDisconnected, ServoError, ServoState
from controller.dynamixel import DynamixelBus


def _num(value: float | None) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)


class Telemetry:
    """The latest known state of each servo, by name."""

    def __init__(self, names: Sequence[str]) -> None:
        self.names = tuple(names)
        self._lock = threading.Lock()
        self._servos: dict[str, dict[str, Any]] = {n: self._blank() for n in self.names}
        self._turn = 0
        self._read_back_temperature: set[str] = set()  # their frames bring it

    @staticmethod
    def _blank() -> dict[str, Any]:
        return {
            "position": None,
            "goal": None,
            "velocity": None,
            "load": None,
            "temperature": None,
            "hardware_error": [],
            "answering": False,
            "lost": False,
        }

    def reset(self) -> None:
        """Forget everything (a new bring-up)."""
        with self._lock:
            self._servos = {n: self._blank() for n in self.names}

    def frame(
        self, goals: ArrayLike | None, states: Mapping[str, ServoState], lost: Sequence[str]
    ) -> None:
        """Record one frame: the goals sent (head order, or None) and the servos' answers."""
        row = None if goals is None else np.asarray(goals, dtype=np.float64)
        with self._lock:
            for i, name in enumerate(self.names):
                entry = self._servos[name]
                if row is not None:
                    entry["goal"] = _num(float(row[i]))
                state = states.get(name)
                entry["answering"] = state is not None
                entry["lost"] = name in lost
                if state is not None:
                    entry["position"] = _num(state.position)
                    entry["velocity"] = _num(state.velocity)
                    entry["load"] = _num(state.effort)
                    if state.temperature is not None:
                        entry["temperature"] = _num(state.temperature)
                        self._read_back_temperature.add(name)

    def poll(self, bus: DynamixelBus) -> None:
        """Read one slow register (temperature or hardware error) of one active servo.

        A servo that does not answer is left to the frame read-back to count; only a bus
        that is gone raises (:class:`BusDisconnected`).
        """
        active = bus.active
        if not active:
            return
        self._turn = (self._turn + 1) % (2 * len(active))
        name = active[self._turn // 2]
        try:
            if self._turn % 2 == 0 and name not in self._read_back_temperature:
                value: Any = bus.read_register(name, "present_temperature", alert_ok=True)
                key = "temperature"
            else:
                value = bus.read_hardware_error(name)
                key = "hardware_error"
        except BusDisconnected:
            raise
        except ServoError:
            return
        with self._lock:
            self._servos[name][key] = value

    def snapshot(self) -> dict[str, dict[str, Any]]:
        """A copy: ``{servo: {position, goal, velocity, load, temperature, hardware_error,
        answering, lost}}`` (ticks, ticks/s, load in [-1, 1], degrees C, error bit names)."""
        with self._lock:
            return {
                n: {**e, "hardware_error": list(e["hardware_error"])}
                for n, e in self._servos.items()
            }

    def bars(self) -> dict[str, list[Any]]:
        """Compact form for ``/live``: ``{servo: [position, goal, load, temperature, ok]}``."""
        with self._lock:
            return {
                n: [
                    e["position"],
                    e["goal"],
                    e["load"],
                    e["temperature"],
                    e["answering"] and not e["hardware_error"],
                ]
                for n, e in self._servos.items()
            }
