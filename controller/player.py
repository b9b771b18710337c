"""The real-time player: servo frames against deadlines on one monotonic clock.

Audio start is ``t0`` on the clock; servo frame ``k`` is due at ``t0 + k / rate``. The loop
sleeps until the deadline (it never accumulates sleeps), sends the frame, reads the servos
back, and records both. A frame whose slot has passed when the loop gets to it is skipped,
not queued; a frame sent more than ``late_tolerance`` periods after its deadline is counted
late; a frame whose work outlasts its period is an overrun. Each servo is commanded
``lead_time`` ahead of the timeline to cancel its lag.

The limiter is given each frame's real time since the last one (``steps * period``), so a
skipped frame or two cost a path planned at the limits nothing. A frame after a *gap*
(more than :data:`GAP_PERIODS` periods: the process was stopped, the machine stalled) would
be allowed the whole gap's motion in one step; instead the servos are read and the limiter
restarts from their measured positions, at rest, as for a servo that rejoined, and the
frame moves at most one period's worth from there. The gap is a ``gap`` event in the bus's
fault log and in :attr:`Recording.gaps`.
Goals go out first in every frame; the reads after them, and whatever the frame's
``on_frame`` asks of the bus, run within the frame's budget (:meth:`Bus.frame_budget`):
they end :data:`READ_END` of a period after the frame's deadline, so a lost reply costs at
most the rest of its frame, never the next one.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from controller.bus import Bus, ServoState
from controller.config import HeadConfig
from controller.goalplan import GoalPlan
from controller.mapping import ServoMap
from controller.planner import ramp
from controller.safety import SafetyLimiter
from controller.series import Series
from controller.servo_arrays import ServoArrays
from synthesis.timeline import Timeline

log = logging.getLogger(__name__)

GAP_PERIODS = 4
"""A frame more than this many periods after the last one sent comes after a gap: the
limiter restarts from the measured positions instead of allowing the gap's motion."""
READ_END = 0.8
"""A frame's reads end this fraction of a period after its deadline: the rest of the period
is the next frame's computing (plan, limiter) and the wake-up."""

MIN_READ_SHARE = 0.25
"""A frame that starts late still gets this fraction of a period for its reads."""


@dataclass
class Recording:
    """What the player did, frame by frame (``n`` frames sent, ``m`` servos, ``k`` params).

    ``times`` (n,) timeline seconds of each frame; ``sent_at`` (n,) clock offsets from
    ``t0`` at which they went out; ``goals`` (n, m) ticks sent; ``intended`` (n, m) the
    saturated map of the timeline at ``times`` (what the servo should be at, lag
    cancelled); ``measured`` (n, m) present positions read back, NaN where a servo did not
    answer; ``commanded`` (n, k) the parameters at ``times``.
    """

    names: tuple[str, ...]
    period: float
    # One numpy buffer a series (controller.series): a row costs its data, not ~160 bytes
    # of array object and list slot, so a long utterance's recording grows ~4x slower.
    times: Series = field(default_factory=Series)
    sent_at: Series = field(default_factory=Series)
    work: Series = field(default_factory=Series)
    goals: Series = field(default_factory=lambda: Series(np.int64))
    intended: Series = field(default_factory=Series)
    measured: Series = field(default_factory=Series)
    commanded: Series = field(default_factory=Series)
    late: int = 0
    skipped: int = 0
    overruns: int = 0
    first_frame_clock: float | None = None
    gaps: list[dict[str, float]] = field(default_factory=list)  # {"t", "seconds"} each

    @property
    def frames_sent(self) -> int:
        """Frames that went out."""
        return len(self.times)

    _SERIES = ("times", "sent_at", "work", "goals", "intended", "measured", "commanded")

    def trim(self) -> None:
        """Cut every per-frame series to the frames recorded whole.

        A Ctrl-C (or SIGTERM) lands between any two statements, so a frame can be cut off
        half-recorded; the report and the mirror need series of one length.
        """
        n = min(len(getattr(self, name)) for name in self._SERIES)
        for name in self._SERIES:
            del getattr(self, name)[n:]

    def array(self, name: str) -> NDArray[np.float64]:
        """One recorded series as an array: (n,) or (n, m|k); empty (0, m) if no frame."""
        rows = getattr(self, name)
        if not rows:
            width = len(self.names) if name in ("goals", "intended", "measured") else 0
            return np.zeros((0, width)) if name not in ("times", "sent_at", "work") else np.zeros(0)
        return np.asarray(rows, dtype=np.float64)

    def jitter_ms(self) -> dict[str, float]:
        """Send time minus deadline over the frames sent, in ms: p50, p99, max."""
        if not self.times:
            return {"p50": math.nan, "p99": math.nan, "max": math.nan}
        lateness = (np.asarray(self.sent_at) - np.asarray(self.times)) * 1e3
        return {
            "p50": float(np.percentile(lateness, 50)),
            "p99": float(np.percentile(lateness, 99)),
            "max": float(lateness.max()),
        }


class Player:
    """Plays a :class:`Timeline` on a bus through a map and a safety limiter."""

    def __init__(
        self,
        head: HeadConfig,
        bus: Bus,
        servo_map: ServoMap,
        limiter: SafetyLimiter,
        *,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        late_tolerance: float = 0.25,
        on_frame: Callable[[NDArray[np.float64], NDArray[np.float64]], None] | None = None,
        plan: GoalPlan | None = None,
    ) -> None:
        self.head = head
        self.bus = bus
        self.map = servo_map
        self.limiter = limiter
        self.clock = clock
        self.sleep = sleep
        self.late_tolerance = late_tolerance
        # Called after each frame with the commanded parameters (k,) and the present
        # positions read back (m,), e.g. to mirror the head in a window. It must be quick.
        self.on_frame = on_frame
        self.plan = plan
        self.period = head.bus.period
        self.leads = ServoArrays.from_servos(head.servos).lead
        self.recording = Recording(head.names, self.period)
        # The servos' full answers to the last frame's read-back (position, velocity, effort).
        self.last_states: dict[str, ServoState] = {}
        self._last_k: int | None = None

    def _wait_until(self, deadline: float) -> None:
        # Sleep short of the deadline, then the rest: the OS wakes a sleep late by up to
        # a scheduler tick, and a spin would starve an in-process simulator.
        while True:
            remaining = deadline - self.clock()
            if remaining <= 0:
                return
            self.sleep(remaining - 0.001 if remaining > 0.002 else remaining)

    def send_frame(self, k: int, t: float, targets: NDArray[np.float64], t0: float) -> None:
        """Limit, send and read back one frame due at timeline time ``t``."""
        start = self.clock()
        steps = 1 if self._last_k is None else k - self._last_k
        self._restart_rejoined()
        if steps > GAP_PERIODS:
            self._restart_after_gap(t, steps * self.period)
            steps = 1
        goals = self.limiter.step(targets, steps * self.period)
        self._last_k = k
        active = set(self.bus.active)
        self.bus.write_goals(
            {n: int(g) for n, g in zip(self.head.names, goals, strict=True) if n in active}
        )
        rec = self.recording
        if rec.first_frame_clock is None:
            rec.first_frame_clock = start
        states = self.bus.read_states()
        self.last_states = states
        measured = np.array([states[n].position if n in states else np.nan for n in rec.names])
        done = self.clock()
        rec.times.append(t)
        rec.sent_at.append(start - t0)
        rec.work.append(done - start)
        rec.goals.append(goals)
        rec.measured.append(measured)
        if done - start > self.period:
            rec.overruns += 1
        if start - (t0 + t) > self.late_tolerance * self.period:
            rec.late += 1

    def _restart_after_gap(self, t: float, seconds: float) -> None:
        """Restart the limiter from where the servos are, at rest (see the module docstring);
        a servo that does not answer restarts from its last goal, which it has held through
        the gap.

        A servo need not be at its last goal after a gap: its Bus Watchdog stops it where
        it is once the controller has been silent long enough (mid-move, short of the goal),
        or a hand moved it. Its restart position is then taken no farther from the last goal
        than lets the first goal after the gap stay within one frame's velocity bound of it:
        the goals on the wire never jump, and the servo's own profile (velocity and
        acceleration limits, written at setup) takes it the rest of the way.
        """
        # Outside the frame's budget: the frame is late anyway, and a servo not read here
        # would restart from its last goal and have its Bus Watchdog left unchecked.
        with self.bus.frame_budget(None):
            states = self.bus.read_states()
        last = self.limiter.last.astype(np.float64)
        positions = np.array(
            [
                states[n].position if n in states else g
                for n, g in zip(self.head.names, last, strict=True)
            ]
        )
        lim, dt = self.limiter, self.period
        bound = lim.arrays.frame_step(dt)  # a frame's most, in whole ticks
        first = np.minimum(lim.amax * dt * dt, bound)  # the most a frame from rest moves
        reach = np.maximum(bound - np.ceil(first), 0.0)
        self.limiter.reset(np.clip(positions, last - reach, last + reach))
        self.recording.gaps.append({"t": t, "seconds": seconds})
        self.bus.faults.add(
            "gap",
            None,
            f"{seconds:.2f} s between two frames (at t = {t:.2f} s): the limiter restarted "
            "from the measured positions",
            self.clock(),
        )

    def _read_budget(self, deadline: float) -> float:
        """Seconds the frame due at ``deadline`` has left for its reads, from now."""
        end = deadline + READ_END * self.period - self.clock()
        return max(end, MIN_READ_SHARE * self.period)

    def _restart_rejoined(self) -> None:
        """A servo that rejoined (controller.recovery) resumes from where it is measured."""
        for name, position in self.bus.take_rejoined().items():
            self.limiter.restart(self.head.names.index(name), position)

    def play(
        self,
        timeline: Timeline,
        t0: float,
        stop: threading.Event | None = None,
        hold_after: float = 0.0,
        at_zero: Callable[[], None] | None = None,
    ) -> Recording:
        """Play frames from ``t0`` until the closed timeline's end plus ``hold_after`` s.

        With a plan that has a lead-in, frames start that long before ``t0`` (negative
        timeline times); ``at_zero`` is called once, just before the frame at t = 0 (e.g.
        to start the audio). However it ends (an interrupt included), the recording holds
        whole frames only.
        """
        try:
            return self._play(timeline, t0, stop, hold_after, at_zero)
        finally:
            self.recording.trim()

    def _play(
        self,
        timeline: Timeline,
        t0: float,
        stop: threading.Event | None,
        hold_after: float,
        at_zero: Callable[[], None] | None,
    ) -> Recording:
        rec = self.recording
        if self.plan is not None and not self.plan.started:
            self.plan.start(timeline, self.limiter.last, self.limiter.velocity * self.period)
        k = 0 if self.plan is None else self.plan.first_frame
        while stop is None or not stop.is_set():
            deadline = t0 + k * self.period
            self._wait_until(deadline)
            now = self.clock()
            behind = int((now - deadline) // self.period)
            if behind >= 1:  # this frame's slot is over: skip to the current one
                rec.skipped += behind
                k += behind
                continue
            t = k * self.period
            if timeline.closed and t > timeline.end + hold_after + 1e-9:
                break
            if at_zero is not None and k >= 0:
                at_zero()
                at_zero = None
            if self.plan is not None:
                targets = self.plan.targets(k, timeline)
            else:
                rows = timeline.at(t + self.leads)  # (m, k): each servo at its own lead
                targets = self.map.ticks_per_servo(rows)
            now_params = timeline.at(t)
            with self.bus.frame_budget(self._read_budget(deadline)):
                self.send_frame(k, t, targets, t0)
                rec.commanded.append(now_params)
                rec.intended.append(self.map.ticks(now_params))
                if self.on_frame is not None:
                    self.on_frame(now_params, rec.measured[-1])
            k += 1
        return rec

    def move_to(
        self, targets: NDArray[np.float64], max_time: float = 3.0, tolerance: float = 3.0
    ) -> bool:
        """Ramp every servo to ``targets`` (m,) ticks through the limiter (not recorded).

        Returns True once every goal is at its target and every answering servo has
        arrived within ``tolerance`` ticks, False if that takes over ``max_time`` seconds.
        """
        clamped = np.clip(targets, self.limiter.low, self.limiter.high)
        # With a plan, the way there is planned too: a time-optimal ramp the limiter passes.
        path = None
        if self.plan is not None:
            lim = self.limiter
            try:
                path = ramp(self.plan.limits, lim.last, lim.velocity * self.period, clamped)
            except RuntimeError as exc:  # proved never to happen (tests/controller/test_ramp.py)
                log.error("%s; moving by the limiter alone", exc)  # which gets there too
                path = None
        t0 = self.clock()
        k = 0
        while True:
            aim = clamped if path is None or k >= len(path) else path[k].astype(np.float64)
            self._restart_rejoined()
            goals = self.limiter.step(aim, self.period)
            active = set(self.bus.active)
            self.bus.write_goals(
                {n: int(g) for n, g in zip(self.head.names, goals, strict=True) if n in active}
            )
            if np.all(np.abs(goals - clamped) <= 1.0):
                with self.bus.frame_budget(self._read_budget(t0 + k * self.period)):
                    states = self.bus.read_states()
                if all(
                    abs(states[n].position - clamped[i]) <= tolerance
                    for i, n in enumerate(self.head.names)
                    if n in states
                ):
                    return True
            k += 1
            if k * self.period > max_time:
                return False
            self._wait_until(t0 + k * self.period)
