"""The service's utterances: :class:`Job` (request, synthesis, playback, report) and
:class:`JobQueue`, the queue in playing order, synthesis one utterance at a time ahead of
playback, and the finished reports kept."""

from __future__ import annotations

import contextlib
import dataclasses
import threading
from collections import OrderedDict, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from controller.goalplan import GoalPlan
from talkinghead.serve.live import LiveTimeline
from talkinghead.serve.requests import RequestError, SayRequest
from talkinghead.stages.producer import SynthesisProducer
from talkinghead.stages.textsource import TextSource

MAX_QUEUE = 32
"""Utterances waiting at most; more get 429."""

KEEP_REPORTS = 200
"""Finished utterances whose reports are kept."""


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
    source: TextSource | None = None  # a streamed utterance's text, as it arrives

    def drop_heavy(self) -> None:
        """Let go of the audio (a voice's too), the recording and the plan: the report has
        what matters, and they would grow the service."""
        if self.request.voice is not None:
            self.request = dataclasses.replace(self.request, voice=None)
        self.timeline = None
        self.producer = None
        self.plan = None


class JobQueue:
    """The utterances queued (in order), the one speaking, the one synthesizing, and the
    finished ones (up to :data:`KEEP_REPORTS`). Every method may be called from any thread;
    :attr:`lock` (re-entrant) guards them all."""

    def __init__(self, lock: threading.RLock | None = None) -> None:
        self.lock = lock or threading.RLock()
        self.queue: deque[Job] = deque()
        self.jobs: OrderedDict[str, Job] = OrderedDict()
        self.current: Job | None = None
        self.synthesizing: Job | None = None
        self.done = 0

    def add(self, job: Job) -> None:
        """Queue ``job`` (429 when :data:`MAX_QUEUE` wait) and start its synthesis if none
        runs."""
        with self.lock:
            if len(self.queue) >= MAX_QUEUE:
                raise RequestError(429, f"{MAX_QUEUE} utterances are queued; wait or POST /stop")
            self.jobs[job.id] = job
            self.queue.append(job)
            self.start_synthesis()

    def start_synthesis(self) -> None:
        """Start the next queued utterance's synthesis, unless one is synthesizing."""
        with self.lock:
            if self.synthesizing is not None:
                return
            for job in self.queue:
                if not job.started_synthesis and job.state == "queued" and job.producer:
                    job.started_synthesis = True
                    self.synthesizing = job
                    job.producer.start()
                    return

    def synthesis_done(self, job: Job) -> None:
        """``job``'s synthesis has ended: the next one's starts."""
        with self.lock:
            if self.synthesizing is job:
                self.synthesizing = None
            self.start_synthesis()

    def get(self, job_id: str) -> Job | None:
        """The utterance ``job_id``, if it is still known."""
        with self.lock:
            return self.jobs.get(job_id)

    def waiting(self) -> tuple[Job | None, list[str]]:
        """The utterance speaking and the ids of those queued behind it."""
        with self.lock:
            current = self.current
            return current, [j.id for j in self.queue if j is not current]

    def stop(self, received: float, report: Callable[[Job], dict[str, Any]]) -> dict[str, Any]:
        """Barge-in: the current utterance is told to end at its next frame, the queue is
        cleared (each cleared one reported ``cancelled`` by ``report``)."""
        with self.lock:
            current = self.current
            cleared = []
            for job in list(self.queue):
                if job is current:
                    continue
                job.state = "cancelled"
                job.stop.set()
                if job.producer is not None:  # one waiting to play holds up the next ones
                    job.producer.stop()
                job.report = report(job)
                job.drop_heavy()
                cleared.append(job.id)
                self.queue.remove(job)
            if current is not None:
                current.stop_requested = received
                current.stop.set()
                if current.producer is not None:  # no more sentences: free the synthesis
                    current.producer.stop()
        return {"stopped": current.id if current else None, "cleared": cleared}

    def stop_all(self, now: float) -> None:
        """Tell every queued utterance to stop (the service is closing)."""
        with self.lock:
            for job in self.queue:
                if job.stop_requested is None:
                    job.stop_requested = now
                job.stop.set()

    def next_ready(self, failed: Callable[[Job, BaseException], None]) -> Job | None:
        """The first queued utterance if its first sentence is ready, now ``speaking``; one
        whose synthesis ended with nothing is taken off and passed to ``failed``."""
        while True:
            with self.lock:
                if not self.queue:
                    return None
                job = self.queue[0]
                timeline = job.timeline
                if timeline is None or job.state != "queued":
                    self.queue.popleft()
                    continue
                if timeline.segments:
                    self.current = job
                    job.state = "speaking"
                    return job
                if not timeline.closed:
                    return None
                self.queue.popleft()
            failed(job, timeline.error or RuntimeError("nothing to say"))

    def take_current(self) -> Job | None:
        """The utterance speaking, no longer current (the bus failed under it)."""
        with self.lock:
            job, self.current = self.current, None
            return job

    def played(self, job: Job) -> None:
        """``job`` has played (or failed playing): off the queue, no longer current."""
        with self.lock:
            if self.current is job:
                self.current = None
            with contextlib.suppress(ValueError):
                self.queue.remove(job)

    def finished(self, job: Job, state: str, report: dict[str, Any]) -> None:
        """Keep ``job``'s final report; the oldest reports past :data:`KEEP_REPORTS` go."""
        with self.lock:
            job.state = state
            job.report = report
            job.drop_heavy()
            self.done += 1
            finished = [k for k, j in self.jobs.items() if j.report is not None]
            for key in finished[: max(0, len(finished) - KEEP_REPORTS)]:
                del self.jobs[key]
