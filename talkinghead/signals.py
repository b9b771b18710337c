"""SIGINT and SIGTERM around a ``say``: interrupt playback, never the shutdown.

While the head plays (and while the video renders), SIGTERM acts like Ctrl-C
(``KeyboardInterrupt``), so the exit policy still runs, and each signal is noted as well,
so one that a library swallows still stops the run. While the exit policy and the report
run, both signals are deferred: noted, not raised, so a second Ctrl-C cannot lose the
report or leave a servo half-way. The deferral lasts at most a stated deadline; a signal
after it interrupts as usual, so a hung shutdown can still be stopped. Signal handlers exist
only in the main thread; elsewhere (a service's worker thread) these are no-ops.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from types import FrameType
from typing import Any

SHUTDOWN_DEADLINE_S = 15.0
"""Longest a shutdown phase (exit policy, or writing the outputs' report) defers signals."""

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def interrupts_noted() -> Iterator[Deferred]:
    """Inside the block SIGINT and SIGTERM raise ``KeyboardInterrupt`` (SIGTERM like Ctrl-C,
    so the exit action still runs) and are noted in the yielded :class:`Deferred`: a library
    that swallows the exception (a bare ``except``) cannot lose the request to stop."""
    state = Deferred(0.0)
    if not _main_thread():
        yield state
        return

    def handler(sig: int, _frame: FrameType | None) -> None:
        state.received.append(signal.Signals(sig).name)
        raise KeyboardInterrupt

    old: dict[int, Any] = {s: signal.signal(s, handler) for s in _SIGNALS}
    try:
        yield state
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@dataclass
class Deferred:
    """What arrived while signals were deferred: names in order (``SIGINT``, ``SIGTERM``)."""

    deadline_s: float
    received: list[str] = field(default_factory=list)
    started: float = field(default_factory=time.monotonic)

    @property
    def interrupted(self) -> bool:
        """True if a signal arrived (the run should end as interrupted)."""
        return bool(self.received)


@contextlib.contextmanager
def signals_deferred(deadline_s: float = SHUTDOWN_DEADLINE_S) -> Iterator[Deferred]:
    """Inside the block SIGINT and SIGTERM are noted in the yielded :class:`Deferred`, not
    raised, for up to ``deadline_s`` seconds; after that they raise ``KeyboardInterrupt``."""
    state = Deferred(deadline_s)
    if not _main_thread():
        yield state
        return

    def handler(sig: int, _frame: FrameType | None) -> None:
        if time.monotonic() - state.started > state.deadline_s:
            raise KeyboardInterrupt  # the shutdown is overdue: let the user stop it
        state.received.append(signal.Signals(sig).name)

    old: dict[int, Any] = {s: signal.signal(s, handler) for s in _SIGNALS}
    try:
        yield state
    finally:
        for s, h in old.items():
            signal.signal(s, h)
