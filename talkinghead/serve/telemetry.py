"""Per-servo telemetry of the live service and the motion loop's health: what ``GET
/status`` and ``WS /live`` show.

Position and load come with every frame's read-back (the player's sync read); so does the
temperature where the read is a fast read through Indirect Data (X series). The hardware
error status, and the temperature where the read-back lacks it, cost a register read each,
so one of them is read per frame, round robin over the answering servos (every servo's
pair is fresh within 2 × servos frames, a quarter second for six servos at 50 Hz). Only the
motion thread touches the bus; readers get a copy under the lock.

:class:`LoopHealth` says whether the loop is degraded: over the last
:data:`HEALTH_WINDOW_S` seconds, the share of the replies the bus expected that failed (no
reply, or a damaged one: the reply ledger) and the share of frames skipped. A loop can
send every frame and still see a third of its servos' replies lost; the head then moves,
but its twin, its fault detection and its rejoins work on what comes back.
"""

from __future__ import annotations

import math
import threading
from collections import deque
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


HEALTH_WINDOW_S = 2.0
"""How far back the loop's health looks (seconds)."""

DEGRADED_FAILURE_RATE = 0.05
"""The loop is degraded while more than this share of the expected replies failed ..."""

DEGRADED_SKIP_RATE = 0.05
"""... or more than this share of the frames due were skipped, over the window."""

MIN_REPLIES = 20
"""A failure rate needs at least this many expected replies in the window to count."""


class LoopHealth:
    """The motion loop's recent reply failures and skipped frames (see the module docstring).

    :meth:`frame` is called by the motion thread after each frame (or each poll while the
    head holds) with the bus's cumulative counts; :meth:`snapshot` may be read from any
    thread. Degraded while the window's failure rate or skip rate is above its threshold;
    it clears by itself once the window no longer holds them (the bus recovered), also
    when no frame is played at all.
    """

    def __init__(
        self,
        window_s: float = HEALTH_WINDOW_S,
        failure_rate: float = DEGRADED_FAILURE_RATE,
        skip_rate: float = DEGRADED_SKIP_RATE,
    ) -> None:
        self.window_s = window_s
        self.failure_rate = failure_rate
        self.skip_rate = skip_rate
        self._lock = threading.Lock()
        # (t, replies expected, failed, frames sent, skipped, reads deferred), per frame
        self._rows: deque[tuple[float, int, int, int, int, int]] = deque()
        self._last: tuple[int, int, int] | None = None  # cumulative expected, failed, deferred
        self._since: float | None = None

    def reset(self) -> None:
        """Forget the counts (a new bring-up: a new bus and ledger)."""
        with self._lock:
            self._rows.clear()
            self._last = None
            self._since = None

    def frame(
        self, now: float, totals: Mapping[str, int], sent: int, skipped: int, deferred: int
    ) -> None:
        """One frame (``sent`` 1) or poll (0): the reply ledger's ``totals`` (cumulative),
        the frames ``skipped`` since the last call, the bus's cumulative reads ``deferred``."""
        expected = sum(int(v) for v in totals.values())
        failed = int(totals.get("no_reply", 0)) + int(totals.get("corrupt", 0))
        with self._lock:
            last = self._last or (expected, failed, deferred)
            self._last = (expected, failed, deferred)
            row = (now, expected - last[0], failed - last[1], sent, skipped, deferred - last[2])
            self._rows.append(row)
            self._trim(now)

    def _trim(self, now: float) -> None:
        while self._rows and self._rows[0][0] < now - self.window_s:
            self._rows.popleft()

    def snapshot(self, now: float) -> dict[str, Any]:
        """``{degraded, read_failure_rate, replies_expected, replies_failed, frames_sent,
        frames_skipped, reads_deferred, window_s, degraded_since}`` over the window ending
        at ``now`` (``degraded_since``: the clock time the current degraded spell began)."""
        with self._lock:
            self._trim(now)
            expected = sum(r[1] for r in self._rows)
            failed = sum(r[2] for r in self._rows)
            sent = sum(r[3] for r in self._rows)
            skipped = sum(r[4] for r in self._rows)
            deferred = sum(r[5] for r in self._rows)
            rate = failed / expected if expected else 0.0
            skip = skipped / (sent + skipped) if sent + skipped else 0.0
            degraded = (expected >= MIN_REPLIES and rate > self.failure_rate) or (
                skip > self.skip_rate
            )
            if degraded and self._since is None:
                self._since = now
            elif not degraded:
                self._since = None
            return {
                "degraded": degraded,
                "read_failure_rate": round(rate, 4),
                "replies_expected": expected,
                "replies_failed": failed,
                "frames_sent": sent,
                "frames_skipped": skipped,
                "reads_deferred": deferred,
                "window_s": self.window_s,
                "degraded_since": self._since,
            }
