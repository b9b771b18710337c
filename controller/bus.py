"""The bus interface the rest of the controller talks to (named servos, ticks, seconds).

Only :mod:`controller.dynamixel` implements it over dynamixel-sdk; tests may implement it
with a recording fake. Faults are exceptions from this module:

- a single servo's trouble is a :class:`ServoError` (the caller skips that servo);
- the bus no longer usable is :class:`BusDisconnected`; its subclass :class:`PortGone` means
  the operating system says the port itself is gone (EIO/ENXIO, the descriptor closed, the
  device node removed), so nothing more can be sent. Every other failure, however many
  servos it hits, leaves the port open and the exit policy runs
  (:mod:`controller.exit_policy`);
- a port another controller holds is :class:`PortInUse` (nothing was sent).

Registers are named as in the control table (snake case, the e-Manual's names:
``torque_enable``, ``goal_position``, ``min_position_limit``, ...); which address and size a
name stands for is the driver's business, so a Protocol 1.0 driver can serve the same names.

Fault counting (:class:`FaultLog`) has two parts: ``counts`` of what the controller did about
faults (timeouts after retries, servos lost, ...), and ``replies``, one entry per *expected
status packet*, the unit the simulator counts its injected faults in
(:class:`ReplyLedger`).
"""

from __future__ import annotations

import abc
import contextlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from controller.control_table import POSITION_CONTROL_MODE

OUT_OF_TIME = "out_of_time"
"""The :class:`ServoError` kind of a transaction not sent because the frame's budget for
replies was spent (:meth:`Bus.frame_budget`): nothing was asked, so it is no fault of the
servo's."""


class BusError(RuntimeError):
    """A bus failure; ``kind`` is the fault's name in reports."""

    kind = "bus_error"


class BusDisconnected(BusError):
    """The bus cannot be used any more (the port is gone, or no servo answers any more)."""

    kind = "bus_disconnected"


class PortGone(BusDisconnected):
    """The operating system says the port is gone: nothing can be sent or received."""

    kind = "port_gone"


class PortInUse(BusError):
    """Another process (``holder``, a pid, if known) holds the port; nothing was sent."""

    kind = "port_in_use"

    def __init__(self, message: str, holder: int | None = None) -> None:
        super().__init__(message)
        self.holder = holder


class ServoError(BusError):
    """One servo failed a transaction after its retries; ``kind`` says how."""

    def __init__(self, servo: str, kind: str, message: str) -> None:
        super().__init__(f"servo {servo}: {message}")
        self.servo = servo
        self.kind = kind


@dataclass(frozen=True)
class ServoState:
    """What one servo reported: position in ticks, velocity in ticks/s, effort in [-1, 1],
    and its temperature in degrees C where the read brought it (a fast read does)."""

    position: float
    velocity: float
    effort: float
    temperature: float | None = None


@dataclass(frozen=True)
class FoundServo:
    """One servo answering a scan, and the protocol it answered in (1 or 2)."""

    id: int
    baudrate: int
    model_number: int
    model: str
    firmware: int
    protocol: int = 2


@dataclass(frozen=True)
class SetupFailure:
    """A servo that could not be set up at connect, and the torque state it was left in.

    ``stage``: ``ping`` (silent), ``model`` (another model answers), ``hardware_error``,
    ``limits`` (lost while its position limits were written, with torque off for the
    EEPROM). ``torque`` is ``on``/``off``/``unknown``; ``confirmed`` says it was read back.
    """

    servo: str
    stage: str
    reason: str
    torque: str
    confirmed: bool

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return dict(vars(self))


REPLY_OUTCOMES: tuple[str, ...] = ("answered", "no_reply", "corrupt")
"""What became of one expected status packet: it came and parsed; nothing came; or bytes
came that did not parse (a damaged packet)."""


@dataclass
class ReplyLedger:
    """Expected status packets per servo, by outcome, plus packets sent per servo.

    ``packets`` counts every instruction addressed to a servo (a sync write too, which has
    no reply); ``since_reply`` how many went to it since its last answer, and
    ``expected_since_reply`` how many of those expected one. ``stray_bytes`` counts bytes
    that arrived outside any reply window (a late reply), discarded before a new packet;
    ``late_replies`` whole replies that came in a later read's window (a duplicate).
    ``min_reply_bytes`` is the shortest status packet of the bus's protocol (2.0: 11 bytes;
    1.0: 6, an acknowledgement or a ping's answer), set by the driver.
    """

    outcomes: dict[str, dict[str, int]] = field(default_factory=dict)
    packets: dict[str, int] = field(default_factory=dict)
    since_reply: dict[str, int] = field(default_factory=dict)
    expected_since_reply: dict[str, int] = field(default_factory=dict)
    first_unanswered_packets: dict[str, int] = field(default_factory=dict)
    stray_bytes: int = 0
    late_replies: int = 0
    min_reply_bytes: int = 11

    @property
    def late_max(self) -> int:
        """At most this many expected replies were counted ``no_reply`` only for being late.

        A late reply is either seen again (``late_replies``) or thrown away as stray bytes,
        at least ``min_reply_bytes`` (the protocol's shortest status packet) each.
        """
        return self.late_replies + -(-self.stray_bytes // max(1, self.min_reply_bytes))

    def sent(self, servo: str, expects_reply: bool) -> None:
        """One instruction addressed to ``servo`` went out."""
        self.packets[servo] = self.packets.get(servo, 0) + 1
        self.since_reply[servo] = self.since_reply.get(servo, 0) + 1
        if expects_reply:
            self.expected_since_reply[servo] = self.expected_since_reply.get(servo, 0) + 1

    def outcome(self, servo: str, kind: str) -> None:
        """The expected reply of ``servo``'s last instruction ended as ``kind``."""
        if kind not in REPLY_OUTCOMES:
            raise ValueError(f"unknown reply outcome {kind!r}; one of {REPLY_OUTCOMES}")
        per = self.outcomes.setdefault(servo, dict.fromkeys(REPLY_OUTCOMES, 0))
        per[kind] += 1
        if kind != "no_reply":  # any bytes from it: it was alive then
            self.since_reply[servo] = 0
            self.expected_since_reply[servo] = 0
            self.first_unanswered_packets.pop(servo, None)
        elif kind == "no_reply" and servo not in self.first_unanswered_packets:
            # Packets sent to it from this one on: what a servo silent from here received.
            self.first_unanswered_packets[servo] = self.since_reply.get(servo, 0)

    def sync_read(
        self, names: Sequence[str], ends: Sequence[tuple[int, str]], received: int, size: int
    ) -> None:
        """Ledger one sync read of ``names`` (in request order) from the bytes it brought.

        Every status packet is ``size`` bytes and a damaged one still delivers all of them,
        so byte counts tell how many replies came. ``ends`` holds, for each reply that
        parsed, the stream position where it ended, and its servo; ``received`` is all bytes
        of the read. Replies come in request order, so between two parsed ones (or after
        the last) the count of bytes says how many of the missing servos' replies came
        damaged; which of them is not known, and the first ones are taken.
        """
        order = {n: i for i, n in enumerate(names)}
        marks = [(round(end / size), order[n]) for end, n in ends]
        marks.append((round(received / size), len(names)))
        previous_count, previous_index = 0, -1
        for count, index in marks:
            gap = names[previous_index + 1 : index]
            came = max(0, min(len(gap), count - previous_count - (index < len(names))))
            for k, name in enumerate(gap):
                self.sent(name, expects_reply=True)
                self.outcome(name, "corrupt" if k < came else "no_reply")
            if index < len(names):
                self.sent(names[index], expects_reply=True)
                self.outcome(names[index], "answered")
            previous_count, previous_index = count, index

    def fast_read(self, names: Sequence[str], outcomes: Mapping[str, str]) -> None:
        """Ledger one fast read: one expected part a servo (the simulator's unit), each
        ended as ``outcomes[name]``."""
        for name in names:
            self.sent(name, expects_reply=True)
            self.outcome(name, outcomes[name])

    def totals(self) -> dict[str, int]:
        """Outcome counts over all servos."""
        out = dict.fromkeys(REPLY_OUTCOMES, 0)
        for per in self.outcomes.values():
            for kind, n in per.items():
                out[kind] += n
        return out

    def as_dict(self) -> dict[str, Any]:
        """The report's ``faults.replies``: totals, per servo, and silence since last answer.

        ``silent`` lists, per servo that has not answered since some point, the replies it
        owed since (``expected_replies``) and all packets sent to it since (``packets``,
        sync writes included).
        """
        silent = {
            servo: {
                "expected_replies": self.expected_since_reply.get(servo, 0),
                "packets": self.since_reply.get(servo, 0),
            }
            for servo in self.first_unanswered_packets
        }
        return {
            "totals": self.totals(),
            "by_servo": {s: dict(v) for s, v in self.outcomes.items()},
            "packets": dict(self.packets),
            "silent": silent,
            "stray_bytes": self.stray_bytes,
            "late_replies": self.late_replies,
            "min_reply_bytes": self.min_reply_bytes,
            "late_max": self.late_max,
            "reconcile": dict(RECONCILE),
        }


RECONCILE: dict[str, str] = {
    "answered + no_reply + corrupt": "sim replies_expected, per servo and in total",
    "no_reply": "sim drop + sim silenced; for a servo silent since its last answer, "
    "silent.expected_replies of them are silenced",
    "corrupt": "sim corrupt (a damaged length field that made the parser read into the "
    "next replies is undone: those bytes are parsed again, so one fault is one failure)",
    "fast reads": "one expected part per servo, as the sim counts them; a failed fast read "
    "is judged from its bytes (parts counted, their IDs and running CRCs checked): exact "
    "for drops and for damage, but a read with both counts a damaged part that kept its "
    "ID as answered, so sim corrupt may exceed corrupt there",
    "late_max": "replies that came after their window closed (a loaded machine): each was "
    "counted no_reply although the sim sent it, so sim drop + silenced is within "
    "no_reply - late_max .. no_reply; late_max = late_replies + stray_bytes / "
    "min_reply_bytes (rounded up), the protocol's shortest status packet",
}
"""How the ledger's counts map onto the simulator's injected faults (``sim/faults.py``)."""


@dataclass
class FaultLog:
    """Every fault seen on the bus: counts by kind, events in order (capped), reply ledger."""

    counts: dict[str, int] = field(default_factory=dict)
    events: list[dict[str, object]] = field(default_factory=list)
    max_events: int = 200
    replies: ReplyLedger = field(default_factory=ReplyLedger)

    def add(self, kind: str, servo: str | None, message: str, t: float | None = None) -> None:
        """Count one fault of ``kind`` (on ``servo``, if one), with a message."""
        self.counts[kind] = self.counts.get(kind, 0) + 1
        if len(self.events) < self.max_events:
            self.events.append({"kind": kind, "servo": servo, "message": message, "t": t})


class Bus(abc.ABC):
    """A servo bus with named servos. ``close()`` leaves torque off unless told otherwise.

    Every method that talks to a servo raises :class:`ServoError` for that servo's failure
    (after the configured retries) and :class:`BusDisconnected` when the bus is unusable.
    """

    faults: FaultLog

    @property
    @abc.abstractmethod
    def names(self) -> tuple[str, ...]:
        """All servo names of the head, in head order."""

    @property
    @abc.abstractmethod
    def active(self) -> tuple[str, ...]:
        """The servos still in use (not lost), in head order."""

    @property
    def lost(self) -> tuple[str, ...]:
        """Servos marked lost (silent, faulty or wrong model), in head order."""
        active = set(self.active)
        return tuple(n for n in self.names if n not in active)

    @property
    def setup_failures(self) -> tuple[SetupFailure, ...]:
        """Servos :meth:`connect` could not set up, with the torque state each was left in."""
        return ()

    @abc.abstractmethod
    def connect(self) -> None:
        """Check every servo and write its position limits; the ones that fail are lost."""

    @abc.abstractmethod
    def set_position_limits(self, name: str, low: int, high: int) -> bool:
        """Position control between ``low`` and ``high`` ticks; True if anything was written."""

    @property
    def eeprom_needs_torque_off(self) -> bool:
        """True where EEPROM registers (the limits) take writes only with torque off
        (the X series); Protocol 1.0 AX/MX servos lock their EEPROM by Lock(47) instead."""
        return True

    def limit_registers(self, low: int, high: int) -> dict[str, int]:
        """The registers (in write order) and values that make position control within
        ``[low, high]``: X series Operating Mode 3 and Max/Min Position Limit."""
        return {
            "operating_mode": POSITION_CONTROL_MODE,
            "max_position_limit": int(high),
            "min_position_limit": int(low),
        }

    def clear_hardware_error(self, name: str) -> str:
        """Clear servo ``name``'s hardware error (reboot, or the protocol's way); returns
        what was done. Raises :class:`ServoError` if the servo does not take it."""
        raise ServoError(name, "not_available", "this bus cannot clear a hardware error")

    @abc.abstractmethod
    def read_register(
        self, name: str, register: str, *, retries: int | None = None, alert_ok: bool = False
    ) -> int:
        """Register ``register`` (a control-table name) of servo ``name``, unsigned.

        ``alert_ok`` takes the value even when the servo flags a hardware error.
        """

    @abc.abstractmethod
    def write_register(
        self,
        name: str,
        register: str,
        value: int,
        *,
        retries: int | None = None,
        alert_ok: bool = False,
    ) -> None:
        """Write ``value`` to register ``register`` of servo ``name`` and wait for its status."""

    @abc.abstractmethod
    def mark_lost(self, name: str, reason: str) -> None:
        """Stop using servo ``name`` (reported as a ``servo_lost`` fault)."""

    @abc.abstractmethod
    def write_goals(self, goals: Mapping[str, int]) -> None:
        """Sync-write goal positions (ticks) of the given active servos."""

    @abc.abstractmethod
    def read_states(self) -> dict[str, ServoState]:
        """Sync-read position, velocity and effort of the active servos that answered."""

    @abc.abstractmethod
    def set_torque(self, enabled: bool, names: Sequence[str] | None = None) -> None:
        """Torque on or off for ``names`` (default: every active servo)."""

    @abc.abstractmethod
    def read_torque(self, names: Sequence[str] | None = None) -> dict[str, bool]:
        """Torque Enable of the servos that answered."""

    @abc.abstractmethod
    def ping(self, name: str, *, retries: int | None = None) -> int:
        """The model number of servo ``name``; raises :class:`ServoError` if it is silent."""

    def torque_to_restore(self) -> dict[str, bool]:
        """Servos whose torque an unfinished setup changed, with the state they had before
        the run: the exit policy puts it back (an interrupted setup leaves none worse off)."""
        return {}

    def frame_budget(self, seconds: float | None) -> contextlib.AbstractContextManager[None]:
        """Within it, every reply wait ends ``seconds`` from now and no transaction starts
        after that (it raises :class:`ServoError` of kind :data:`OUT_OF_TIME`); None lifts
        an outer budget. A frame's reads then cost at most the rest of its frame, never the
        next one. A bus without timeouts of its own (a fake) has nothing to bound."""
        return contextlib.nullcontext()

    def has_frame_time(self) -> bool:
        """Whether the current frame's budget leaves time for one more transaction."""
        return True

    def take_rejoined(self) -> dict[str, float]:
        """Servos that rejoined since the last call (lost, then recovered), with their
        measured positions in ticks: the player restarts their limiter there."""
        return {}

    @abc.abstractmethod
    def read_hardware_error(self, name: str) -> list[str]:
        """Names of the hardware error bits servo ``name`` reports (empty: healthy)."""

    def limp_reason(self, name: str, *, retries: int | None = None) -> str:
        """Why servo ``name`` holds nothing whatever its Torque Enable says ('' if it holds):
        a hardware error it reports (an alarm shutdown drops its output)."""
        del retries  # the default asks through read_hardware_error, with its own retries
        errors = self.read_hardware_error(name)
        return f"hardware error {','.join(errors)}" if errors else ""

    def port_gone(self) -> str | None:
        """Why the operating system says the port is gone, or None while it is there."""
        return None

    @abc.abstractmethod
    def close(self, torque_off: bool | None = None) -> None:
        """Close the port; ``torque_off`` overrides the bus's configured choice."""

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
