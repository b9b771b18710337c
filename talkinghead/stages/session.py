"""``talkinghead say`` as a composition of reusable stages.

- Bus bring-up and exit policy: :class:`BusSession`, a context manager. With the port
  ``sim`` the simulator is started in-process on a pty and the real dynamixel-sdk connects to
  it, exactly as to an adapter. Torque is left as ``on_exit`` says on a normal end and on
  Ctrl-C, as ``on_fault`` says after a bus fault or an exception. One session can serve many
  utterances: each gets its own :meth:`BusSession.player` (and recording).
- Synthesis: :class:`talkinghead.stages.producer.SynthesisProducer`, text → one
  :class:`~synthesis.timeline.Timeline` per utterance, sentence by sentence, in a thread.
- Playback: :func:`play_utterance` plays one timeline on a player with an audio sink.
- Outputs: :mod:`talkinghead.stages.outputs` (window, audio file, video), :mod:`talkinghead.report`.

:func:`say` chains them for one utterance; the report is written in every case.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from controller.bus import BusError, PortGone
from controller.config import HeadConfig, load_head
from controller.dxl import DynamixelBus
from controller.dxl.serial_port import is_url
from controller.exit_policy import (
    ExitOutcome,
    TorqueUnconfirmed,
    apply_exit_policy,
    restore_torque,
)
from controller.fidelity import fidelity_report
from controller.goalplan import GoalPlan
from controller.guardian import Guardian
from controller.mapping import ServoMap
from controller.mirror import measured_trajectory, tracking_report
from controller.player import Player, Recording
from controller.safety import SafetyLimiter
from synthesis.timeline import Timeline
from synthesis.types import PARAMETERS, Trajectory
from talkinghead.atomic import OutputError, replacing, temp_beside
from talkinghead.progress import Progress, Ticker
from talkinghead.report import build_report, jsonable, write_report
from talkinghead.signals import SHUTDOWN_DEADLINE_S, interrupts_noted, signals_deferred
from talkinghead.stages.audio import AudioSink, WavWriter, choose_sink
from talkinghead.stages.outputs import MIRRORS, WINDOWS, open_window, write_video
from talkinghead.stages.producer import SynthesisProducer, split_sentences
from talkinghead.validate import (
    check_language,
    check_output,
    check_text,
    read_trajectory,
)

log = logging.getLogger(__name__)

SIM_LATENCY_MS = 8.0
"""Receive allowance on the simulator's pty: no USB latency timer to wait for."""

FIRST_SENTENCE_TIMEOUT_S = 120.0
"""How long playback waits for the first synthesized sentence."""

__all__ = [
    "SIM_LATENCY_MS",
    "BusSession",
    "SayOptions",
    "SayResult",
    "add_bus_fields",
    "connected",
    "plan_fields",
    "play_utterance",
    "render_video",
    "run_ended",
    "say",
    "split_sentences",
]


@dataclass
class SayOptions:
    """Inputs of one ``say`` run (``text`` xor ``trajectory``; with ``speech``, the recorded
    voice that says ``text``: :mod:`talkinghead.stages.speech`)."""

    text: str | None = None
    trajectory: Path | None = None
    speech: Path | None = None
    language: str = "cs"
    model: str | None = None
    trust_model: bool = False  # let a pickle/joblib model file load (it can run code)
    head: Path | None = None
    bus: str | None = None
    video: Path | None = None
    audio: Path | None = None
    report: Path | None = None
    sink: str = "auto"
    mirror: str = "both"  # video: "commanded", "measured" (the digital twin) or "both"
    window: str | None = None  # live window: "measured", "commanded", or None for none
    plan: bool = True  # plan goals within the servos' limits (False: lead times, limiter)
    sim_options: dict[str, Any] = field(default_factory=dict)


@dataclass
class SayResult:
    """The report, and the error that ended the run early (``None`` if it finished)."""

    report: dict[str, Any]
    error: BaseException | None = None
    recording: Recording | None = None
    timeline: Timeline | None = None
    output_errors: list[str] = field(default_factory=list)  # outputs not written, and why
    report_written: bool = False


@contextlib.contextmanager
def _quick_thread_switches(enabled: bool) -> Iterator[None]:
    """With the simulator in this process, let threads take turns every 0.5 ms.

    The sim's thread needs the GIL to answer a packet; at Python's default 5 ms switch
    interval a busy synthesis thread can hold it past the SDK's receive timeout.
    """
    if not enabled:
        yield
        return
    old = sys.getswitchinterval()
    sys.setswitchinterval(0.0005)
    try:
        yield
    finally:
        sys.setswitchinterval(old)


def _start_sim(head: HeadConfig, options: dict[str, Any]) -> tuple[Any, HeadConfig]:
    """Start the simulator for ``head`` (its servos and ``[sim]`` table: faults, wire timing).

    Returns the running server and the head re-pointed at its pty, with the receive
    allowance of a pty (no USB latency timer).
    """
    from talkinghead.stages.simulator import server_for_head

    server = server_for_head(head, **options)
    path = server.start()
    latency = min(head.bus.latency_timer_ms, SIM_LATENCY_MS)
    return server, head.with_bus(port=path, latency_timer_ms=latency)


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
        server, head = _start_sim(head, {})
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


def exit_fields(bus: DynamixelBus | None, outcome: ExitOutcome | None) -> dict[str, Any]:
    """The report fields of the exit policy and the setup: ``torque`` and ``setup``."""
    return {
        "torque": outcome.as_dict() if outcome is not None else None,
        "setup": {
            "failures": [f.as_dict() for f in bus.setup_failures] if bus else [],
            "allow_degraded": bus.config.allow_degraded if bus else None,
        },
    }


def add_bus_fields(
    report: dict[str, Any], bus: DynamixelBus | None, outcome: ExitOutcome | None
) -> None:
    """Put the exit policy's and the setup's fields (:func:`exit_fields`) and the bus's reply
    ledger and recovery counts into ``report`` (whose ``faults`` block is there)."""
    report.update(exit_fields(bus, outcome))
    report["faults"]["replies"] = bus.faults.replies.as_dict() if bus else None
    report["faults"]["recovery"] = bus.recovery.as_dict() if bus else None
    report["faults"]["bus_watchdog"] = bus.watchdog.as_dict() if bus else None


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

    Entering starts the in-process simulator when the port is ``sim``, connects (checks the
    servos and writes their position limits), starts the safety limiter from the present
    positions and turns torque on. Leaving applies the head file's exit policy: ``on_exit``
    after a normal end or Ctrl-C (``KeyboardInterrupt``), ``on_fault`` after any other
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
        self._switches = _quick_thread_switches(self.port == "sim")

    def __enter__(self) -> BusSession:
        self._switches.__enter__()
        try:
            self._bring_up()
        except BaseException as exc:
            self._leave(exc)
            raise
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self._leave(exc)

    def _bring_up(self) -> None:
        if self.port == "sim":
            self.server, self.head = _start_sim(self.head, self.sim_options)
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


def play_utterance(
    player: Player,
    timeline: Timeline,
    producer: SynthesisProducer,
    sink: AudioSink,
    clock: Callable[[], float] = time.monotonic,
) -> float:
    """Play one utterance from its first synthesized sentence to the end of its timeline.

    The audio starts with the servo frame at t = 0 (t0 on ``clock``, returned); with a plan
    the servos may start its lead-in earlier. Raises what the producer failed with, after
    the played part.
    """
    if not timeline.wait_first(timeout=FIRST_SENTENCE_TIMEOUT_S):
        raise timeline.error or RuntimeError("synthesis produced nothing")
    lead = 0.0
    if player.plan is not None:  # plan what is there before the clock starts
        lim = player.limiter
        player.plan.start(timeline, lim.last, lim.velocity * player.period)
        lead = player.plan.lead_in  # the servos start this much before the audio
    t0 = clock() + lead
    producer.playing(t0)
    try:
        log.info("playback started on %s (audio: %s)", player.head.bus.port, sink.choice.kind)
        player.play(timeline, t0, at_zero=lambda: sink.start(timeline))
    finally:
        sink.stop()
    if timeline.error is not None:
        raise timeline.error
    return t0


def plan_fields(
    plan: GoalPlan | None,
    servo_map: ServoMap,
    recording: Recording | None,
    timeline: Timeline | None,
) -> dict[str, Any]:
    """The report's ``plan`` and ``fidelity`` blocks of one utterance (``say`` and ``serve``):
    the plan's summary (``{"mode": "off"}`` without one), and the measured twin of
    ``recording`` against ``timeline`` through ``servo_map`` (``None`` if nothing played)."""
    fidelity = None
    if recording is not None and timeline is not None:
        fidelity = fidelity_report(servo_map, recording, timeline)
    return {"plan": {"mode": "off"} if plan is None else plan.summary(), "fidelity": fidelity}


@dataclass
class _Plan:
    """What ``say`` checked before touching anything: the head, the input, the outputs."""

    head: HeadConfig
    trajectory: Trajectory | None
    model: Any
    voice: Any = None  # talkinghead.stages.speech.Voice: the recording, aligned to its text


def _check(opts: SayOptions) -> _Plan:
    """Refuse bad input before the bus is touched: every check of ``say`` is here."""
    if (opts.text is None) == (opts.trajectory is None):
        raise ValueError("give either TEXT or --trajectory IN.csv, not both or neither")
    if opts.mirror not in MIRRORS:
        raise ValueError(f"--mirror {opts.mirror!r}: use one of {', '.join(MIRRORS)}")
    if opts.window is not None and opts.window not in WINDOWS:
        raise ValueError(f"--window {opts.window!r}: use one of {', '.join(WINDOWS)}")
    check_output(opts.video, "--video", (".mp4",))
    check_output(opts.audio, "--audio", (".wav",))
    check_output(opts.report, "--report", (".json",))
    head = load_head(opts.head)
    trajectory, model, voice = None, None, None
    if opts.trajectory is not None:
        trajectory = read_trajectory(opts.trajectory)
    elif opts.speech is not None:  # aligned now: a wrong text is refused before the bus
        from synthesis.models import load_model
        from talkinghead.stages.speech import load_voice

        check_language(opts.language)
        model = load_model(opts.model, trust=opts.trust_model)
        voice = load_voice(opts.speech, opts.text or "", opts.language)
    else:
        check_language(opts.language)
        check_text(opts.text or "", language=opts.language)
        from synthesis.models import load_model

        model = load_model(opts.model, trust=opts.trust_model)
    return _Plan(head, trajectory, model, voice)


def _finish_audio(writer: WavWriter | None, errors: list[str]) -> bool:
    """Close the audio file; False (and the reason in ``errors``) if it could not be written."""
    if writer is None:
        return False
    try:
        writer.finish()
    except OutputError as exc:
        errors.append(str(exc))
        return False
    return True


def render_video(
    path: Path,
    mirror: str,
    timeline: Timeline,
    measured: Trajectory | None,
    audio: Path | None,
    *,
    blink: bool = True,
) -> dict[str, Any]:
    """Render the video into a file beside ``path`` and rename it into place; a SIGINT
    or SIGTERM meanwhile raises ``KeyboardInterrupt`` and leaves no file."""
    with interrupts_noted() as noted:
        log.info("rendering video %s", path)
        try:
            with replacing(path, "video") as tmp, Progress("video", unit="frames") as bar:
                info = write_video(tmp, timeline, measured, audio, mirror, bar.update, blink)
                if noted.interrupted:  # the renderer swallowed it: stop all the same
                    raise KeyboardInterrupt
        except Exception:
            # An interrupt that lands in a library (a lazy import cut short, say) can
            # surface as another error: it is still the interrupt.
            if noted.interrupted:
                raise KeyboardInterrupt from None
            raise
    return info


def _played(
    recording: Recording, timeline: Timeline
) -> Callable[[], tuple[float, float | None, str | None]]:
    """The playback's progress for a :class:`~talkinghead.progress.Ticker`: seconds of servo
    frames sent of the seconds synthesized so far."""

    def poll() -> tuple[float, float | None, str | None]:
        played = float(recording.times[-1]) if len(recording.times) else 0.0
        note = None if timeline.closed else "synthesizing"
        return max(0.0, played), timeline.end or None, note

    return poll


def say(
    opts: SayOptions,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> SayResult:
    """Run one ``say``; never raises for a bus fault or an output that failed (the result
    carries it). Bad input raises ``ValueError`` before anything is touched. ``clock`` and
    ``sleep`` pace it (tests run it on a simulator's own clock, ``tests/harness/sim_time.py``)."""
    t_start = clock()
    checked = _check(opts)
    head = checked.head
    # Sentences whose audio every reader (WAV file, sound card) has passed are dropped.
    timeline = Timeline(keep_audio=False)
    # Without a sound card the audio goes to --audio, only into the video, or nowhere: said.
    into_video = f"the video {opts.video}" if opts.video is not None else None
    sink = choose_sink(opts.audio, opts.sink, elsewhere=into_video)
    sink.bind(timeline)
    plan = GoalPlan(head, ServoMap(head.servos)) if opts.plan else None
    voice = checked.voice
    producer = SynthesisProducer(
        timeline,
        text=opts.text if voice is None else None,
        trajectory=checked.trajectory,
        utterance=None if voice is None else voice.utterance,
        language=opts.language,
        model=checked.model,
        period=head.bus.period,
        clock=clock,
        on_append=None if plan is None else plan.extend,
    )
    session = BusSession(head, opts.bus, sim_options=opts.sim_options, clock=clock, sleep=sleep)
    session.spawn_guardian()  # it loads while the first sentence is synthesized
    recording: Recording | None = None
    window: Any = None
    error: BaseException | None = None
    errors: list[str] = []
    video_info: dict[str, Any] | None = None
    audio_path, audio_tmp, writer = opts.audio, None, None
    try:
        with interrupts_noted() as noted:
            if opts.video is not None and audio_path is None:  # the video's sound track
                audio_path = audio_tmp = temp_beside(opts.video.with_suffix(".wav"))
            writer = WavWriter(audio_path, timeline).start() if audio_path else None
            producer.start()
            # Before anything moves: a window that cannot open, or a first sentence that
            # cannot be synthesized, is bad input, not a bus fault.
            window, on_frame = (
                open_window(opts.window, session.servo_map) if opts.window else (None, None)
            )
            try:
                ready = timeline.wait_first(timeout=FIRST_SENTENCE_TIMEOUT_S)
            except KeyboardInterrupt as exc:  # before the bus: nothing to undo
                ready, error = True, exc
            if not ready:
                raise timeline.error or RuntimeError("synthesis produced nothing")
            try:
                if error is None:
                    with session:
                        player = session.player(on_frame, plan)
                        recording = player.recording
                        with Ticker(Progress("say", unit="s"), _played(recording, timeline)):
                            play_utterance(player, timeline, producer, sink, clock)
            except BaseException as exc:
                error = exc
            finally:
                producer.stop()
        error, ended = run_ended(session, error, noted.interrupted)
        interrupted = ended == "interrupted" or bool(session.signals_deferred)
        with signals_deferred() as deferred:
            audio_ok = _finish_audio(writer, errors)
        measured = measured_trajectory(session.servo_map, recording) if recording else None
        if opts.video is not None and not (interrupted or deferred.interrupted):
            try:
                video_info = render_video(
                    opts.video, opts.mirror, timeline, measured, audio_path if audio_ok else None
                )
            except KeyboardInterrupt as exc:  # stops the video, not the report
                error, ended = error or exc, "interrupted"
                errors.append(f"video {opts.video} not written: interrupted")
            except Exception as exc:  # the report must still be written
                error = error or exc
                errors.append(f"video {opts.video} not written: {exc}")
                ended = ended if ended != "finished" else "video_failed"
        if errors and ended == "finished":
            ended = "output_failed"
    finally:
        session.release_guardian()  # a bus that never came up (bad input, Ctrl-C before)
        producer.stop()
        if writer is not None:
            writer.abort()  # no-op after finish: removes only a temporary file
        if audio_tmp is not None:
            audio_tmp.unlink(missing_ok=True)
        if window is not None:
            window.close()
    signals = [*session.signals_deferred, *deferred.received]
    if errors and error is None:
        error = OutputError("; ".join(errors))
    bus = session.bus
    first = recording.first_frame_clock if recording else None
    # Building and writing the report are not to be interrupted either.
    with signals_deferred() as deferred_report:
        report = build_report(
            timeline=timeline,
            language=opts.language,
            recording=recording,
            limiter=session.limiter,
            faults=bus.faults if bus else None,
            lost=bus.lost if bus else (),
            tracking=tracking_report(session.servo_map, recording) if recording else None,
            audio_sink={
                "kind": sink.choice.kind,
                "reason": sink.choice.reason,
                "device": sink.choice.device,
            },
            time_to_first_motion=None if first is None else first - t_start,
            video=video_info,
            bus=session.bus_info,
            exit_info={"ended": ended, "action": session.exit_action},
            error=None if error is None else f"{type(error).__name__}: {error}",
            sim_stats=jsonable(session.sim_stats),
            t_start=t_start,
            window=None if window is None else {"mode": opts.window, "draws": window.draws},
            synthesis={
                "skipped": producer.skipped,
                "lookahead": producer.lookahead,
                "most_ahead": producer.most_ahead,
            },
            outputs={
                "audio": str(opts.audio) if opts.audio is not None and audio_ok else None,
                "video": str(opts.video) if video_info is not None else None,
                "errors": list(errors),
            },
            signals_deferred=signals,
            ending_fault=(error.kind, str(error)) if isinstance(error, BusError) else None,
            **plan_fields(plan, session.servo_map, recording, timeline),
        )
        add_bus_fields(report, bus, session.exit_outcome)
        if voice is not None:
            report["speech"] = voice.report()
        # On the run's clock (time.monotonic, which other processes share, unless a test
        # gives another): a caller can time first motion from its own start.
        report["clock_s"] = {"start": t_start, "first_motion": first}
        written = False
        if opts.report is not None:
            try:
                write_report(opts.report, report)
                written = True
            except OutputError as exc:
                errors.append(str(exc))
    if errors and (error is None or isinstance(error, OutputError)):
        error = OutputError("; ".join(errors))  # every output that failed, in one line
    if (signals or deferred_report.received) and not isinstance(error, KeyboardInterrupt):
        error = KeyboardInterrupt()  # asked to stop during the shutdown: exit as interrupted
    return SayResult(
        report, error, recording, timeline, output_errors=errors, report_written=written
    )
