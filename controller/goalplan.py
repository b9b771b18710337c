"""One utterance's servo goals, planned sentence by sentence as the timeline grows.

:class:`GoalPlan` holds whole-tick goals for the frames ``k = 0, 1, ...`` (timeline time
``k T``) and the model's horn positions under them. Each time the producer appends a
sentence, :meth:`GoalPlan.extend` re-plans from a frame not yet played (``lookback`` s
before the new sentence, never sooner than ``guard`` s after the last frame the player
took) to the new end, starting from the plan's own state there, so the goals stay
continuous with what was planned and played, and the end of one sentence moves early for
the start of the next. Each window ends at rest: if the next sentence comes late, the head
holds. :meth:`GoalPlan.targets` gives the player frame ``k``'s goals.

The plan may begin before the audio (:attr:`GoalPlan.lead_in`): the servos then move to
the first phone's pose while the audio waits, so the first targets are reached as well.

Thread safety: ``extend`` may run in the producer's thread while the player calls
``targets``; one lock serializes planning, another guards the arrays (held only to read or
swap them, never while solving).
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.config import HeadConfig
from controller.key_targets import key_phones
from controller.mapping import ServoMap
from controller.planner import PlanLimits, PlanState, frame_weights, predict, ramp, solve
from synthesis.timeline import Timeline

KEY_WEIGHT = 20.0
"""Extra weight of a key phone's centre over an ordinary frame (the plan trades error
elsewhere to reach it)."""

KEY_WIDTH_FRAMES = 1.5
"""Half width of a key phone's weight bump, in frames."""

MAX_LEAD_IN_S = 0.3
"""The longest the servos may start before the audio to reach the first phone's pose."""


def target_servos(servo_map: ServoMap) -> dict[str, NDArray[np.bool_]]:
    """For each parameter, the servos (m,) bool its measured value is read from (the
    nonzero entries of its row of the inverse map)."""
    inverse = np.linalg.pinv(servo_map.weights)  # (k, m)
    return {name: np.abs(inverse[j]) > 1e-9 for j, name in enumerate(servo_map.names)}


class GoalPlan:
    """The planned goals of one utterance on ``head`` through ``servo_map``.

    Frames are numbered on the timeline (frame ``k`` at ``k T``); the plan starts at
    :attr:`first_frame` <= 0, the lead-in: frames before the audio, so that the servos can
    be where the first phone needs them when it is heard (at most ``max_lead_in`` s).
    """

    def __init__(
        self,
        head: HeadConfig,
        servo_map: ServoMap,
        *,
        key_weight: float = KEY_WEIGHT,
        lookback: float = 0.5,
        guard: float = 0.1,
        max_lead_in: float = MAX_LEAD_IN_S,
    ) -> None:
        self.limits = PlanLimits.from_head(head)
        self.map = servo_map
        self.period = self.limits.period
        self.key_weight = key_weight
        self.lookback_frames = max(0, round(lookback / self.period))
        self.guard_frames = max(1, math.ceil(guard / self.period))
        self.max_lead_in_frames = max(0, math.floor(max_lead_in / self.period + 1e-9))
        self.first_frame = 0
        self._servos_of = target_servos(servo_map)
        m = self.limits.size
        self._goals = np.zeros((0, m), dtype=np.int64)  # row i: frame first_frame + i
        self._positions = np.zeros((1, m))  # row i: the horn when row i's goal takes effect
        self._start: PlanState | None = None
        self._planned = 0  # segments planned
        self._played: int | None = None  # highest frame the player took
        self._plan_lock = threading.Lock()
        self._lock = threading.Lock()
        self._first_taken = threading.Event()
        self.windows: list[dict[str, Any]] = []
        self.late_splices = 0

    @property
    def started(self) -> bool:
        """Whether :meth:`start` has given the plan its starting state."""
        return self._start is not None

    @property
    def lead_in(self) -> float:
        """Seconds the plan starts before the audio (``-first_frame`` frames)."""
        return -self.first_frame * self.period

    def start(self, timeline: Timeline, goals: ArrayLike, step: ArrayLike | None = None) -> None:
        """Begin at the last goals sent (m,) ticks, moving ``step`` ticks a frame, and plan
        what the timeline holds so far. The lead-in is what the fastest move to the first
        frame's pose takes, plus three time constants to settle (none if already there)."""
        state = PlanState.at_rest(goals, step)
        lead = 0
        if timeline.segments:
            first_pose = self._ideal(timeline, np.zeros(1))[0]
            moves = ramp(self.limits, state.goal, state.step, first_pose).shape[0]
            if moves:
                tau = -self.period / np.log(np.clip(self.limits.lag, 1e-12, 1.0 - 1e-12))
                settle = math.ceil(3.0 * float(np.max(tau, initial=0.0)) / self.period)
                lead = min(moves + settle, self.max_lead_in_frames)
        with self._lock:
            self._start = state
            self.first_frame = -lead
            self._positions = state.position[None, :].copy()
        # Only the first sentence before the first frame; any others already there right
        # after, beside the player (so first motion does not wait for all of them).
        self.extend(timeline, upto=1)
        if len(timeline.segments) > 1:
            threading.Thread(target=self._extend_later, args=(timeline,), daemon=True).start()

    def _extend_later(self, timeline: Timeline) -> None:
        # Once the first frame is out: planning beside it would hold the GIL it needs.
        self._first_taken.wait(timeout=1.0)
        self.extend(timeline)

    def extend(self, timeline: Timeline, upto: int | None = None) -> None:
        """Plan the sentences appended since the last call (nothing before :meth:`start`),
        or only as far as sentence ``upto`` (a count)."""
        with self._plan_lock:
            segments = timeline.segments
            if upto is not None:
                segments = segments[:upto]
            if self._start is None or len(segments) <= self._planned:
                return
            t_begin = time.perf_counter()
            with self._lock:
                played = self._played
            # The first frame to (re)plan: never one the player may already be taking.
            soonest = self.first_frame if played is None else played + 1 + self.guard_frames
            if self._planned:
                first = math.floor(segments[self._planned].start / self.period + 1e-9)
                soonest = max(soonest, first - self.lookback_frames)
            last = math.floor(segments[-1].end / self.period + 1e-9)  # the last frame played
            n = last - soonest + 1
            self._planned = len(segments)
            if n <= 0:
                return
            i_from = soonest - self.first_frame
            with self._lock:
                self._hold_until(i_from)
            state = self._state_at(i_from)
            # x_{k+1} is where goal k is judged
            times = (soonest + 1 + np.arange(n, dtype=np.float64)) * self.period
            plan = solve(
                self._ideal(timeline, times),
                self._weights(timeline, times),
                state,
                self.limits,
                end_at_rest=True,
            )
            with self._lock:
                start = i_from
                if self._played is not None and self._played - self.first_frame >= i_from:
                    self.late_splices += 1  # planning outlasted the guard: splice later
                    start = self._played - self.first_frame + 1
                cut = start - i_from
                self._hold_until(start)
                self._goals = np.concatenate([self._goals[:start], plan.goals[cut:]])
                self._positions = np.concatenate(
                    [self._positions[: start + 1], plan.positions[cut + 1 :]]
                )
            self.windows.append(
                {
                    "from_s": soonest * self.period,
                    "frames": n,
                    "iterations": plan.iterations,
                    "converged": plan.converged,
                    "violation": plan.violation,
                    "solve_ms": (time.perf_counter() - t_begin) * 1e3,
                }
            )

    def _hold_until(self, rows: int) -> None:
        """Make the plan at least ``rows`` frames long by holding its last goal (lock held)."""
        known = self._goals.shape[0]
        if rows <= known:
            return
        assert self._start is not None
        last = self._goals[-1] if known else np.rint(self._start.goal).astype(np.int64)
        hold = np.repeat(last[None, :], rows - known, axis=0)
        tail = predict(hold, PlanState.at_rest(self._positions[-1]), self.limits)
        self._goals = np.concatenate([self._goals, hold])
        self._positions = np.concatenate([self._positions, tail[1:]])

    def _state_at(self, row: int) -> PlanState:
        """The plan's state when row ``row``'s goal takes effect."""
        assert self._start is not None
        with self._lock:
            goals, positions = self._goals, self._positions
        history = np.concatenate(
            [(self._start.goal - self._start.step)[None], self._start.goal[None], goals[:row]]
        )
        return PlanState(
            positions[row].copy(), history[-1].astype(float), history[-1] - history[-2]
        )

    def _ideal(self, timeline: Timeline, times: NDArray[np.float64]) -> NDArray[np.float64]:
        """Ideal horn positions (n, m): each servo's map of the timeline at ``times`` plus
        its dead time (before t = 0 the first frame's pose)."""
        out = np.empty((times.size, self.limits.size))
        for delay in np.unique(self.limits.delay):
            cols = self.limits.delay == delay
            out[:, cols] = self.map.ticks(timeline.at(times + delay))[:, cols]
        return out

    def _weights(self, timeline: Timeline, times: NDArray[np.float64]) -> NDArray[np.float64]:
        lo, hi = times[0] - 1.0, times[-1] + 1.0
        centres = [
            ((p.start + p.end) / 2, self._servos_of[target.parameter])
            # Only the sentences near the window: all phones would cost O(text) a sentence.
            for target, p in key_phones(timeline.phones_between(lo, hi))
            if lo <= (p.start + p.end) / 2 <= hi and target.parameter in self._servos_of
        ]
        width = KEY_WIDTH_FRAMES * self.period
        return frame_weights(
            times + float(np.mean(self.limits.delay)),
            centres,
            self.limits.size,
            self.key_weight,
            width,
        )

    def targets(self, k: int, timeline: Timeline) -> NDArray[np.float64]:
        """Goals (m,) ticks for frame ``k``; plans sentences not yet planned first. Past the
        plan's end the last goal holds (the plan ends at rest)."""
        if self._start is None:
            raise RuntimeError("GoalPlan.targets before start()")
        if len(timeline) > self._planned:  # O(1): this runs every frame
            self.extend(timeline)
        self._first_taken.set()
        with self._lock:
            self._played = k if self._played is None else max(self._played, k)
            row = k - self.first_frame
            if 0 <= row < self._goals.shape[0]:
                return self._goals[row].astype(np.float64)
            if self._goals.shape[0] and row >= 0:
                return self._goals[-1].astype(np.float64)
            return self._start.goal.copy()

    def summary(self) -> dict[str, Any]:
        """For the report: the windows solved, their cost and the servo model used."""
        solve_ms = [w["solve_ms"] for w in self.windows]
        planned_s = sum(w["frames"] for w in self.windows) * self.period
        tau = np.where(
            self.limits.lag > 0,
            -self.period / np.log(np.where(self.limits.lag > 0, self.limits.lag, 0.5)),
            0.0,
        )
        return {
            "mode": "on",
            "windows": len(self.windows),
            "planned_s": planned_s,
            "lead_in_s": self.lead_in,  # the servos started this much before the audio
            "first_window_ms": solve_ms[0] if solve_ms else None,  # before the first frame
            "solve_ms_total": float(sum(solve_ms)),
            "solve_ms_max": max(solve_ms, default=None),
            "iterations_max": max((w["iterations"] for w in self.windows), default=None),
            "converged": all(w["converged"] for w in self.windows),
            "violation_max": max((w["violation"] for w in self.windows), default=None),
            "late_splices": self.late_splices,
            "time_constant_s": dict(zip(self.limits.names, tau.tolist(), strict=True)),
            "delay_s": dict(zip(self.limits.names, self.limits.delay.tolist(), strict=True)),
            "key_weight": self.key_weight,
        }
