"""The live head service's engine: one motion thread that owns the bus, a queue of utterances.

Nothing here speaks HTTP (:mod:`talkinghead.serve.app` does). :class:`LiveService` holds
the head warm: one :class:`~talkinghead.stages.bus.BusSession` (bus bring-up and exit
policy), the models loaded, espeak-ng initialized. Its motion thread plays *episodes*, each
one :class:`~controller.player.Player` run through the same map and safety limiter:

- an utterance, as soon as its first sentence is synthesized (synthesis runs one utterance
  at a time, in order, ahead of playback). With planning on (``serve --plan``, or the
  request's ``"plan"``) its goals come from a :class:`~controller.goalplan.GoalPlan`, fed
  sentence by sentence by its producer and started from the limiter's last goals and
  velocity (so idle or the last utterance hands over without a jump); the servos start the
  plan's lead-in before the audio, which starts with the frame at t = 0, as in ``say``;
- idle (breathing, blinks, gaze; :mod:`synthesis.idle`) while nothing is ready, in chunks
  of :data:`IDLE_CHUNK_S`, ended at the next frame when an utterance becomes ready;
- with idle off, a ramp to rest after each utterance, then a hold that only polls the
  servos.

Frames of consecutive episodes keep at least one servo period apart, so the limiter's rate
limit holds across hand-overs. ``stop()`` ends the current utterance at its next frame and
clears the queue; the rest ramp (or idle, which starts from rest) follows through the
limiter. A bus fault ends the session with ``on_fault`` applied, marks the service
``fault`` (HTTP keeps answering) and brings the head up again when the port answers.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
import uuid
from collections import OrderedDict, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controller.bus import BusError, FaultLog
from controller.config import HeadConfig, load_head
from controller.dxl import DynamixelBus
from controller.goalplan import GoalPlan
from controller.guardian import Guardian
from controller.mapping import ServoMap
from controller.mirror import tracking_report, twin
from controller.player import Player
from synthesis.idle import IDLE_EXPRESSIONS, IdleMotion
from synthesis.types import PARAMETERS
from talkinghead.report import SERVICE_TORQUE, Counters, build_report, plan_fields
from talkinghead.serve.live import LiveHub, LiveTimeline, rest_timeline
from talkinghead.serve.logs import note_lateness
from talkinghead.serve.requests import RequestError, SayRequest
from talkinghead.serve.telemetry import LoopHealth, Telemetry
from talkinghead.stages.audio import AudioSink, WavSink, choose_sink
from talkinghead.stages.bus import BusSession, spawn_guardian
from talkinghead.stages.producer import SynthesisProducer

log = logging.getLogger(__name__)

NAMES: tuple[str, ...] = PARAMETERS + IDLE_EXPRESSIONS
"""The service's parameter columns: articulation, then the expressions idle motion drives."""

IDLE_CHUNK_S = 10.0
"""Length of one idle episode (a fresh recording each, so memory stays bounded)."""

REST_MAX_S = 3.0
"""Longest ramp to rest after an utterance or a stop (idle off)."""

REST_TOLERANCE = 3.0
"""Ticks within which a servo counts as at rest."""

HOLD_POLL_S = 0.2
"""How often the servos are read while the head holds still (idle off, nothing queued)."""

MAX_QUEUE = 32
"""Utterances waiting at most; more get 429."""

KEEP_REPORTS = 200
"""Finished utterances whose reports are kept."""


@dataclass
class ServiceOptions:
    """How to run the service (the ``serve`` command's options)."""

    head: Path | None = None
    bus: str | None = None  # "sim", a port, or None for the head file's
    idle: bool | None = None  # None: the head file's [idle] enabled
    plan: bool = True  # plan utterances' goals within the servos' limits (a request may say)
    sink: str = "auto"
    models: dict[str, str] = field(default_factory=dict)  # extra name -> model file
    trust_model: bool = False  # let a pickle/joblib model file load (it can run code)
    sim_options: dict[str, Any] = field(default_factory=dict)
    reconnect_s: float = 0.5


@dataclass
class Job:
    """One utterance through the service: request, synthesis, playback, report."""

    id: str
    request: SayRequest
    received: float
    timeline: LiveTimeline | None
    producer: SynthesisProducer | None
    state: str = "queued"  # queued, speaking, done, stopped, failed, cancelled
    stop: threading.Event = field(default_factory=threading.Event)
    stop_requested: float | None = None
    last_frame: float | None = None
    report: dict[str, Any] | None = None
    started_synthesis: bool = False
    plan: GoalPlan | None = None


def _rounded(values: np.ndarray) -> dict[str, float | None]:
    """Parameter values by name for JSON (4 decimals; NaN as null)."""
    return {
        n: round(float(v), 4) if np.isfinite(v) else None
        for n, v in zip(NAMES, values, strict=True)
    }


class LiveService:
    """The warm head: ``start()``, then ``say``/``stop``/``status``/``report`` from any thread."""

    def __init__(
        self, options: ServiceOptions, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.options = options
        self.clock = clock
        self.head: HeadConfig = load_head(options.head)
        self.port = options.bus or self.head.bus.port
        self.idle_on = self.head.idle.enabled if options.idle is None else options.idle
        self.plan_on = options.plan
        self.idle = IdleMotion(self.head.idle, NAMES)
        self.servo_map = ServoMap(self.head.servos, names=NAMES)
        expressions = [NAMES.index(n) for n in IDLE_EXPRESSIONS]
        # Whether a servo follows blink or gaze: the plan then samples the idle motion.
        self._expression_servos = bool(np.any(self.servo_map.weights[:, expressions]))
        self.period = self.head.bus.period
        self.hub = LiveHub()
        self.telemetry = Telemetry(self.head.names)
        self.health = LoopHealth()
        self.epoch = clock()
        self.state = "starting"
        self.bus_error: str | None = None
        self.reconnects = 0
        self.model_names: tuple[str, ...] = ()
        self._models: dict[str | None, Any] = {}
        self._languages: frozenset[str] = frozenset()
        self._lock = threading.RLock()
        self._queue: deque[Job] = deque()
        self._jobs: OrderedDict[str, Job] = OrderedDict()
        self._current: Job | None = None
        self._synthesizing: Job | None = None
        self._episode_stop = threading.Event()
        self._work = threading.Event()
        self._shutdown = threading.Event()
        self._started = threading.Event()
        self._startup_error: BaseException | None = None
        self._last_frame = -np.inf
        self._needs_rest = False
        self._no_sound: str | None = None
        self._idle_since: float | None = None
        self.history: deque[dict[str, Any]] = deque(maxlen=50)
        self._session: BusSession | None = None
        self._guardian: Guardian | None = None  # spawned by start(), armed by the bring-up
        self._thread = threading.Thread(target=self._main, name="head-motion", daemon=True)
        self.done = 0

    # --- life cycle -------------------------------------------------------------------------

    def warm_up(self) -> None:
        """Load the models and initialize espeak-ng (one throwaway synthesis)."""
        from synthesis.frontend.espeak import EspeakBackend
        from synthesis.models import MODEL_NAMES, load_model
        from synthesis.pipeline import text_to_utterance

        for name in MODEL_NAMES:
            self._models[name] = load_model(name)
        for name, path in self.options.models.items():
            self._models[name] = load_model(path, trust=self.options.trust_model)
        self._models[None] = self._models["cohen-massaro"]
        self.model_names = tuple(n for n in self._models if n is not None)
        backend = EspeakBackend()
        self._languages = frozenset(backend.supported_languages())
        self._models[None].trajectory(text_to_utterance("Ahoj.", "cs"), fps=100.0)
        self._sink().stop()  # find the sound card (or that there is none) now

    def languages(self) -> frozenset[str]:
        """The espeak-ng voices a request may ask for."""
        return self._languages

    def start(self, timeout: float = 60.0) -> None:
        """Warm up, bring the head up (raises what the first bring-up failed with)."""
        # The guardian loads while the models do; the first bring-up arms it.
        self._guardian = spawn_guardian(self.port)
        try:
            self.warm_up()
        except BaseException:
            if self._guardian is not None:
                self._guardian.release()
            raise
        self._thread.start()
        if not self._started.wait(timeout):
            raise TimeoutError(f"the head on {self.port} did not come up in {timeout:.0f} s")
        if self._startup_error is not None:
            raise self._startup_error

    def begin_close(self) -> None:
        """Stop speaking and let the motion thread leave the head as ``on_exit`` says, without
        waiting for it (a signal's first act, while HTTP clients are still let finish)."""
        self._shutdown.set()
        now = self.clock()
        with self._lock:
            for job in self._queue:
                if job.stop_requested is None:
                    job.stop_requested = now
                job.stop.set()
        self._wake()

    @property
    def running(self) -> bool:
        """True while the motion thread runs (it holds the bus)."""
        return self._thread.is_alive()

    def close(self, timeout: float = 10.0) -> None:
        """Stop speaking, leave the head as ``on_exit`` says, close the bus."""
        self.begin_close()
        if self._thread.is_alive():
            self._thread.join(timeout)

    def _wake(self) -> None:
        self._episode_stop.set()
        self._work.set()

    # --- requests (any thread) --------------------------------------------------------------

    def say(self, request: SayRequest, received: float | None = None) -> Job:
        """Queue one utterance; its synthesis starts as soon as the one before it is done."""
        received = self.clock() if received is None else received
        with self._lock:
            if self.state == "fault":
                raise RequestError(
                    503,
                    f"the head is not connected ({self.bus_error}); the service reconnects "
                    "when the port comes back",
                )
            if self._shutdown.is_set():
                raise RequestError(503, "the service is shutting down")
            if len(self._queue) >= MAX_QUEUE:
                raise RequestError(429, f"{MAX_QUEUE} utterances are queued; wait or POST /stop")
            job_id = uuid.uuid4().hex[:12]
            timeline = LiveTimeline(self.idle, notify=self._wake, expressions=self.idle_on)
            planned = self.plan_on if request.plan is None else request.plan
            plan = GoalPlan(self.head, self.servo_map) if planned else None
            producer = SynthesisProducer(
                timeline,
                text=request.text,
                trajectory=request.trajectory,
                language=request.language,
                model=self._models.get(request.model, request.model),
                period=self.period,
                clock=self.clock,
                on_append=None if plan is None else plan.extend,  # plans each new sentence
            )
            job = Job(job_id, request, received, timeline, producer, plan=plan)
            timeline.on_close = lambda: self._synthesis_done(job)
            self._jobs[job_id] = job
            self._queue.append(job)
            self._start_synthesis()
        return job

    def _start_synthesis(self) -> None:
        with self._lock:
            if self._synthesizing is not None:
                return
            for job in self._queue:
                if not job.started_synthesis and job.state == "queued" and job.producer:
                    job.started_synthesis = True
                    self._synthesizing = job
                    job.producer.start()
                    return

    def _synthesis_done(self, job: Job) -> None:
        with self._lock:
            if self._synthesizing is job:
                self._synthesizing = None
            self._start_synthesis()
        self._wake()

    def stop(self, received: float | None = None) -> dict[str, Any]:
        """Barge-in: the current utterance ends at its next frame, the queue is cleared."""
        received = self.clock() if received is None else received
        with self._lock:
            current = self._current
            cleared = []
            for job in list(self._queue):
                if job is current:
                    continue
                job.state = "cancelled"
                job.stop.set()
                if job.producer is not None:  # one waiting to play holds up the next ones
                    job.producer.stop()
                job.report = self._report(job, None, None)
                self._drop_heavy(job)
                cleared.append(job.id)
                self._queue.remove(job)
            if current is not None:
                current.stop_requested = received
                current.stop.set()
                if current.producer is not None:  # no more sentences: free the synthesis
                    current.producer.stop()
        self._wake()
        return {"stopped": current.id if current else None, "cleared": cleared}

    def job(self, job_id: str) -> Job | None:
        """The utterance ``job_id``, if the service still knows it."""
        with self._lock:
            return self._jobs.get(job_id)

    def report(self, job_id: str) -> dict[str, Any] | None:
        """The utterance's report (``say --report`` schema plus the service fields)."""
        with self._lock:
            job = self._jobs.get(job_id)
            if job is None:
                return None
            if job.report is not None:
                return job.report
            return self._report(job, None, None)

    def status(self) -> dict[str, Any]:
        """``GET /status``: state, queue, per-servo telemetry, faults, lost servos, clamps."""
        session = self._session
        bus = session.bus if session is not None else None
        limiter = session.limiter if session is not None else None
        with self._lock:
            current = self._current
            queue = [j.id for j in self._queue if j is not current]
            state = self.state
            if state in ("idle", "speaking"):
                state = "speaking" if current is not None else "idle"
        faults = bus.faults if bus is not None else FaultLog()
        lost = list(bus.lost) if bus is not None else []
        loop = self._loop()
        return {
            "state": state,
            "current": current.id if current else None,
            "queue": queue,
            "idle": {"enabled": self.idle_on},
            "plan": {"enabled": self.plan_on},
            "servos": self.telemetry.snapshot(),
            "faults": {
                "counts": dict(faults.counts),
                "total": sum(faults.counts.values()),
                "events": list(faults.events[-20:]),
                "lost_servos": lost,
                "recovery": bus.recovery.as_dict() if bus is not None else None,
                "bus_watchdog": bus.watchdog.as_dict() if bus is not None else None,
            },
            "lost_servos": lost,
            "loop": loop,
            "clamps": {
                **(limiter.counts_by_kind() if limiter is not None else {}),
                "by_servo": limiter.counts_by_servo() if limiter is not None else {},
            },
            "bus": {
                "port": self.port,
                "connected": state not in ("fault", "starting"),
                "degraded": loop["degraded"],
                "error": self.bus_error,
                "reconnects": self.reconnects,
                "exit_action": session.exit_action if session is not None else None,
                "guardian": session.bus_info.get("guardian") if session is not None else None,
                "history": list(self.history),
            },
            "rate_hz": 1.0 / self.period,
            "names": list(NAMES),
            "utterances_done": self.done,
            "uptime_s": self.clock() - self.epoch,
            "live_clients": self.hub.clients,
        }

    def _loop(self) -> dict[str, Any]:
        """The loop's health (:class:`LoopHealth`), its times on the service's clock."""
        loop = self.health.snapshot(self.clock())
        since = loop["degraded_since"]
        loop["degraded_since"] = None if since is None else since - self.epoch
        return loop

    def _loop_brief(self) -> dict[str, Any]:
        """The loop's health as ``/live`` frames carry it."""
        loop = self.health.snapshot(self.clock())
        keys = ("degraded", "read_failure_rate", "frames_skipped", "window_s")
        return {k: loop[k] for k in keys}

    def _health_frame(self, bus: DynamixelBus, sent: int, skipped: int) -> None:
        """One frame (``sent`` 1) or poll (0) into the loop's health, from the bus's counts."""
        self.health.frame(
            self.clock(), bus.faults.replies.totals(), sent, skipped, bus.reads_deferred
        )

    # --- the motion thread ------------------------------------------------------------------

    def _set_state(self, state: str, error: str | None = None) -> None:
        with self._lock:
            if state != self.state:
                self.history.append(
                    {"state": state, "error": error, "t": self.clock() - self.epoch}
                )
            self.state = state
            self.bus_error = error
        self.hub.publish({"type": "state", "state": state, "error": error})

    def _main(self) -> None:
        first = True
        while not self._shutdown.is_set():
            session = BusSession(
                self.head,
                self.port,
                sim_options=self.options.sim_options,
                clock=self.clock,
                guardian=self._guardian,
            )
            self._guardian = None  # a reconnect's session starts its own
            try:
                session.open()
            except BaseException as exc:
                if first:
                    self._startup_error = exc
                    self._started.set()
                    return
                self._set_state("fault", f"{type(exc).__name__}: {exc}")
                self._shutdown.wait(self.options.reconnect_s)
                continue
            if not first:
                self.reconnects += 1
            first = False
            self._session = session
            self.telemetry.reset()
            self.health.reset()
            self._last_frame = -np.inf
            self._set_state("idle")
            self._started.set()
            try:
                self._serve(session)
            except BusError as exc:
                log.warning("bus fault: %s", exc)
                self._fault(exc)
                session.close(exc)
                self._set_state("fault", f"{type(exc).__name__}: {exc}")
                self.hub.publish(
                    {"type": "fault", "error": str(exc), "action": session.exit_action}
                )
                continue
            except BaseException as exc:  # a bug must not leave the head without its policy
                log.exception("motion thread failed")
                self._fault(exc)  # its utterance is reported failed, not left speaking
                session.close(exc)
                self._set_state("fault", f"{type(exc).__name__}: {exc}")
                self._shutdown.wait(self.options.reconnect_s)
                continue
            session.close()
            self._set_state("stopped")
            return

    def _fault(self, exc: BaseException) -> None:
        """The current utterance failed with the bus; queued ones wait for the reconnect."""
        with self._lock:
            job = self._current
            self._current = None
        if job is not None:
            self._finish(job, "failed", error=exc)

    def _serve(self, session: BusSession) -> None:
        while not self._shutdown.is_set():
            self._episode_stop.clear()
            self._work.clear()
            job = self._next_ready()
            if job is not None:
                self._idle_since = None
                self._speak(session, job)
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

    def _next_ready(self) -> Job | None:
        """The first queued utterance if its first sentence is ready (failed ones reported)."""
        while True:
            with self._lock:
                if not self._queue:
                    return None
                job = self._queue[0]
                timeline = job.timeline
                if timeline is None or job.state != "queued":
                    self._queue.popleft()
                    continue
                if timeline.segments:
                    self._current = job
                    job.state = "speaking"
                    return job
                if not timeline.closed:
                    return None
                self._queue.popleft()
            self._finish(job, "failed", error=timeline.error or RuntimeError("nothing to say"))

    def _frame_start(self) -> float:
        # Never two frames closer than one period, across episodes: the rate limit holds.
        return max(self.clock(), self._last_frame + self.period)

    def _player(
        self, session: BusSession, timeline: LiveTimeline, job: Job | None, until_rest: bool
    ) -> tuple[Player, threading.Event]:
        """A player for one episode (the job's plan, if it has one) and the event that stops it."""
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
            self._publish(job, timeline, rec.times[-1], commanded, measured)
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
        timeline: LiveTimeline,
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
        self, session: BusSession, timeline: LiveTimeline, until_rest: bool = False
    ) -> None:
        player, stop = self._player(session, timeline, None, until_rest)
        t0 = self._frame_start()
        timeline.origin = t0 - self.epoch
        self._run(player, timeline, t0, stop)
        note_lateness("rest" if until_rest else "idle", player.recording)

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
                "loop": self._loop_brief(),
            }
        )

    def _speak(self, session: BusSession, job: Job) -> None:
        assert job.timeline is not None and job.producer is not None
        counted = Counters.take(session.limiter, session.bus)  # the utterance's window
        player, stop = self._player(session, job.timeline, job, until_rest=False)
        sink = self._sink()
        t0 = self._start_plan(session, job)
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
            with self._lock:
                if self._current is job:
                    self._current = None
                with contextlib.suppress(ValueError):
                    self._queue.remove(job)
            self._needs_rest = not self.idle_on
            self._finish(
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

    def _sink(self) -> AudioSink:
        # Looking for PortAudio costs ~30 ms a time where there is none: ask once, and reuse
        # the answer when it was "no sound card".
        if self._no_sound is not None:
            return WavSink(None, self._no_sound)
        sink = choose_sink(None, self.options.sink)
        if isinstance(sink, WavSink):
            self._no_sound = sink.choice.reason
        return sink

    # --- reports and /live ------------------------------------------------------------------

    def _finish(
        self,
        job: Job,
        state: str,
        *,
        error: BaseException | None = None,
        player: Player | None = None,
        sink: AudioSink | None = None,
        session: BusSession | None = None,
        counters: Counters | None = None,
    ) -> None:
        report = self._report(
            job, player, session, sink=sink, error=error, counters=counters, state=state
        )
        with self._lock:
            job.state = state
            job.report = report
            self._drop_heavy(job)
            self.done += 1
            finished = [k for k, j in self._jobs.items() if j.report is not None]
            for key in finished[: max(0, len(finished) - KEEP_REPORTS)]:
                del self._jobs[key]
        self.hub.publish({"type": "utterance", "id": job.id, "state": state})

    @staticmethod
    def _drop_heavy(job: Job) -> None:
        # The report has what matters; audio and recordings would grow the service.
        job.timeline = None
        job.producer = None
        job.plan = None

    def _report(
        self,
        job: Job,
        player: Player | None,
        session: BusSession | None,
        *,
        sink: AudioSink | None = None,
        error: BaseException | None = None,
        counters: Counters | None = None,
        state: str | None = None,
    ) -> dict[str, Any]:
        """The utterance's report: ``say``'s schema over its window of counts (none before it
        plays), plus the service's fields. The service holds the head: no exit policy."""
        rec = player.recording if player is not None else None
        if counters is None:  # not played (queued, cancelled): nothing counted for it
            counters = Counters(allow_degraded=self.head.bus.allow_degraded)
        report = build_report(
            timeline=job.timeline,
            language=job.request.language,
            recording=rec,
            counters=counters,
            tracking=tracking_report(self.servo_map, rec) if rec is not None else None,
            audio_sink=(
                {
                    "kind": sink.choice.kind,
                    "reason": sink.choice.reason,
                    "device": sink.choice.device,
                }
                if sink is not None
                else None
            ),
            video=None,
            bus=dict(session.bus_info) if session is not None else {"port": self.port},
            exit_info={"ended": state or job.state, "action": SERVICE_TORQUE.summary},
            error=None if error is None else f"{type(error).__name__}: {error}",
            torque=SERVICE_TORQUE,
            t_start=job.received,
            **plan_fields(job.plan, self.servo_map, rec, job.timeline),
        )
        stop = None
        if job.stop_requested is not None:
            stop = {
                "requested_s": job.stop_requested - job.received,
                "last_frame_s": None if job.last_frame is None else job.last_frame - job.received,
                "period_s": self.period,
            }
        out = {  # a ServiceReport (talkinghead.report.schema)
            **report,
            "id": job.id,
            "state": state or job.state,
            "received_s": job.received - self.epoch,
            "stop": stop,
        }
        return out

    def _publish(
        self,
        job: Job | None,
        timeline: LiveTimeline,
        t: float,
        commanded: np.ndarray,
        measured: np.ndarray,
    ) -> None:
        if not self.hub.clients:
            return
        params = twin(self.servo_map, measured[None, :], commanded[None, :])[0]
        phone = None
        if job is not None:
            for p in timeline.phones():
                if p.start <= t < p.end:
                    phone = p.symbol
                    break
        self.hub.publish(
            {
                "type": "frame",
                "t": round(float(t), 4),
                "clock": round(self.clock() - self.epoch, 4),
                "state": "speaking" if job is not None else "idle",
                "id": job.id if job is not None else None,
                "phone": phone,
                "commanded": _rounded(commanded),
                "measured": _rounded(params),
                "servos": self.telemetry.bars(),
                "lost": list(self._session.bus.lost) if self._session and self._session.bus else [],
                "loop": self._loop_brief(),
            }
        )
