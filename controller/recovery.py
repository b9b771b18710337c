"""Recovery: servos lost during a run come back when they can.

Two ways a servo is lost mid-run (:meth:`controller.servo_bus.ServoBus.mark_lost`):

- **silence** (``lost_after`` failed frames in a row): it is pinged again every
  ``[bus] rejoin_interval_s`` (one attempt, no retries, so a dead servo costs one receive
  timeout per interval) and rejoins when it answers as the model the head file says, with
  no hardware error;
- **a hardware error** (overload, overheating, ...): reported at once; with
  ``[bus] on_hardware_error = "reboot"`` it is cleared ``reboot_cooldown_s`` later
  (:meth:`~controller.bus.Bus.clear_hardware_error`: Protocol 2.0 REBOOT; 1.0 torque off
  and Torque Limit written back) and the servo rejoins as above; at most
  ``max_recoveries`` times a servo in a run. With ``"limp"`` (the default) it stays lost
  and limp, as before.

A servo that keeps coming and going (a loose connector) is bounded too: it may rejoin at
most ``[bus] max_rejoins_per_minute`` times in any :data:`REJOIN_WINDOW_S` seconds; lost
again past that, it stays lost for the rest of the run (``recovery_gave_up``).

Rejoining (:meth:`Recovery._restore`): the position limits are written again (read first,
written only where they differ), the velocity and acceleration limits into the servo's
profile registers (RAM, which a reboot resets), Goal Position is set to the measured
Present Position before torque goes on (so the horn does not jump to a goal from before
the fault), torque on, and the measured position is handed to the player
(:meth:`Recovery.take_rejoined`), which restarts that servo's safety limiter there: its
goals resume from where it is, through the limiter, with no jump.

Every step is an event in the bus's fault log with its time: ``servo_lost`` and
``hardware_error`` (as before), ``reboot_scheduled``, ``servo_rebooted``,
``servo_rejoined``, ``recovery_failed`` (the error stayed), ``recovery_gave_up``. The
steps of recovery proper are also kept in :attr:`Recovery.history` (the report's
``faults.recovery.events``), which the fault log's cap of 200 events does not cut.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from controller import control_table as ct
from controller.bus import BusDisconnected, ServoError

if TYPE_CHECKING:
    from controller.servo_bus import ServoBus

log = logging.getLogger(__name__)

REJOIN_KINDS: tuple[str, ...] = ("silent", "hardware")

REJOIN_WINDOW_S = 60.0
"""The window ``max_rejoins_per_minute`` counts a servo's rejoins in (sliding)."""

MAX_HISTORY = 1000
"""Recovery steps kept for the report (the fault log keeps its first 200 events of all kinds;
a long run's recoveries must not fall off its end)."""


@dataclass
class LostServo:
    """One servo waiting to rejoin: why, since when, when it is tried next."""

    kind: str  # "silent" or "hardware"
    since: float
    due: float | None  # None: never (left limp)
    recoveries: int = 0
    pings: int = 0
    errors: str = ""

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return dict(vars(self))


class Recovery:
    """The lost servos of one bus and their way back (see the module docstring)."""

    def __init__(self, bus: ServoBus, clock: Callable[[], float]) -> None:
        self.bus = bus
        self.clock = clock
        self.enabled = True
        self.waiting: dict[str, LostServo] = {}
        self.rejoined: dict[str, float] = {}  # name -> measured position, for the player
        self.rejoin_count: dict[str, int] = {}
        self.reboot_count: dict[str, int] = {}
        self._rejoined_at: dict[str, list[float]] = {}  # clock times, for the rejoin bound
        self.history: list[dict[str, object]] = []  # every step, even past the log's cap
        self._busy = False

    # --- what the bus reports -------------------------------------------------------------

    def lost_to_silence(self, name: str) -> None:
        """``name`` stopped answering: ping it again from ``rejoin_interval_s`` on."""
        now = self.clock()
        interval = self.bus.config.rejoin_interval_s
        self.waiting[name] = LostServo("silent", now, now + interval if interval > 0 else None)
        self._bound_rejoins(name, now)

    def _bound_rejoins(self, name: str, now: float) -> bool:
        """Past ``max_rejoins_per_minute`` rejoins in the window, ``name`` (just lost) stays
        lost; True if so (with a ``recovery_gave_up`` event)."""
        limit = self.bus.config.max_rejoins_per_minute
        times = [t for t in self._rejoined_at.get(name, []) if now - t < REJOIN_WINDOW_S]
        self._rejoined_at[name] = times
        if len(times) < limit:
            return False
        self.waiting[name].due = None
        self._event(
            "recovery_gave_up",
            name,
            f"rejoined {len(times)} times in the last {REJOIN_WINDOW_S:g} s "
            f"(max_rejoins_per_minute = {limit}): left lost for the rest of the run",
            now,
        )
        return True

    def hardware_error(self, name: str, errors: str) -> None:
        """``name`` reported ``errors``: left limp, or a reboot after the cool-down."""
        cfg = self.bus.config
        now = self.clock()
        done = self.reboot_count.get(name, 0)
        entry = LostServo("hardware", now, None, done, errors=errors)
        self.waiting[name] = entry
        if cfg.on_hardware_error != "reboot":
            log.warning(
                "servo %s: hardware error %s; left limp (set [bus] on_hardware_error = "
                '"reboot" to reboot it after a cool-down)',
                name,
                errors,
            )
            return
        if done >= cfg.max_recoveries:
            self._event("recovery_gave_up", name, f"{done} recoveries already: left limp")
            return
        if self._bound_rejoins(name, now):
            return
        entry.due = now + cfg.reboot_cooldown_s
        self._event(
            "reboot_scheduled",
            name,
            f"hardware error {errors}: reboot in {cfg.reboot_cooldown_s:g} s",
            now,
        )

    # --- the work, a little each frame ----------------------------------------------------

    def due(self) -> list[str]:
        """The lost servos whose next try is due now."""
        if not self.enabled or self._busy or not self.waiting:
            return []
        now = self.clock()
        return [n for n, e in self.waiting.items() if e.due is not None and e.due <= now]

    def step(self) -> None:
        """Try the servos whose time has come (called with each read of the states)."""
        due = self.due()
        if not due:
            return
        self._busy = True  # the steps below read and write registers; no re-entry
        try:
            for name in due:
                entry = self.waiting[name]
                if entry.kind == "hardware":
                    # Done whole, not cut off at the frame's end (a rare, setup-grade step).
                    with self.bus.frame_budget(None):
                        self._reboot(name, entry)
                else:
                    self._ping(name, entry)
        finally:
            self._busy = False

    def take_rejoined(self) -> dict[str, float]:
        """Servos that rejoined since the last call, with their measured positions (ticks)."""
        out, self.rejoined = self.rejoined, {}
        return out

    def as_dict(self) -> dict[str, Any]:
        """The report's / ``/status``'s ``recovery`` block."""
        return {
            "waiting": {n: e.as_dict() for n, e in self.waiting.items()},
            "rejoined": dict(self.rejoin_count),
            "rebooted": dict(self.reboot_count),
            "events": list(self.history),
        }

    # --- internals -----------------------------------------------------------------------

    def note(self, kind: str, name: str, message: str, t: float) -> None:
        """Keep one step (``servo_lost``, ``hardware_error``, ...) in :attr:`history`."""
        if len(self.history) < MAX_HISTORY:
            self.history.append({"kind": kind, "servo": name, "message": message, "t": t})

    def _event(self, kind: str, name: str, message: str, t: float | None = None) -> None:
        log.warning("servo %s: %s", name, message)
        when = self.clock() if t is None else t
        self.bus.faults.add(kind, name, message, when)
        self.note(kind, name, message, when)

    def _retry_later(self, name: str, entry: LostServo) -> None:
        interval = self.bus.config.rejoin_interval_s
        entry.due = self.clock() + interval if interval > 0 else None

    def _ping(self, name: str, entry: LostServo) -> None:
        entry.pings += 1
        try:
            number = self.bus.ping(name, retries=0)
        except ServoError:
            self._retry_later(name, entry)
            return
        expected = ct.MODELS[self.bus.servo(name).model].model_number
        if number != expected:
            self._event("recovery_failed", name, f"answers as model {number}, not {expected}")
            entry.due = None
            return
        with self.bus.frame_budget(None):  # the ping fitted the frame; the rejoin is done whole
            self._rejoin(name, entry)

    def _reboot(self, name: str, entry: LostServo) -> None:
        entry.recoveries += 1
        self.reboot_count[name] = self.reboot_count.get(name, 0) + 1
        try:
            done = self.bus.clear_hardware_error(name)
        except ServoError as exc:
            self._event("recovery_failed", name, f"could not clear the error: {exc}")
            self._after_failure(name, entry)
            return
        self._event("servo_rebooted", name, f"{done} after hardware error {entry.errors}")
        self._rejoin(name, entry)

    def _after_failure(self, name: str, entry: LostServo) -> None:
        cfg = self.bus.config
        if entry.kind == "hardware" and entry.recoveries < cfg.max_recoveries:
            entry.due = self.clock() + cfg.reboot_cooldown_s
        elif entry.kind == "hardware":
            self._event("recovery_gave_up", name, f"after {entry.recoveries} tries: left limp")
            entry.due = None
        else:
            self._retry_later(name, entry)

    def _rejoin(self, name: str, entry: LostServo) -> None:
        bus = self.bus
        try:
            errors = bus.read_hardware_error(name)
        except ServoError:
            self._after_failure(name, entry)
            return
        if errors:
            text = ",".join(errors)
            if entry.kind == "hardware":
                self._event("recovery_failed", name, f"hardware error {text} stayed")
                self._after_failure(name, entry)
            else:  # it came back with an error: the hardware path takes it from here
                now = self.clock()
                bus.faults.add("hardware_error", name, text, now)
                self.note("hardware_error", name, text, now)
                self.hardware_error(name, text)
            return
        try:
            position = self._restore(name)
        except ServoError as exc:
            self._event("recovery_failed", name, f"could not restore it: {exc}")
            self._after_failure(name, entry)
            return
        del self.waiting[name]
        self.rejoined[name] = position
        self.rejoin_count[name] = self.rejoin_count.get(name, 0) + 1
        self._rejoined_at.setdefault(name, []).append(self.clock())
        away = self.clock() - entry.since
        bus.rejoin(name)
        self._event(
            "servo_rejoined",
            name,
            f"rejoined after {away:.2f} s ({entry.kind}); resumes from {position:g} ticks",
        )

    def _restore(self, name: str) -> float:
        """Limits, goal at the measured position, torque on; returns the position."""
        bus = self.bus
        servo = bus.servo(name)
        retries = bus.setup_retries
        try:
            bus.set_position_limits(name, servo.min, servo.max)
            bus.set_profile(name)  # RAM: a reboot or a power cycle reset it to "no limit"
            raw = bus.read_register(name, "present_position", retries=retries)
            position = float(ct.to_signed(raw, 4))  # 1.0's 2-byte positions stay positive
            goal = min(max(round(position), servo.min), servo.max)
            bus.write_register(name, "goal_position", goal, retries=retries)
            bus.write_register(name, "torque_enable", 1, retries=retries)
        except BusDisconnected:
            raise
        return position
