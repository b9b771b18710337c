"""The head's bus as a session: bring-up, the players of its utterances, the exit policy.

:class:`BusSession` is opened once (:meth:`BusSession.open`, or ``with``) and serves any
number of utterances, each with its own :meth:`BusSession.player`; :meth:`BusSession.close`
applies the head file's exit policy. With the port ``sim`` the simulator is started
in-process on a pty (:func:`talkinghead.stages.simulator.start_sim`) and the real
dynamixel-sdk connects to it, exactly as to an adapter. :func:`connected` is a bus without
the exit policy (``torque``, ``calibrate``); :func:`safety_error`, :func:`run_ended` and
:func:`ended_by` say how a run on a session ended.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable, Iterator, Sequence
from types import TracebackType
from typing import Any

import numpy as np

from controller.bus import BusError, PortGone
from controller.config import HeadConfig
from controller.dxl import DynamixelBus
from controller.dxl.serial_port import is_url
from controller.exit_policy import (
    ExitOutcome,
    TorqueUnconfirmed,
    apply_exit_policy,
    restore_torque,
)
from controller.goalplan import GoalPlan
from controller.guardian import Guardian
from controller.mapping import ServoMap
from controller.player import Player
from controller.safety import SafetyLimiter
from synthesis.types import PARAMETERS
from talkinghead.report import Counters
from talkinghead.signals import SHUTDOWN_DEADLINE_S, signals_deferred
from talkinghead.stages.playback import quick_thread_switches

log = logging.getLogger(__name__)


@contextlib.contextmanager
def connected(
    head: HeadConfig, port: str | None = None, *, setup: bool = True
) -> Iterator[DynamixelBus]:
    """A bus to ``head`` on ``port`` (default the head's; ``sim`` starts the simulator).

    With ``setup`` the servos are checked and their limits written (:meth:`connect`); a
    setup that does not finish (a signal, a fault) gives each servo it switched off its
    torque back as it was (:func:`controller.exit_policy.restore_torque`).
    On leaving, the port is closed with torque left as it is, and the simulator stopped.
    """
    port = port or head.bus.port
    server = None
    if port == "sim":
        from talkinghead.stages.simulator import start_sim  # the sim only when asked for

        server, head = start_sim(head, {})
        port = head.bus.port
    try:
        bus = DynamixelBus.for_head(head, port, torque_off_on_close=False)
        try:
            if setup:
                try:
                    bus.connect()
                except BaseException:
                    with signals_deferred(SHUTDOWN_DEADLINE_S):  # a second Ctrl-C waits
                        restore_torque(bus, head.bus.exit_deadline_s)
                    raise
            yield bus
        finally:
            bus.close()
    finally:
        if server is not None:
            server.stop()


def spawn_guardian(port: str) -> Guardian | None:
    """A guardian (:mod:`controller.guardian`) for a head on ``port``, not yet armed; None
    for the in-process simulator (it dies with this process: nothing to guard) or when it
    cannot be started (warned about)."""
    if port == "sim" or is_url(port):  # a URL (sim://) may be this process's own
        return None
    try:
        return Guardian.spawn()
    except OSError as exc:
        log.warning("no guardian for the head (%s): a kill -9 leaves it as it is", exc)
        return None


def _apply_exit(
    action: str, player: Player | None, bus: DynamixelBus | None, gone: bool = False
) -> ExitOutcome:
    """Leave the head as ``action`` says, confirmed servo by servo (see controller.exit_policy)."""
    deadline = bus.config.exit_deadline_s if bus is not None else 1.0
    return apply_exit_policy(bus, action, player=player, port_gone=gone, deadline_s=deadline)


class HeadDegraded(BusError):
    """Servos could not be set up and the head file does not allow running degraded."""

    kind = "head_degraded"


class ServoLimp(BusError):
    """Servos read back limp at the end: a hardware error (alarm) dropped their output."""

    kind = "servo_limp"


def safety_error(bus: DynamixelBus | None, outcome: ExitOutcome | None) -> BusError | None:
    """The error a run ends with when its servos were not all set up, or not left confirmed,
    or left limp.

    A servo whose torque could not be confirmed at exit, or that is limp, is also a warning
    on stderr.
    """
    if outcome is not None and outcome.unconfirmed:
        names = ", ".join(outcome.unconfirmed)
        log.warning(
            "after %s the torque of %s could not be confirmed; check those servos",
            outcome.action,
            names,
        )
        return TorqueUnconfirmed(
            f"after {outcome.action}, the torque of {names} could not be confirmed "
            f"(no read-back within {outcome.deadline_s:g} s); check those servos"
        )
    if outcome is not None and outcome.limp:
        limp = "; ".join(f"{n}: {outcome.servos[n].note}" for n in outcome.limp)
        log.warning("after %s these servos are limp: %s", outcome.action, limp)
        return ServoLimp(
            f"after {outcome.action}, servos are limp and hold nothing ({limp}); free what "
            "jams them or let them cool, then power them off and on"
        )
    if bus is not None and bus.setup_failures and not bus.config.allow_degraded:
        failed = "; ".join(f"{f.servo}: {f.reason} (torque {f.torque})" for f in bus.setup_failures)
        return HeadDegraded(
            f"servos could not be set up ({failed}); the head ran without them. Set "
            "[bus] allow_degraded = true in the head file to accept that"
        )
    return None


def add_bus_fields(
    report: dict[str, Any], bus: DynamixelBus | None, outcome: ExitOutcome | None
) -> None:
    """Put the exit policy's ``torque``, the ``setup`` and the bus's reply ledger, recovery
    and watchdog blocks into a report built from a fault log alone (``mimic``'s; ``say``'s
    has them from its :class:`~talkinghead.report.Counters`)."""
    counters = Counters.take(None, bus)
    report["torque"] = outcome.as_dict() if outcome is not None else None
    report["setup"] = counters.setup()
    faults = counters.faults()
    for key in ("replies", "recovery", "bus_watchdog"):
        report["faults"][key] = faults[key]


def run_ended(
    session: BusSession, error: BaseException | None, interrupted: bool
) -> tuple[BaseException | None, str]:
    """The error a run on ``session`` ends with and how it ended (:func:`ended_by`): an
    interrupt noted (``interrupted``) that a library swallowed still ends it as interrupted,
    and servos not set up or not left confirmed are its error when nothing else is."""
    if interrupted and error is None:  # a library swallowed it: stop all the same
        error = KeyboardInterrupt()
    swallowed = isinstance(error, KeyboardInterrupt) and session.ended == "finished"
    ended = "interrupted" if swallowed else session.ended or ended_by(error)
    return error or safety_error(session.bus, session.exit_outcome), ended


def ended_by(exc: BaseException | None) -> str:
    """How a run ended, for the report: ``finished``, ``interrupted``, ``bus_fault``, ``error``."""
    if exc is None:
        return "finished"
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted"
    return "bus_fault" if isinstance(exc, BusError) else "error"


class BusSession:
    """The head's bus, brought up once and held for any number of utterances.

    :meth:`open` (or entering) starts the in-process simulator when the port is ``sim``,
    connects (checks the servos and writes their position limits), starts the safety
    limiter from the present positions and turns torque on. :meth:`close` (or leaving)
    applies the head file's exit policy: ``on_exit`` after a normal end or Ctrl-C
    (``KeyboardInterrupt``), ``on_fault`` after any other
    exception, carried out servo by servo and confirmed by read-back
    (:func:`controller.exit_policy.apply_exit_policy`; nothing is tried only when the OS
    says the port is gone); then the port is closed and the simulator stopped. A bring-up
    that fails part-way applies ``on_fault`` the same way. While the policy runs, SIGINT
    and SIGTERM are deferred (up to ``exit_deadline_s``) and listed in
    :attr:`signals_deferred`. The exception is never swallowed; :attr:`ended`,
    :attr:`exit_action`, :attr:`exit_outcome` (each servo's torque, confirmed or not) and
    :attr:`sim_stats` tell what happened.
    """

    def __init__(
        self,
        head: HeadConfig,
        port: str | None = None,
        *,
        sim_options: dict[str, Any] | None = None,
        clock: Callable[[], float] = time.monotonic,
        exit_deadline_s: float = SHUTDOWN_DEADLINE_S,
        guardian: Guardian | None = None,
        sleep: Callable[[float], None] = time.sleep,
        names: Sequence[str] = PARAMETERS,
    ) -> None:
        """``guardian``: one spawned earlier (:func:`spawn_guardian`), to arm at bring-up.
        ``clock`` and ``sleep`` pace the players (a simulator's clock in tests)."""
        self.port = port or head.bus.port
        self.exit_deadline_s = exit_deadline_s
        self.signals_deferred: list[str] = []  # SIGINT/SIGTERM that came during the exit
        self.head = head if self.port == "sim" else head.with_port(self.port)
        self.sim_options = dict(sim_options or {})
        self.clock = clock
        self.sleep = sleep
        # The parameter columns the players read (``mimic`` adds the expressions).
        self.servo_map = ServoMap(head.servos, names)
        self.limiter = SafetyLimiter(head.servos)
        self.bus: DynamixelBus | None = None
        self.server: Any = None
        self.bus_info: dict[str, Any] = {
            "port": self.port,
            "kind": "sim" if self.port == "sim" else "serial",
        }
        self.ended: str | None = None
        self.exit_action = "none"
        self.exit_outcome: ExitOutcome | None = None
        self.sim_stats: Any = None
        self.guardian = guardian
        self._exit_player: Player | None = None
        self._switches = quick_thread_switches(self.port == "sim")

    def open(self) -> BusSession:
        """Bring the head up (see the class docstring); a bring-up that fails part-way is
        closed with its error (``on_fault``) and the error raised."""
        self._switches.__enter__()
        try:
            self._bring_up()
        except BaseException as exc:
            self.close(exc)
            raise
        return self

    def close(self, exc: BaseException | None = None) -> None:
        """Apply the exit policy (``on_exit`` without ``exc`` or for an interrupt,
        ``on_fault`` for any other), close the port, stop the simulator."""
        self._leave(exc)

    def __enter__(self) -> BusSession:
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close(exc)

    def _bring_up(self) -> None:
        if self.port == "sim":
            # Imported here: a head on a real port loads no simulator (4 MB).
            from talkinghead.stages.simulator import start_sim

            self.server, self.head = start_sim(self.head, self.sim_options)
            self.bus_info["pty"] = self.head.bus.port
        head = self.head
        self.bus = DynamixelBus.for_head(
            head, torque_off_on_close=head.bus.on_exit == "torque_off", clock=self.clock
        )
        self.bus_info.update(baudrate=head.bus.baudrate, latency_ms=head.bus.latency_timer_ms)
        self.bus.connect()
        self.bus_info["limits_written"] = list(self.bus.limits_written)
        states = self.bus.read_states()
        self.limiter.reset([states[n].position if n in states else np.nan for n in head.names])
        self.bus.set_torque(True)
        self._exit_player = self.player()
        self._arm_guardian()

    def spawn_guardian(self) -> None:
        """Start the process that carries out ``on_exit`` if this one dies without a clean
        exit (:mod:`controller.guardian`); early, so its start-up overlaps this one's. It is
        armed once the bus is up. An in-process simulator dies with this process: nothing
        to guard. Whoever calls this calls :meth:`release_guardian` when done."""
        if self.guardian is None:
            self.guardian = spawn_guardian(self.port)

    def release_guardian(self) -> None:
        """This process's exit policy is done (or its bus never came up): the guardian goes."""
        if self.guardian is not None:
            self.guardian.release()
            self.guardian = None

    def _arm_guardian(self) -> None:
        if self.port == "sim" or is_url(self.port):
            self.bus_info["guardian"] = {"pid": None, "reason": "in-process simulator"}
            return
        self.spawn_guardian()
        if self.guardian is None:
            self.bus_info["guardian"] = {"pid": None, "reason": "it could not be started"}
            return
        try:
            self.guardian.arm(self.head)
        except OSError as exc:
            log.warning("the guardian is gone (%s): a kill -9 leaves the head as it is", exc)
            self.bus_info["guardian"] = {"pid": None, "reason": f"it ended: {exc}"}
            self.release_guardian()
            return
        self.bus_info["guardian"] = {"pid": self.guardian.pid}

    def player(
        self,
        on_frame: Callable[[np.ndarray, np.ndarray], None] | None = None,
        plan: GoalPlan | None = None,
    ) -> Player:
        """A player for one utterance (its own recording), sharing the bus and the limiter.

        The limiter carries over between utterances, so the first goal of the next one is
        rate limited from the last goal of this one. With ``plan`` the goals come from it.
        The exit policy's move to neutral is made by the latest player (planned, if it is).
        """
        if self.bus is None:
            raise RuntimeError("the head session is not brought up")
        self._exit_player = Player(
            self.head,
            self.bus,
            self.servo_map,
            self.limiter,
            clock=self.clock,
            sleep=self.sleep,
            on_frame=on_frame,
            plan=plan,
        )
        return self._exit_player

    def _leave(self, exc: BaseException | None) -> None:
        self.ended = ended_by(exc)
        policy = self.head.bus.on_exit if exc is None or self.ended == "interrupted" else None
        # A second Ctrl-C or SIGTERM must not cut the exit policy short: deferred, noted.
        with signals_deferred(self.exit_deadline_s) as deferred:
            try:
                log.info("exit policy: %s", policy or f"{self.head.bus.on_fault} (on_fault)")
                self.exit_outcome = _apply_exit(
                    policy or self.head.bus.on_fault,
                    self._exit_player,
                    self.bus,
                    gone=isinstance(exc, PortGone),
                )
                self.exit_action = self.exit_outcome.summary
                self.release_guardian()  # done: the guardian has nothing left to do
            finally:
                try:
                    if self.server is not None:
                        self.sim_stats = self.server.stop()
                        self.server = None
                finally:
                    self._switches.__exit__(None, None, None)
        self.signals_deferred.extend(deferred.received)
