"""Counter snapshots: what the bus and the limiter counted over one window of a run.

``say`` counts from the session's opening until after its exit policy (one snapshot at
the end: the counters start at zero with the bus); the service counts each utterance from
its start to its end, on a bus that lives on::

    start = Counters.take(session.limiter, session.bus)
    ...  # the utterance plays
    window = Counters.take(session.limiter, session.bus).since(start)

A snapshot copies what it reads, so later frames do not change it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controller.bus import FaultLog
from controller.dxl import DynamixelBus
from controller.safety import CLAMP_KINDS, SafetyLimiter


@dataclass(frozen=True)
class Counters:
    """The counts of one limiter and one bus at one moment, or over a window (:meth:`since`).

    ``replies``, ``recovery`` and ``watchdog`` are the ``as_dict()`` forms of the bus's reply
    ledger, recovery and Bus Watchdog (``None`` without a bus); ``events`` the fault events
    logged, ``setup_failures`` the servos that could not be set up.
    """

    servos: tuple[str, ...] = ()
    clamps: np.ndarray | None = None  # (n_servos, len(CLAMP_KINDS)) int64
    fault_counts: Mapping[str, int] = field(default_factory=dict)
    events: tuple[dict[str, Any], ...] = ()
    lost: tuple[str, ...] = ()
    replies: dict[str, Any] | None = None
    recovery: dict[str, Any] | None = None
    watchdog: dict[str, Any] | None = None
    setup_failures: tuple[dict[str, Any], ...] = ()
    allow_degraded: bool | None = None

    @classmethod
    def take(cls, limiter: SafetyLimiter | None, bus: DynamixelBus | None) -> Counters:
        """A snapshot of ``limiter``'s clamps and ``bus``'s faults, ledger and recovery."""
        if bus is None:
            return cls.of_log(limiter, None, ())
        base = cls.of_log(limiter, bus.faults, bus.lost)
        return Counters(
            servos=base.servos,
            clamps=base.clamps,
            fault_counts=base.fault_counts,
            events=base.events,
            lost=base.lost,
            replies=bus.faults.replies.as_dict(),
            recovery=bus.recovery.as_dict(),
            watchdog=bus.watchdog.as_dict(),
            setup_failures=tuple(f.as_dict() for f in bus.setup_failures),
            allow_degraded=bus.config.allow_degraded,
        )

    @classmethod
    def of_log(
        cls, limiter: SafetyLimiter | None, faults: FaultLog | None, lost: tuple[str, ...]
    ) -> Counters:
        """A snapshot of a limiter and a fault log alone (no ledger, recovery or setup)."""
        return Counters(
            servos=limiter.names if limiter is not None else (),
            clamps=limiter.counts.copy() if limiter is not None else None,
            fault_counts=dict(faults.counts) if faults is not None else {},
            events=tuple(dict(e) for e in faults.events) if faults is not None else (),
            lost=tuple(lost),
        )

    def since(self, start: Counters | None) -> Counters:
        """What was counted between ``start`` and this snapshot (all of it, without one).

        States (lost servos, servos waiting to rejoin, the watchdog's servos, the silent
        ones) are this snapshot's; counts are differences; events are the ones logged since.
        """
        if start is None:
            return self
        clamps = self.clamps
        if clamps is not None and start.clamps is not None and start.clamps.shape == clamps.shape:
            clamps = clamps - start.clamps
        before = start.fault_counts
        return Counters(
            servos=self.servos,
            clamps=clamps,
            fault_counts={
                k: v - before.get(k, 0)
                for k, v in self.fault_counts.items()
                if v > before.get(k, 0)
            },
            events=self.events[len(start.events) :],
            lost=self.lost,
            replies=_replies_since(self.replies, start.replies),
            recovery=_recovery_since(self.recovery, start.recovery),
            watchdog=_watchdog_since(self.watchdog, start.watchdog),
            setup_failures=self.setup_failures[len(start.setup_failures) :],
            allow_degraded=self.allow_degraded,
        )

    def goals_clamped(self) -> dict[str, Any]:
        """The report's ``goals_clamped``: totals by kind, ``total`` and ``by_servo``."""
        if self.clamps is None:
            clamps: dict[str, Any] = dict.fromkeys(CLAMP_KINDS, 0)
            by_servo: dict[str, Any] = {}
        else:
            clamps = {k: int(self.clamps[:, j].sum()) for j, k in enumerate(CLAMP_KINDS)}
            by_servo = {
                n: {k: int(self.clamps[i, j]) for j, k in enumerate(CLAMP_KINDS)}
                for i, n in enumerate(self.servos)
            }
        clamps["total"] = sum(clamps.values())
        clamps["by_servo"] = by_servo
        return clamps

    def faults(self, ending_fault: tuple[str, str] | None = None) -> dict[str, Any]:
        """The report's ``faults``. ``ending_fault`` is ``(kind, message)`` of the bus error
        that ended the run, which the bus's own log does not hold (it raised it instead: an
        unplug, a port in use): counted, and the last event."""
        counts = dict(self.fault_counts)
        events = [dict(e) for e in self.events]
        if ending_fault is not None:
            kind, message = ending_fault
            counts[kind] = counts.get(kind, 0) + 1
            events.append({"kind": kind, "servo": None, "message": message, "t": None})
        return {
            "counts": counts,
            "total": sum(counts.values()),
            "events": events,
            "lost_servos": list(self.lost),
            "replies": self.replies,
            "recovery": self.recovery,
            "bus_watchdog": self.watchdog,
        }

    def setup(self) -> dict[str, Any]:
        """The report's ``setup``: the servos not set up in the window, and whether the
        head file allows running without them."""
        return {"failures": list(self.setup_failures), "allow_degraded": self.allow_degraded}


def _minus(now: Mapping[str, int], before: Mapping[str, int]) -> dict[str, int]:
    return {k: v - before.get(k, 0) for k, v in now.items()}


def _replies_since(now: dict[str, Any] | None, before: dict[str, Any] | None) -> Any:
    """The reply ledger's counts since ``before`` (its ``silent`` block as it is now)."""
    if now is None or before is None:
        return now
    out = dict(now)
    out["totals"] = _minus(now["totals"], before["totals"])
    old = before["by_servo"]
    out["by_servo"] = {s: _minus(v, old.get(s, {})) for s, v in now["by_servo"].items()}
    out["packets"] = _minus(now["packets"], before["packets"])
    out["stray_bytes"] = now["stray_bytes"] - before["stray_bytes"]
    out["late_replies"] = now["late_replies"] - before["late_replies"]
    # The bound of controller.bus.ReplyLedger.late_max, over the window's counts.
    out["late_max"] = out["late_replies"] + -(-out["stray_bytes"] // max(1, now["min_reply_bytes"]))
    return out


def _recovery_since(now: dict[str, Any] | None, before: dict[str, Any] | None) -> Any:
    """Rejoins, reboots and steps since ``before`` (the servos waiting as they are now)."""
    if now is None or before is None:
        return now
    return {
        **now,
        "rejoined": _minus(now["rejoined"], before["rejoined"]),
        "rebooted": _minus(now["rebooted"], before["rebooted"]),
        "events": now["events"][len(before["events"]) :],
    }


def _watchdog_since(now: dict[str, Any] | None, before: dict[str, Any] | None) -> Any:
    """Bus Watchdog expiries since ``before`` (its setting and servos as they are now)."""
    if now is None or before is None:
        return now
    return {**now, "expired": _minus(now["expired"], before["expired"])}
