"""Clocks the simulated servos advance against: real time, or a clock tests step by hand."""

from __future__ import annotations

import threading
import time
from typing import Protocol


class Clock(Protocol):
    """A monotonic source of seconds."""

    def now(self) -> float:
        """Seconds on this clock (only differences matter)."""
        ...


class RealClock:
    """Wall-clock time (``time.monotonic``), what the pty server runs on."""

    def now(self) -> float:
        """Seconds since an arbitrary start."""
        return time.monotonic()


class SimClock:
    """A simulated clock: time moves only when :meth:`advance` is called."""

    def __init__(self, start: float = 0.0) -> None:
        self._now = float(start)
        self._lock = threading.Lock()

    def now(self) -> float:
        """The current simulated time in seconds."""
        with self._lock:
            return self._now

    def advance(self, seconds: float) -> float:
        """Move time forward by ``seconds`` (>= 0); returns the new time."""
        if not seconds >= 0.0:
            raise ValueError(f"a clock can only advance by seconds >= 0, got {seconds!r}")
        with self._lock:
            self._now += seconds
            return self._now
