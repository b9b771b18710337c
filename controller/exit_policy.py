"""The exit policy: leave every servo as ``on_exit`` / ``on_fault`` says, and prove it.

:func:`apply_exit_policy` runs whenever the port is still there, however badly replies are
failing. Only when the operating system says the port is gone (``port_gone``) is nothing
tried. Otherwise:

- ``torque_off``: every servo the run touched, lost ones included (a servo lost to failing
  replies may still be powered), is told Torque Enable = 0 and read back;
- ``hold``: torque stays as it is; every servo's Torque Enable is read back;
- ``neutral``: the active servos ramp to neutral through the safety limiter (at most
  :data:`NEUTRAL_MOVE_S`), then as ``hold``.

Each servo is retried explicitly, one attempt per servo per round (so one dead servo cannot
starve the others), until it confirms by a read-back of Torque Enable or ``deadline_s``
passes. The outcome lists each servo's final torque state (``on``/``off``/``limp``/
``unknown``) and whether it was confirmed. Torque Enable alone does not say a servo holds:
one that reports a hardware error (Protocol 2.0 Hardware Error Status; 1.0 its alarm bits)
or, on 1.0, has Torque Limit(34) at 0 (an alarm shutdown sets it so while Torque Enable
stays 1) is ``limp``, and the run fails (:attr:`ExitOutcome.limp`).

A setup that did not finish (a signal, a fault) may have switched torque off for the
EEPROM writes: with ``hold`` and ``neutral`` each such servo that had torque before the run
gets it back (:meth:`~controller.bus.Bus.torque_to_restore`), confirmed the same way, so no
servo leaves a run worse off than it came. ``torque_off`` turns them off like the rest (the
head file's choice for every end of a run).

A servo never set up at connect (silent, another model, a hardware error) was never
powered by this run and is left alone (``touched`` false), as is one whose setup ended with
its torque off (see :func:`left_alone`).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from controller.bus import Bus, BusDisconnected, BusError, PortGone, ServoError, SetupFailure

if TYPE_CHECKING:
    from controller.player import Player

ACTIONS: tuple[str, ...] = ("hold", "neutral", "torque_off")

NEUTRAL_MOVE_S = 3.0
"""Longest the ``neutral`` ramp may take (the limiter sets its pace), before the read-back."""


@dataclass(frozen=True)
class ServoExit:
    """One servo's final torque state (``on``/``off``/``unknown``), and how it was known.

    ``confirmed``: read back from the servo. ``touched``: this run powered or changed it
    (false for a servo never set up at connect, which was left alone).
    """

    torque: str  # on, off, limp (torque enabled or not, it holds nothing) or unknown
    confirmed: bool
    attempts: int = 0
    touched: bool = True
    note: str = ""

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return dict(vars(self))


@dataclass(frozen=True)
class ExitOutcome:
    """What the exit policy did: the action, a one-line summary, every servo's torque."""

    action: str
    summary: str
    servos: Mapping[str, ServoExit] = field(default_factory=dict)
    port_gone: bool = False
    deadline_s: float = 0.0
    elapsed_s: float = 0.0

    @property
    def unconfirmed(self) -> tuple[str, ...]:
        """Servos this run touched whose torque state was not read back."""
        return tuple(n for n, s in self.servos.items() if s.touched and not s.confirmed)

    @property
    def confirmed(self) -> bool:
        """True when every touched servo confirmed its torque state."""
        return not self.unconfirmed

    @property
    def limp(self) -> tuple[str, ...]:
        """Servos this run touched that read back limp (a hardware error, no torque limit)."""
        return tuple(n for n, s in self.servos.items() if s.touched and s.torque == "limp")

    def as_dict(self) -> dict[str, Any]:
        """The report's ``torque`` field."""
        return {
            "action": self.action,
            "summary": self.summary,
            "confirmed": self.confirmed,
            "unconfirmed": list(self.unconfirmed),
            "limp": list(self.limp),
            "port_gone": self.port_gone,
            "deadline_s": self.deadline_s,
            "elapsed_s": round(self.elapsed_s, 4),
            "servos": {n: s.as_dict() for n, s in self.servos.items()},
        }


class TorqueUnconfirmed(BusError):
    """The exit policy ended with servos whose torque state it could not read back."""

    kind = "torque_unconfirmed"


def _state(value: bool) -> str:
    return "on" if value else "off"


def settle(
    bus: Bus,
    wants: Mapping[str, bool | None],
    *,
    deadline_s: float,
    clock: Callable[[], float] = time.monotonic,
    known: Mapping[str, str] | None = None,
) -> dict[str, ServoExit]:
    """Bring each servo's Torque Enable to ``wants[name]`` (None: leave it) and read it back.

    ``known`` gives a servo's state as last acknowledged, reported if nothing is read back.
    A servo whose Torque Enable reads as wanted is then asked whether it is limp
    (:meth:`~controller.bus.Bus.limp_reason`); one that is reports ``limp``, with the reason.

    Round robin: each round makes one write (until one is acknowledged) and one read per
    servo not yet confirmed; stops when all are confirmed or ``deadline_s`` has passed
    (the first round always runs whole; after it, no attempt starts past the deadline, so
    the call ends within ``deadline_s`` plus one attempt). A servo whose write was
    acknowledged but never read back reports that state, unconfirmed. A gone port ends it at once.
    """
    end = clock() + deadline_s
    state: dict[str, str] = {n: (known or {}).get(n, "unknown") for n in wants}
    acked: set[str] = set()
    attempts: dict[str, int] = dict.fromkeys(wants, 0)
    done: dict[str, ServoExit] = {}
    note = ""
    first_round = True
    while len(done) < len(wants) and not note:
        for name, want in wants.items():
            if name in done:
                continue
            if not first_round and clock() >= end:
                note = f"no read-back within {deadline_s:g} s"
                break
            attempts[name] += 1
            try:
                if want is not None and name not in acked:
                    bus.write_register(name, "torque_enable", int(want), retries=0, alert_ok=True)
                    acked.add(name)
                    state[name] = _state(want)
                value = bool(bus.read_register(name, "torque_enable", retries=0, alert_ok=True))
                state[name] = _state(value)
                if want is not None and value != want:
                    acked.discard(name)  # it did not take: write again next round
                    continue
                why = bus.limp_reason(name, retries=0)
            except ServoError:
                continue
            except BusDisconnected as exc:  # gone, or closed: no further attempt can work
                note = f"stopped: {exc}"
                break
            if why:
                done[name] = ServoExit("limp", True, attempts[name], note=why)
            else:
                done[name] = ServoExit(state[name], True, attempts[name])
        first_round = False
    for name in wants:
        if name not in done:
            why = note or f"no read-back within {deadline_s:g} s"
            done[name] = ServoExit(state[name], False, attempts[name], note=why)
    return {name: done[name] for name in wants}


def restore_torque(bus: Bus, deadline_s: float) -> dict[str, ServoExit]:
    """Give each servo an unfinished setup switched off its torque back as it was before
    (:meth:`~controller.bus.Bus.torque_to_restore`), confirmed by read-back; never raises a
    BusError. For a caller without an exit policy (``talkinghead calibrate``'s bus)."""
    wants: dict[str, bool | None] = dict(bus.torque_to_restore())
    return settle(bus, wants, deadline_s=deadline_s) if wants else {}


def left_alone(failure: SetupFailure) -> bool:
    """True if a servo that failed setup is not the exit policy's to handle.

    It was never powered by this run (silent, another model, a hardware error), or its
    setup ended with its torque acknowledged or read back off.
    """
    return failure.stage != "limits" or failure.torque == "off"


def apply_exit_policy(
    bus: Bus | None,
    action: str,
    *,
    player: Player | None,
    port_gone: bool,
    deadline_s: float,
    close: bool = True,
    clock: Callable[[], float] = time.monotonic,
) -> ExitOutcome:
    """Leave the head as ``action`` says (see the module docstring); never raises a BusError.

    ``port_gone``: the caller saw the OS say the port is gone (also checked here through
    :meth:`Bus.port_gone`). With ``close`` the bus is closed afterwards, torque left as set.
    """
    if action not in ACTIONS:
        raise ValueError(f"exit action {action!r}: use one of {', '.join(ACTIONS)}")
    if not deadline_s > 0:
        raise ValueError(f"deadline_s must be positive, got {deadline_s!r}")
    if bus is None:
        return ExitOutcome(action, "none (no bus)", deadline_s=deadline_s)
    recovery = getattr(bus, "recovery", None)
    if recovery is not None:
        recovery.enabled = False  # no servo rejoins (and gets torque) while the head stops
    start = clock()
    untouched = {f.servo: f for f in bus.setup_failures if left_alone(f)}
    gone = bus.port_gone()
    if port_gone or gone:
        reason = gone or "the OS reported an I/O error on it"
        unknown = {
            n: ServoExit("unknown", False, 0, n not in untouched, f"port gone: {reason}")
            for n in bus.names
        }
        _close(bus, close)
        return ExitOutcome(
            action,
            f"{action} not possible: the port is gone ({reason})",
            unknown,
            True,
            deadline_s,
            clock() - start,
        )
    moved = ""
    if action == "neutral":
        moved = _to_neutral(player, bus, NEUTRAL_MOVE_S)
    touched = [n for n in bus.names if n not in untouched]
    # hold / neutral: a servo an unfinished setup left off gets its torque back as it was.
    restore = {} if action == "torque_off" else bus.torque_to_restore()
    wants = {n: False if action == "torque_off" else restore.get(n) for n in touched}
    settled = settle(bus, wants, deadline_s=deadline_s, clock=clock)
    servos: dict[str, ServoExit] = {}
    for name in bus.names:
        if name in untouched:
            f = untouched[name]
            servos[name] = ServoExit(
                f.torque, f.confirmed, 0, False, f"failed setup ({f.stage}): left alone"
            )
        else:
            servos[name] = settled[name]
    outcome_gone = bus.port_gone() is not None
    _close(bus, close)
    unconfirmed = [n for n in touched if not servos[n].confirmed]
    summary = action if not moved else f"{action} ({moved})"
    if unconfirmed:
        summary += f": torque of {', '.join(unconfirmed)} not confirmed within {deadline_s:g} s"
    limp = [f"{n} ({servos[n].note})" for n in touched if servos[n].torque == "limp"]
    if limp:
        summary += f"; limp: {', '.join(limp)}"
    return ExitOutcome(action, summary, servos, outcome_gone, deadline_s, clock() - start)


def _to_neutral(player: Player | None, bus: Bus, max_time: float) -> str:
    """Ramp the active servos to neutral; returns what fell short ('' when reached)."""
    if player is None:
        return "no player yet: held where they were"
    try:
        reached = player.move_to(player.limiter.neutral.astype(float), max_time=max_time)
    except PortGone as exc:
        return f"move stopped: {exc}"
    except BusError as exc:
        return f"move interrupted: {exc}"
    return "" if reached else "not reached in time"


def _close(bus: Bus, close: bool) -> None:
    if close:
        with contextlib.suppress(BusError):
            bus.close(torque_off=False)
