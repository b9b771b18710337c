"""The live head service's facade: requests in, status and reports out, from any thread.

Nothing here speaks HTTP (:mod:`talkinghead.serve.app` does). :class:`LiveService` holds
the head warm: the models loaded and espeak-ng initialized (:mod:`~talkinghead.serve.models`),
a queue of utterances (:mod:`~talkinghead.serve.jobs`; synthesis runs one utterance at a
time, in order, ahead of playback) and one motion thread that owns the bus
(:mod:`~talkinghead.serve.motion`: utterance, idle, rest and hold episodes through one
limiter, fault and reconnect). With planning on (``serve --plan``, or the request's
``"plan"``) an utterance's goals come from a :class:`~controller.goalplan.GoalPlan`, fed
sentence by sentence by its producer.

``stop()`` ends the current utterance at its next frame and clears the queue; the rest ramp
(or idle, which starts from rest) follows through the limiter. A bus fault ends the session
with ``on_fault`` applied, marks the service ``fault`` (HTTP keeps answering) and brings the
head up again when the port answers. Each utterance's report is ``say --report``'s schema
(:mod:`talkinghead.report`) over the utterance's window of counts, plus the service's fields.
"""

from __future__ import annotations

import threading
import time
import uuid
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from controller.bus import FaultLog
from controller.config import HeadConfig, load_head
from controller.goalplan import GoalPlan
from controller.mapping import ServoMap
from controller.mirror import tracking_report
from controller.player import Player
from synthesis.idle import IdleMotion
from talkinghead.report import SERVICE_TORQUE, Counters, build_report, plan_fields
from talkinghead.serve.control import ControlSource
from talkinghead.serve.jobs import Job, JobQueue
from talkinghead.serve.live import NAMES, LiveHub, LiveTimeline
from talkinghead.serve.models import ModelRegistry
from talkinghead.serve.motion import MotionLoop
from talkinghead.serve.requests import RequestError, SayRequest
from talkinghead.serve.stream import Streams, stream_report
from talkinghead.serve.telemetry import LoopHealth, Telemetry
from talkinghead.stages.audio import AudioSink
from talkinghead.stages.bus import BusSession, spawn_guardian
from talkinghead.stages.producer import SynthesisProducer
from talkinghead.stages.textsource import TextSource

__all__ = ["NAMES", "Job", "LiveService", "ServiceOptions"]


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
        self.period = self.head.bus.period
        self.hub = LiveHub()
        self.telemetry = Telemetry(self.head.names)
        self.health = LoopHealth()
        self.epoch = clock()
        self.state = "starting"
        self.bus_error: str | None = None
        self.models = ModelRegistry(options.models, trust=options.trust_model)
        self._lock = threading.RLock()  # the state's and the queue's
        self.jobs = JobQueue(self._lock)
        self.history: deque[dict[str, Any]] = deque(maxlen=50)
        # WS /control's frames; a take-over wakes the motion thread out of idle or a hold.
        self.control = ControlSource(clock, self.epoch, on_take_over=lambda: self.motion.wake())
        self.motion = MotionLoop(self)
        self.streams = Streams(
            lambda request, source, received: self._queue(request, received, source),
            lambda: TextSource(clock=clock),
        )

    # --- life cycle -------------------------------------------------------------------------

    def warm_up(self) -> None:
        """Load the models and initialize espeak-ng (one throwaway synthesis)."""
        self.models.load()
        self.motion.sink().stop()  # find the sound card (or that there is none) now

    @property
    def model_names(self) -> tuple[str, ...]:
        """The models a request may name."""
        return self.models.names

    def languages(self) -> frozenset[str]:
        """The espeak-ng voices a request may ask for."""
        return self.models.languages

    @property
    def reconnects(self) -> int:
        """How often the head was brought up again after a fault."""
        return self.motion.reconnects

    @property
    def done(self) -> int:
        """Utterances finished (done, stopped, failed, cancelled)."""
        return self.jobs.done

    def start(self, timeout: float = 60.0) -> None:
        """Warm up, bring the head up (raises what the first bring-up failed with)."""
        # The guardian loads while the models do; the first bring-up arms it.
        guardian = spawn_guardian(self.port)
        try:
            self.warm_up()
        except BaseException:
            if guardian is not None:
                guardian.release()
            raise
        self.motion.guardian = guardian
        self.motion.start()
        if not self.motion.started.wait(timeout):
            raise TimeoutError(f"the head on {self.port} did not come up in {timeout:.0f} s")
        if self.motion.startup_error is not None:
            raise self.motion.startup_error

    def begin_close(self) -> None:
        """Stop speaking and let the motion thread leave the head as ``on_exit`` says, without
        waiting for it (a signal's first act, while HTTP clients are still let finish)."""
        self.motion.shutdown.set()
        self.streams.close_all("shutdown")
        self.jobs.stop_all(self.clock())
        self.motion.wake()

    @property
    def running(self) -> bool:
        """True while the motion thread runs (it holds the bus)."""
        return self.motion.running

    def close(self, timeout: float = 10.0) -> None:
        """Stop speaking, leave the head as ``on_exit`` says, close the bus."""
        self.begin_close()
        self.motion.join(timeout)

    # --- requests (any thread) --------------------------------------------------------------

    def say(self, request: SayRequest, received: float | None = None) -> Job:
        """Queue one utterance; its synthesis starts as soon as the one before it is done.
        A streamed piece (``request.stream``) opens its utterance or appends to it
        (:mod:`talkinghead.serve.stream`)."""
        received = self.clock() if received is None else received
        if request.stream is not None:
            return self.streams.say(request, received)
        return self._queue(request, received, None)

    def _queue(self, request: SayRequest, received: float, source: TextSource | None) -> Job:
        with self._lock:
            if self.state == "fault":
                raise RequestError(
                    503,
                    f"the head is not connected ({self.bus_error}); the service reconnects "
                    "when the port comes back",
                )
            if self.motion.shutdown.is_set():
                raise RequestError(503, "the service is shutting down")
            timeline = LiveTimeline(self.idle, notify=self.motion.wake, expressions=self.idle_on)
            planned = self.plan_on if request.plan is None else request.plan
            plan = GoalPlan(self.head, self.servo_map) if planned else None
            voice = request.voice  # a recorded voice: its aligned phones, its own audio
            producer = SynthesisProducer(
                timeline,
                text=request.text if voice is None and source is None else None,
                trajectory=request.trajectory,
                utterance=None if voice is None else voice.utterance,
                source=source,
                language=request.language,
                model=self.models.get(request.model),
                period=self.period,
                clock=self.clock,
                on_append=None if plan is None else plan.extend,  # plans each new sentence
            )
            job = Job(uuid.uuid4().hex[:12], request, received, timeline, producer, plan=plan)
            job.source = source
            timeline.on_close = lambda: self._synthesis_done(job)
            self.jobs.add(job)
        return job

    def _synthesis_done(self, job: Job) -> None:
        self.jobs.synthesis_done(job)
        self.motion.wake()

    def stop(self, received: float | None = None) -> dict[str, Any]:
        """Barge-in: the current utterance ends at its next frame, the queue is cleared."""
        received = self.clock() if received is None else received
        answer = self.jobs.stop(received, lambda job: self._report(job, None, None))
        self.motion.wake()
        return answer

    def job(self, job_id: str) -> Job | None:
        """The utterance ``job_id``, if the service still knows it."""
        return self.jobs.get(job_id)

    def report(self, job_id: str) -> dict[str, Any] | None:
        """The utterance's report (``say --report`` schema plus the service fields)."""
        with self._lock:
            job = self.jobs.get(job_id)
            if job is None:
                return None
            if job.report is not None:
                return job.report
            return self._report(job, None, None)

    def status(self) -> dict[str, Any]:
        """``GET /status``: state, queue, per-servo telemetry, faults, lost servos, clamps."""
        session = self.motion.session
        bus = session.bus if session is not None else None
        limiter = session.limiter if session is not None else None
        with self._lock:
            current, queue = self.jobs.waiting()
            state = self.state
            if state in ("idle", "speaking"):
                state = "speaking" if current is not None else "idle"
                if state == "idle" and self.control.playing:
                    state = "control"
        faults = bus.faults if bus is not None else FaultLog()
        lost = list(bus.lost) if bus is not None else []
        loop = self.loop()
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
            "control": self.control.status(),
        }

    def loop(self) -> dict[str, Any]:
        """The loop's health (:class:`LoopHealth`), its times on the service's clock."""
        loop = self.health.snapshot(self.clock())
        since = loop["degraded_since"]
        loop["degraded_since"] = None if since is None else since - self.epoch
        return loop

    def loop_brief(self) -> dict[str, Any]:
        """The loop's health as ``/live`` frames carry it."""
        loop = self.health.snapshot(self.clock())
        keys = ("degraded", "read_failure_rate", "frames_skipped", "window_s")
        return {k: loop[k] for k in keys}

    def set_state(self, state: str, error: str | None = None) -> None:
        """The service's state (``starting``, ``idle``, ``fault``, ``stopped``), kept in
        :attr:`history` and told to ``/live``."""
        with self._lock:
            if state != self.state:
                self.history.append(
                    {"state": state, "error": error, "t": self.clock() - self.epoch}
                )
            self.state = state
            self.bus_error = error
        self.hub.publish({"type": "state", "state": state, "error": error})

    # --- reports ----------------------------------------------------------------------------

    def finish(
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
        """``job`` ended as ``state``: its final report, kept; ``/live`` is told."""
        report = self._report(
            job, player, session, sink=sink, error=error, counters=counters, state=state
        )
        self.jobs.finished(job, state, report)
        self.hub.publish({"type": "utterance", "id": job.id, "state": state})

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
            speech=None if job.request.voice is None else job.request.voice.report(),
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
        stream = stream_report(job)
        if stream is not None:
            out["stream"] = stream
        return out
