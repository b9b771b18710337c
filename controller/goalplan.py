"""One utterance's servo goals, planned sentence by sentence as the timeline grows.

:class:`GoalPlan` holds whole-tick goals for the frames ``k = 0, 1, ...`` (timeline time
``k T``) and the model's horn positions under them. Each time the producer appends a
sentence, :meth:`GoalPlan.extend` re-plans from a frame not yet played (``lookback`` s
before the new sentence, never sooner than ``guard`` s after the last frame the player
took) to the new end, starting from the plan's own state there, so the goals stay
continuous with what was planned and played, and the end of one sentence moves early for
the start of the next. Each window ends at rest: if the next sentence comes late, the head
holds. :meth:`GoalPlan.targets` gives the player frame ``k``'s goals.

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
from controller.planner import PlanLimits, PlanState, frame_weights, predict, solve
from controller.timeline import Timeline

KEY_WEIGHT = 20.0
"""Extra weight of a key phone's centre over an ordinary frame (the plan trades error
elsewhere to reach it)."""

KEY_WIDTH_FRAMES = 1.5
"""Half width of a key phone's weight bump, in frames."""


def target_servos(servo_map: ServoMap) -> dict[str, NDArray[np.bool_]]:
    """For each parameter, the servos (m,) bool its measured value is read from (the
    nonzero entries of its row of the inverse map)."""
    inverse = np.linalg.pinv(servo_map.weights)  # (k, m)
    return {name: np.abs(inverse[j]) > 1e-9 for j, name in enumerate(servo_map.names)}


class GoalPlan:
    """The planned goals of one utterance on ``head`` through ``servo_map``."""

    def __init__(
        self,
        head: HeadConfig,
        servo_map: ServoMap,
        *,
        key_weight: float = KEY_WEIGHT,
        lookback: float = 0.5,
        guard: float = 0.1,
    ) -> None:
        self.limits = PlanLimits.from_head(head)
        self.map = servo_map
        self.period = self.limits.period
        self.key_weight = key_weight
        self.lookback_frames = max(0, round(lookback / self.period))
        self.guard_frames = max(1, math.ceil(guard / self.period))
        self._servos_of = target_servos(servo_map)
        m = self.limits.size
        self._goals = np.zeros((0, m), dtype=np.int64)
        self._positions = np.zeros((1, m))
        self._start: PlanState | None = None
        self._planned = 0  # segments planned
        self._played = -1  # highest frame the player took
        self._plan_lock = threading.Lock()
        self._lock = threading.Lock()
        self.windows: list[dict[str, Any]] = []
        self.late_splices = 0

    @property
    def started(self) -> bool:
        """Whether :meth:`start` has given the plan its starting state."""
        return self._start is not None

    def start(self, timeline: Timeline, goals: ArrayLike, step: ArrayLike | None = None) -> None:
        """Begin at the last goals sent (m,) ticks, moving ``step`` ticks a frame, and plan
        what the timeline holds so far."""
        with self._lock:
            self._start = PlanState.at_rest(goals, step)
            self._positions = self._start.position[None, :].copy()
        self.extend(timeline)

    def extend(self, timeline: Timeline) -> None:
        """Plan the sentences appended since the last call (nothing before :meth:`start`)."""
        with self._plan_lock:
            segments = timeline.segments
            if self._start is None or len(segments) <= self._planned:
                return
            t_begin = time.perf_counter()
            with self._lock:
                played = self._played
            first = math.floor(segments[self._planned].start / self.period + 1e-9)
            if self._planned == 0:
                k_from = max(played + 1 + self.guard_frames, 0) if played >= 0 else 0
            elif played < 0:
                k_from = max(first - self.lookback_frames, 0)
            else:
                k_from = max(first - self.lookback_frames, played + 1 + self.guard_frames)
            last = math.floor(timeline.end / self.period + 1e-9)  # last frame the player plays
            n = last - k_from + 1
            self._planned = len(segments)
            if n <= 0:
                return
            with self._lock:
                self._hold_until(k_from)
            state = self._state_at(k_from)
            # x_{k+1} is where goal k is judged
            times = (k_from + 1 + np.arange(n, dtype=np.float64)) * self.period
            ideal = self._ideal(timeline, times)
            weights = self._weights(timeline, times)
            plan = solve(ideal, weights, state, self.limits, end_at_rest=True)
            with self._lock:
                start = k_from
                if self._played >= k_from:  # planning outlasted the guard: splice later
                    self.late_splices += 1
                    start = self._played + 1
                cut = start - k_from
                self._hold_until(start)
                self._goals = np.concatenate([self._goals[:start], plan.goals[cut:]])
                self._positions = np.concatenate(
                    [self._positions[: start + 1], plan.positions[cut + 1 :]]
                )
            self.windows.append(
                {
                    "from_s": k_from * self.period,
                    "frames": n,
                    "iterations": plan.iterations,
                    "converged": plan.converged,
                    "violation": plan.violation,
                    "solve_ms": (time.perf_counter() - t_begin) * 1e3,
                }
            )

    def _hold_until(self, k: int) -> None:
        """Make the plan at least ``k`` frames long by holding its last goal (lock held)."""
        known = self._goals.shape[0]
        if k <= known:
            return
        assert self._start is not None
        last = self._goals[-1] if known else np.rint(self._start.goal).astype(np.int64)
        hold = np.repeat(last[None, :], k - known, axis=0)
        tail = predict(hold, PlanState.at_rest(self._positions[-1]), self.limits)
        self._goals = np.concatenate([self._goals, hold])
        self._positions = np.concatenate([self._positions, tail[1:]])

    def _state_at(self, k: int) -> PlanState:
        """The plan's state when frame ``k``'s goal takes effect."""
        assert self._start is not None
        with self._lock:
            goals, positions = self._goals, self._positions
        history = np.concatenate(
            [(self._start.goal - self._start.step)[None], self._start.goal[None], goals[:k]]
        )
        return PlanState(positions[k].copy(), history[-1].astype(float), history[-1] - history[-2])

    def _ideal(self, timeline: Timeline, times: NDArray[np.float64]) -> NDArray[np.float64]:
        """Ideal horn positions (n, m): each servo's map of the timeline at ``times`` plus
        its dead time."""
        out = np.empty((times.size, self.limits.size))
        for delay in np.unique(self.limits.delay):
            cols = self.limits.delay == delay
            out[:, cols] = self.map.ticks(timeline.at(times + delay))[:, cols]
        return out

    def _weights(self, timeline: Timeline, times: NDArray[np.float64]) -> NDArray[np.float64]:
        lo, hi = times[0] - 1.0, times[-1] + 1.0
        centres = [
            ((p.start + p.end) / 2, self._servos_of[target.parameter])
            for target, p in key_phones(timeline.phones())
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
        if len(timeline.segments) > self._planned or self._start is None:
            if self._start is None:
                raise RuntimeError("GoalPlan.targets before start()")
            self.extend(timeline)
        with self._lock:
            self._played = max(self._played, k)
            if k < self._goals.shape[0]:
                return self._goals[k].astype(np.float64)
            if self._goals.shape[0]:
                return self._goals[-1].astype(np.float64)
            assert self._start is not None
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
