"""The service's motion thread: the one owner of the bus, playing one episode after another.

:class:`MotionLoop` opens a :class:`~talkinghead.stages.bus.BusSession` (with ``sim`` the
simulator in this process), plays episodes through its one limiter, and on a bus fault
closes it with ``on_fault`` applied, marks the service ``fault`` and opens a new one when
the port answers again. Each episode is one :class:`~controller.player.Player` run:

- an utterance, as soon as its first sentence is synthesized; with a plan it starts from
  the limiter's last goals and velocity, the servos the plan's lead-in before the audio;
- idle (breathing, blinks, gaze) in chunks of :data:`IDLE_CHUNK_S` while nothing is ready;
- with idle off, a ramp to rest after each utterance, then a hold that only polls;
- control (``WS /control``) while a client streams frames, until its values have eased
  back to the idle motion (:class:`~talkinghead.serve.control.ControlTimeline`). Speech
  has priority: a ready utterance ends a control episode, which resumes after it.

Frames of consecutive episodes keep at least one servo period apart, so the limiter's rate
limit holds across hand-overs.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from controller.bus import BusError
from controller.dxl import DynamixelBus
from controller.guardian import Guardian
from controller.player import Player
from synthesis.idle import IDLE_EXPRESSIONS
from talkinghead.report import Counters
from talkinghead.serve.control import ControlTimeline
from talkinghead.serve.jobs import Job
from talkinghead.serve.live import NAMES, FramePublisher, LiveTimeline, rest_timeline
from talkinghead.serve.logs import note_lateness
from talkinghead.stages.audio import AudioSink, WavSink, choose_sink
from talkinghead.stages.bus import BusSession
from talkinghead.stages.words import WordCursor

if TYPE_CHECKING:
    from talkinghead.serve.service import LiveService

log = logging.getLogger(__name__)

IDLE_CHUNK_S = 10.0
"""Length of one idle episode (a fresh recording each, so memory stays bounded)."""

REST_MAX_S = 3.0
"""Longest ramp to rest after an utterance or a stop (idle off)."""

REST_TOLERANCE = 3.0
"""Ticks within which a servo counts as at rest."""

HOLD_POLL_S = 0.2
"""How often the servos are read while the head holds still (idle off, nothing queued)."""


class MotionLoop:
    """The motion thread of ``service`` (:meth:`start` it once; it ends on :attr:`shutdown`)."""

    def __init__(self, service: LiveService) -> None:
        self.service = service
        # What the service holds and never replaces, read on every frame.
        self.options = service.options
        self.clock = service.clock
        self.epoch = service.epoch
        self.head = service.head
        self.port = service.port
        self.period = service.period
        self.idle = service.idle
        self.idle_on = service.idle_on
        self.servo_map = service.servo_map
        self.telemetry = service.telemetry
        self.health = service.health
        self.hub = service.hub
        self.jobs = service.jobs
        self.control = service.control
        expressions = [NAMES.index(n) for n in IDLE_EXPRESSIONS]
        # Whether a servo follows blink or gaze: the plan then samples the idle motion.
        self._expression_servos = bool(np.any(self.servo_map.weights[:, expressions]))
        self.publisher = FramePublisher(
            self.hub, self.servo_map, self.clock, self.epoch, self._frame_extras
        )
        self.session: BusSession | None = None
        self.guardian: Guardian | None = None  # spawned by the service, armed at bring-up
        self.reconnects = 0
        self.shutdown = threading.Event()
        self.started = threading.Event()
        self.startup_error: BaseException | None = None
        self._episode_stop = threading.Event()
        self._work = threading.Event()
        self._last_frame = -np.inf
        self._needs_rest = False
        self._no_sound: str | None = None
        self._idle_since: float | None = None
        self._control_since: float | None = None  # when control took over (None: not in it)
        self._thread = threading.Thread(target=self.run, name="head-motion", daemon=True)

    def start(self) -> None:
        """Start the thread (it brings the head up; :attr:`started` is set once it has, or
        once the first bring-up failed, :attr:`startup_error`)."""
        self._thread.start()

    @property
    def running(self) -> bool:
        """True while the thread runs (it holds the bus)."""
        return self._thread.is_alive()

    def join(self, timeout: float) -> None:
        """Wait up to ``timeout`` seconds for the thread to end."""
        if self._thread.is_alive():
            self._thread.join(timeout)

    def wake(self) -> None:
        """End the current idle, rest or hold episode at its next frame: work has come."""
        self._episode_stop.set()
        self._work.set()

    def lost(self) -> list[str]:
        """The servos the open session's bus has lost."""
        session = self.session
        return list(session.bus.lost) if session is not None and session.bus else []

    def _frame_extras(self) -> dict[str, object]:
        extras: dict[str, object] = {
            "servos": self.telemetry.bars(),
            "lost": self.lost(),
            "loop": self.service.loop_brief(),
        }
        if self.control.playing:  # a control episode's frames (the publisher says "idle")
            extras["state"] = "control"
        return extras

    def _failed(self, job: Job, error: BaseException) -> None:
        self.service.finish(job, "failed", error=error)

    def run(self) -> None:
        first = True
        while not self.shutdown.is_set():
            session = BusSession(
                self.head,
                self.port,
                sim_options=self.options.sim_options,
                clock=self.clock,
                guardian=self.guardian,
            )
            self.guardian = None  # a reconnect's session starts its own
            try:
                session.open()
            except BaseException as exc:
                if first:
                    self.startup_error = exc
                    self.started.set()
                    return
                self.service.set_state("fault", f"{type(exc).__name__}: {exc}")
                self.shutdown.wait(self.options.reconnect_s)
                continue
            if not first:
                self.reconnects += 1
            first = False
            self.session = session
            self.telemetry.reset()
            self.health.reset()
            self._last_frame = -np.inf
            self.service.set_state("idle")
            self.started.set()
            try:
                self._serve(session)
            except BusError as exc:
                log.warning("bus fault: %s", exc)
                self._fault(exc)
                session.close(exc)
                self.service.set_state("fault", f"{type(exc).__name__}: {exc}")
                self.hub.publish(
                    {"type": "fault", "error": str(exc), "action": session.exit_action}
                )
                continue
            except BaseException as exc:  # a bug must not leave the head without its policy
                log.exception("motion thread failed")
                self._fault(exc)  # its utterance is reported failed, not left speaking
                session.close(exc)
                self.service.set_state("fault", f"{type(exc).__name__}: {exc}")
                self.shutdown.wait(self.options.reconnect_s)
                continue
            session.close()
            self.service.set_state("stopped")
            return

    def _fault(self, exc: BaseException) -> None:
        """The current utterance failed with the bus; queued ones wait for the reconnect."""
        self._control_since = None  # a control still streaming takes over the new session anew
        job = self.jobs.take_current()
        if job is not None:
            self.service.finish(job, "failed", error=exc)

    def _serve(self, session: BusSession) -> None:
        while not self.shutdown.is_set():
            self._episode_stop.clear()
            self._work.clear()
            job = self.jobs.next_ready(self._failed)
            if job is not None:
                self._idle_since = self._control_since = None
                self._speak(session, job)
            elif self._control_since is not None or self.control.streaming():
                self._control(session)  # until handed back, or work comes
                continue
            elif self._needs_rest:
                self._needs_rest = False
                self._episode(
                    session,
                    rest_timeline(self.idle, REST_MAX_S, breathing=False, expressions=self.idle_on),
                    until_rest=True,
                )
            elif self.idle_on:
                chunk = rest_timeline(self.idle, IDLE_CHUNK_S, breathing=True)
                if self._idle_since is None:  # idle begins: breathing fades in from here
                    self._idle_since = self._frame_start() - self.epoch
                chunk.since = self._idle_since
                self._episode(session, chunk)
                continue
            else:
                self._hold(session)
            self._idle_since = None

    def _frame_start(self) -> float:
        # Never two frames closer than one period, across episodes: the rate limit holds.
        return max(self.clock(), self._last_frame + self.period)

    def _control(self, session: BusSession) -> None:
        """Follow ``WS /control`` from the idle motion's pose (its breathing, blinks and gaze
        go on under the columns not set) until the values are back on it."""
        start = self._frame_start() - self.epoch
        if self._control_since is None:  # take-over (not a resume after a wake-up)
            self._control_since = start
        if self._idle_since is None:  # breathing fades in from here, as idle's would
            self._idle_since = start
        timeline = ControlTimeline(
            self.control.follow,
            self.idle,
            idle_on=self.idle_on,
            since=self._control_since,
            breathing_since=self._idle_since,
        )
        self.control.playing = True
        try:
            self._episode(session, timeline)
        finally:
            self.control.playing = False
        self._needs_rest = not self.idle_on

    def _player(
        self,
        session: BusSession,
        timeline: LiveTimeline | ControlTimeline,
        job: Job | None,
        until_rest: bool,
        on_t: Callable[[float], None] | None = None,
    ) -> tuple[Player, threading.Event]:
        """A player for one episode (the job's plan, if it has one) and the event that stops
        it; ``on_t`` is told each frame's time on the timeline, after the frame is out."""
        stop = job.stop if job is not None else self._episode_stop
        bus = session.bus
        assert bus is not None
        rest = self.servo_map.ticks(np.zeros(len(NAMES)))
        holder: list[Player] = []
        skipped = [0]  # the player's skipped frames already counted

        def on_frame(commanded: np.ndarray, measured: np.ndarray) -> None:
            player = holder[0]
            rec = player.recording
            goals = rec.goals[-1]
            self.telemetry.frame(goals, player.last_states, bus.lost)
            self.telemetry.poll(bus)
            self._health_frame(bus, 1, rec.skipped - skipped[0])
            skipped[0] = rec.skipped
            self.publisher.frame(
                job.id if job else None, timeline, rec.times[-1], commanded, measured
            )
            if on_t is not None:
                on_t(rec.times[-1])
            if isinstance(timeline, ControlTimeline):
                timeline.follow.frame_sent()  # the frame's sample is out; the next adopts anew
                if timeline.weight <= 0.0 and not self.control.streaming():
                    self._control_since = None  # handed back: idle goes on from here
                    self.control.handed_back()
                    stop.set()
            if until_rest and np.all(np.abs(goals - rest) <= 1.0):
                ok = np.isfinite(measured)
                if np.all(np.abs(measured[ok] - rest[ok]) <= REST_TOLERANCE):
                    stop.set()

        player = Player(
            session.head,
            bus,
            self.servo_map,
            session.limiter,
            clock=self.clock,
            on_frame=on_frame,
            plan=job.plan if job is not None else None,
        )
        holder.append(player)
        return player, stop

    def _run(
        self,
        player: Player,
        timeline: LiveTimeline | ControlTimeline,
        t0: float,
        stop: threading.Event,
        at_zero: Callable[[], None] | None = None,
    ) -> None:
        try:
            player.play(timeline, t0, stop=stop, at_zero=at_zero)
        finally:
            rec = player.recording
            if rec.sent_at:
                self._last_frame = t0 + rec.sent_at[-1]

    def _episode(
        self,
        session: BusSession,
        timeline: LiveTimeline | ControlTimeline,
        until_rest: bool = False,
    ) -> None:
        player, stop = self._player(session, timeline, None, until_rest)
        t0 = self._frame_start()
        timeline.origin = t0 - self.epoch
        self._run(player, timeline, t0, stop)
        kind = "control" if isinstance(timeline, ControlTimeline) else "idle"
        note_lateness("rest" if until_rest else kind, player.recording)

    def _hold(self, session: BusSession) -> None:
        """Idle off and nothing to say: read the servos now and then, send nothing."""
        if self._work.wait(HOLD_POLL_S):
            return
        bus = session.bus
        assert bus is not None
        states = bus.read_states()
        self.telemetry.frame(None, states, bus.lost)
        self.telemetry.poll(bus)
        self._health_frame(bus, 0, 0)
        self.hub.publish(
            {
                "type": "status",
                "state": "idle",
                "servos": self.telemetry.bars(),
                "loop": self.service.loop_brief(),
            }
        )

    def _speak(self, session: BusSession, job: Job) -> None:
        """Play ``job``; its report counts what happened from its start to its end."""
        assert job.timeline is not None and job.producer is not None
        counted = Counters.take(session.limiter, session.bus)  # the utterance's window
        cursor = WordCursor(job.timeline)
        origin = [0.0]  # the audio's t = 0 on the service clock, once known

        def spoken_to(t: float) -> None:  # a ``word`` event as each word starts
            for index, word in cursor.advance(t):
                self.publisher.word(job.id, word, index, origin[0])

        player, stop = self._player(session, job.timeline, job, False, spoken_to)
        sink = self.sink()
        t0 = self._start_plan(session, job)
        origin[0] = t0 - self.epoch
        job.producer.playing(t0)
        timeline = job.timeline
        error: BaseException | None = None
        try:
            self._run(player, timeline, t0, stop, at_zero=lambda: sink.start(timeline))
        except BusError as exc:
            error = exc
            raise
        finally:
            sink.stop()
            rec = player.recording
            note_lateness(f"utterance {job.id}", rec)
            job.last_frame = t0 + rec.sent_at[-1] if rec.sent_at else None
            state = "stopped" if job.stop_requested is not None else "done"
            if error is not None:
                state = "failed"
            elif job.timeline.error is not None:
                error, state = job.timeline.error, "failed"
            self.jobs.played(job)
            self._needs_rest = not self.idle_on
            self.service.finish(
                job,
                state,
                error=error,
                player=player,
                sink=sink,
                session=session,
                counters=Counters.take(session.limiter, session.bus).since(counted),
            )

    def _start_plan(self, session: BusSession, job: Job) -> float:
        """Plan the job's first sentence (if it is planned) and return its t0 on the clock:
        its first frame a period after the last one sent, the audio the lead-in later."""
        assert job.timeline is not None
        # ``origin`` is the service-clock time of t = 0, at which the idle motion's blink and
        # gaze columns are read. Where a servo follows them the plan samples them, so it is
        # set before planning, from the first frame: with a lead-in, blinks and gaze then run
        # that much late through this utterance (a shift in phase; every goal is planned).
        # Where none does, nothing planned depends on it, and it is set to the audio's t = 0.
        job.timeline.origin = self._frame_start() - self.epoch
        if job.plan is None:
            return job.timeline.origin + self.epoch
        limiter = session.limiter
        # From the goals and velocity the limiter left (idle, rest or the last utterance).
        job.plan.start(job.timeline, limiter.last, limiter.velocity * self.period)
        first = self._frame_start()  # planning took time: the first frame is due from now
        t0 = first + job.plan.lead_in
        if not self._expression_servos:
            job.timeline.origin = t0 - self.epoch
        return t0

    def sink(self) -> AudioSink:
        # Looking for PortAudio costs ~30 ms a time where there is none: ask once, and reuse
        # the answer when it was "no sound card".
        if self._no_sound is not None:
            return WavSink(None, self._no_sound)
        sink = choose_sink(None, self.options.sink)
        if isinstance(sink, WavSink):
            self._no_sound = sink.choice.reason
        return sink

    def _health_frame(self, bus: DynamixelBus, sent: int, skipped: int) -> None:
        """One frame (``sent`` 1) or poll (0) into the loop's health, from the bus's counts."""
        self.health.frame(
            self.clock(), bus.faults.replies.totals(), sent, skipped, bus.reads_deferred
        )
