"""The X series' Bus Watchdog(98), from the controller's side.

What the servo does (ROBOTIS e-manual, X series, "Bus Watchdog(98)"): 1..127 arms it in
20 ms units, 0 turns it off and clears its error. While Torque Enable is 1, a servo that
receives no instruction packet for longer than that stops, and the register reads -1
(0xFF); its goal values (Goal PWM, Current, Velocity, Position) are then read-only: a WRITE
gets the Data Range Error and a sync write is ignored without a word, until 0 is written.

So a controller that dies (``kill -9``, the OOM killer) leaves no servo moving for longer
than the watchdog time, and nothing it half-sent can move one afterwards. What it does not
do: turn torque off or go to neutral. That is the guardian's (:mod:`controller.guardian`).

:class:`BusWatchdog` keeps it working for a controller that lives:

- :meth:`arm` at connect (and when a servo rejoins): write 0 (clearing an error an earlier
  controller left), then the head's ``bus_watchdog_ms``;
- normal traffic feeds it: every frame writes and reads every active servo;
- :meth:`before_goal`: a servo that may have gone without a packet for half its watchdog
  time since it was last known armed (a stalled machine, a paused process, a long plan
  before the first frame, a servo lost and pinged only now and then) has its watchdog read
  before the goal goes out. If it has expired, it is cleared and armed again and the expiry
  is a fault event (``bus_watchdog``), so goals are never silently refused. The silence is
  counted from the times instructions were *sent* whose replies came back: the servo
  received each after it was sent, so its own silences are never longer than those counted
  here. A gap that was long enough and has since been bridged by other packets (pings and
  reads of a servo rejoining) still counts: they feed the watchdog, they do not clear it;
- :meth:`disarm` at close: 0 again, so a head left powered after the run (``hold``,
  ``neutral``) does not stop on its own and keep later goals out.

Only X-series servos on a Protocol 2.0 bus have it (firmware v38 and later on the X430,
every XL330). Protocol 1.0 servos have none. The PWM node (``TH-PWM-NODE``) has its own
watchdog with a per-channel safe action (``firmware_proto/``), configured on the node; the
controller leaves it as the node is configured.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING

from controller.bus import ServoError
from controller.config import BusConfig, HeadConfig, ServoConfig
from controller.control_table import MODELS

if TYPE_CHECKING:
    from controller.servo_bus import ServoBus

log = logging.getLogger(__name__)

UNIT_MS = 20
"""One count of Bus Watchdog(98)."""

EXPIRED = 0xFF
"""The register as read while its error stands (-1 in the signed byte)."""

GOAL_REGISTERS = frozenset({"goal_position", "goal_velocity", "goal_pwm", "goal_current"})
"""What the error makes read-only."""


def watched_servos(head: HeadConfig) -> tuple[str, ...]:
    """The servos of ``head`` the Bus Watchdog is written to (none if it is off)."""
    return _watched(head.bus, head.servos)


def _watched(config: BusConfig, servos: Sequence[ServoConfig]) -> tuple[str, ...]:
    if not config.bus_watchdog_ms:
        return ()
    # Bus Watchdog(98) is the X series' register; the family speaks only Protocol 2.0
    # (controller.control_table), so a 1.0 bus has no servo to watch.
    return tuple(s.name for s in servos if MODELS[s.model].family == "x")


class BusWatchdog:
    """The Bus Watchdog of the X-series servos on ``bus`` (see the module docstring)."""

    def __init__(
        self,
        bus: ServoBus,
        *,
        clock: Callable[[], float] = time.monotonic,
        event_clock: Callable[[], float] | None = None,
    ) -> None:
        """``clock`` measures the silences: the bus's clock, real time but for a test that
        runs the servos on a simulated one; ``event_clock`` stamps the fault events
        (default: ``clock``)."""
        self.bus = bus
        self.units = bus.config.bus_watchdog_ms // UNIT_MS
        self.names = frozenset(_watched(bus.config, bus.servos))
        self.timeout_s = self.units * UNIT_MS / 1000.0
        self.clock = clock
        self.event_clock = event_clock or clock
        self.armed: set[str] = set()
        self.expired: dict[str, int] = {}
        """How often each servo was found expired (and cleared) while the controller ran."""
        self._heard: dict[str, float] = {}
        self._gap: set[str] = set()  # servos that had a long silence since last known armed

    def heard(self, name: str, sent_at: float) -> None:
        """An instruction sent to ``name`` at ``sent_at`` was answered."""
        if name not in self.armed:
            return
        last = self._heard.get(name)
        if last is None or sent_at <= last:
            return
        if sent_at - last > 0.5 * self.timeout_s:
            self._gap.add(name)
        self._heard[name] = sent_at

    def arm(self, names: Iterable[str], retries: int) -> None:
        """Clear and set the watchdog of ``names`` (those it applies to); a servo that does
        not take it is warned about (it still works, only without the watchdog)."""
        for name in names:
            if name not in self.names:
                continue
            try:
                self.bus.write_register(name, "bus_watchdog", 0, retries=retries, alert_ok=True)
                self.bus.write_register(
                    name, "bus_watchdog", self.units, retries=retries, alert_ok=True
                )
            except ServoError as exc:
                self.armed.discard(name)
                log.warning("servo %s: its Bus Watchdog could not be set (%s)", name, exc)
                continue
            self.armed.add(name)
            self._heard[name] = self.clock()  # at least as late as the servo heard it
            self._gap.discard(name)

    def before_goal(self, name: str) -> None:
        """Make sure ``name`` takes the goal about to be sent (see the module docstring)."""
        if name not in self.armed:
            return
        quiet = self.clock() - self._heard.get(name, -1e9) > 0.5 * self.timeout_s
        if not quiet and name not in self._gap:
            return
        # Not cut short by the frame's budget: an expired servo would silently ignore the
        # goal, and the next one would be a frame's motion further on.
        with self.bus.frame_budget(None):
            self._check(name)

    def _check(self, name: str) -> None:
        try:
            value = self.bus.read_register(name, "bus_watchdog", alert_ok=True)
        except ServoError:
            return  # not answering: the goal write and the read-back find out; asked again
        if value == self.units:
            self._gap.discard(name)
            return
        if value == EXPIRED:
            self.expired[name] = self.expired.get(name, 0) + 1
            message = (
                f"its Bus Watchdog expired (no packet for over {self.timeout_s:g} s: it "
                "stopped, goals refused); cleared and armed again"
            )
            log.warning("servo %s: %s", name, message)
            self.bus.faults.add("bus_watchdog", name, message, self.event_clock())
        retries = self.bus.config.retries
        try:  # expired, or reset (a reboot: 0): cleared, then armed again
            self.bus.write_register(name, "bus_watchdog", 0, retries=retries, alert_ok=True)
            self.bus.write_register(
                name, "bus_watchdog", self.units, retries=retries, alert_ok=True
            )
        except ServoError as exc:
            # Still armed and still suspect: checked again before the next goal, so a
            # servo whose clearing was lost is not left refusing goals for the rest of the run.
            log.warning("servo %s: its Bus Watchdog could not be cleared (%s)", name, exc)
            return
        self._heard[name] = self.clock()
        self._gap.discard(name)

    def disarm(self) -> None:
        """Turn the watchdog off on every servo it was set on (at close; a lost servo gets
        one try)."""
        active = set(self.bus.active)
        for name in sorted(self.armed):
            retries = self.bus.config.retries if name in active else 0
            try:
                self.bus.write_register(name, "bus_watchdog", 0, retries=retries, alert_ok=True)
            except ServoError as exc:
                log.warning("servo %s: its Bus Watchdog could not be turned off (%s)", name, exc)
        self.armed.clear()

    def as_dict(self) -> dict[str, object]:
        """For the report: the setting, the servos it is on, expiries found and cleared."""
        return {
            "timeout_ms": self.units * UNIT_MS,
            "servos": sorted(self.armed),
            "expired": dict(self.expired),
        }
