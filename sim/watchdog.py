"""The X series' Bus Watchdog(98) on a simulated servo, as the e-manual describes it.

Source: ROBOTIS e-manual, X series control table, "Bus Watchdog(98)"
(github.com/ROBOTIS-GIT/emanual, ``_includes/en/dxl/control_table_buswatchdog.md``):

- 0 deactivates the watchdog and clears a Bus Watchdog Error; 1..127 activate it, in units
  of 20 ms; -1 (0xFF in the one-byte register) is the Bus Watchdog Error status.
- It watches the interval between instruction packets (any instruction, reads included)
  while Torque Enable(64) is 1. When the interval exceeds the set time the servo stops
  (Profile Velocity and Acceleration applied as 0: at once) and the register reads -1.
- While the error stands, the goal values (Goal PWM, Goal Current, Goal Velocity, Goal
  Position) are read-only: a write gets the Data Range Error. Writing 0 clears it.

Where the e-manual is silent the simulator assumes: an instruction "counts" for a servo
when it is addressed to it (its ID, a broadcast, or a sync/bulk/fast packet listing it);
writing a non-zero value while the error stands is refused with the Data Range Error (only
0 clears it); in Position Control Mode "stop" means holding the position the horn had when
it expired, and once the error is cleared the servo follows Goal Position again (which the
stop left unchanged). REBOOT resets the RAM area, so the watchdog is off afterwards.

The silence is one the bus saw: the watchdog expires only once the simulator has watched
the line past the deadline (:meth:`BusWatchdog.looked`, called by :class:`sim.bus.SimBus`
each time it reads the line or finds it idle). A simulator thread starved by a busy
machine reads the packets that queued meanwhile all at once; they were sent in time, and a
real servo would have heard them in time.

This module is the state machine only; :class:`sim.servo.SimServo` wires it to the packets,
the table and the motor.
"""

from __future__ import annotations

UNIT_S = 0.020
"""One count of Bus Watchdog(98)."""

ERROR_VALUE = 0xFF
"""The register's byte while the Bus Watchdog Error stands (-1 signed)."""

GOAL_FIELDS = frozenset({"goal_pwm", "goal_current", "goal_velocity", "goal_position"})
"""The goal values the error makes read-only."""


class BusWatchdog:
    """One servo's Bus Watchdog: its setting, its deadline and whether it has expired."""

    def __init__(self) -> None:
        self.units = 0
        self.tripped = False
        self.trips = 0
        self.deadline: float | None = None  # when the silence since the last packet expires
        self.observed = float("-inf")  # the line was watched up to here

    @property
    def timeout_s(self) -> float:
        """The set interval in seconds (0: off)."""
        return self.units * UNIT_S

    def heard(self, now: float) -> None:
        """An instruction packet addressed to the servo arrived at ``now``."""
        if self.units and not self.tripped:
            self.deadline = now + self.timeout_s

    def refuses(self, writes: list[tuple[str, int]]) -> bool:
        """Whether a write of ``(field name, value)`` pairs gets the Data Range Error."""
        if not self.tripped:
            return False
        return any(
            name in GOAL_FIELDS or (name == "bus_watchdog" and value != 0) for name, value in writes
        )

    def written(self, value: int, now: float) -> None:
        """Bus Watchdog(98) was written ``value`` (already checked) at ``now``."""
        self.tripped = False
        self.units = value
        self.deadline = now + self.timeout_s if value else None

    def looked(self, now: float) -> None:
        """The bus watched the line up to ``now`` (and handed over what it found)."""
        if now > self.observed:
            self.observed = now

    @property
    def seen_deadline(self) -> float | None:
        """The deadline, once the line has been watched past it (None before)."""
        deadline = self.deadline
        return deadline if deadline is not None and self.observed >= deadline else None

    def due(self, now: float) -> bool:
        """True once a silence longer than the set time has been seen (torque on)."""
        deadline = self.seen_deadline
        return deadline is not None and now >= deadline

    def trip(self) -> None:
        """The silence was too long: the error stands until 0 is written."""
        self.tripped = True
        self.trips += 1
        self.deadline = None

    def reset(self) -> None:
        """REBOOT or FACTORY_RESET: the RAM area is back at its initial values (off)."""
        self.units = 0
        self.tripped = False
        self.deadline = None
