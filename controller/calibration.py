"""The calibration procedure behind ``talkinghead calibrate``: step servos to their limits.

:func:`calibrate` moves one servo at a time in small steps, first toward its minimum, then
toward its maximum, and stops a side when the user marks it or when the servo stalls (it no
longer reaches its goal, or its effort is high: a mechanical stop). Questions go through an
``ask`` callable, so a script (or a test) can answer on stdin. It works on any
:class:`~controller.bus.Bus`.

The data it finds is a :class:`~controller.calibration_data.Calibration` (re-exported here),
which the head file applies without importing this module.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from controller import control_table as ct
from controller.bus import Bus, BusError
from controller.calibration_data import LAG_KEYS, Calibration, ServoCalibration
from controller.config import HeadConfig, ServoConfig

__all__ = ["LAG_KEYS", "Calibration", "CalibrationAborted", "ServoCalibration", "calibrate"]


class CalibrationAborted(RuntimeError):
    """The user quit (or stdin ended) before every servo was calibrated."""


@dataclass
class _Probe:
    bus: Bus
    name: str
    settle: float
    sleep: Callable[[float], None]
    clock: Callable[[], float]

    def move(self, goal: int) -> tuple[float, float]:
        """Send ``goal``, wait until the servo settles; returns (position, effort)."""
        self.bus.write_goals({self.name: goal})
        start = self.clock()
        position, effort = float("nan"), 0.0
        while True:
            self.sleep(0.02)
            state = self.bus.read_states().get(self.name)
            if state is not None:
                position, effort = state.position, state.effort
                if abs(state.velocity) < 5.0 and self.clock() - start > 0.04:
                    break
            if self.clock() - start > self.settle:
                break
        return position, effort


def calibrate(
    bus: Bus,
    head: HeadConfig,
    ask: Callable[[str], str],
    tell: Callable[[str], None],
    *,
    names: Sequence[str] | None = None,
    step: int = 16,
    span: int = 600,
    auto: bool = False,
    stall_ticks: float = 12.0,
    effort_limit: float = 0.8,
    settle: float = 0.5,
    sleep: Callable[[float], None] = time.sleep,
    clock: Callable[[], float] = time.monotonic,
) -> Calibration:
    """Find min, max and neutral of each servo (``names``, default all) by stepping it.

    Each side is searched from the servo's present position in ``step`` ticks, at most
    ``span`` ticks from the head file's neutral. Answers to ``ask``: empty = one step
    further, ``m`` = mark the limit here, ``b`` = back one step and mark, ``q`` = quit.
    With ``auto`` nothing is asked; a side ends at a stall or at the window edge.
    """
    if step <= 0 or span <= 0:
        raise ValueError(f"step and span must be positive ticks, got step={step} span={span}")
    search = _Search(ask, tell, step, span, auto, stall_ticks, effort_limit)
    found: dict[str, ServoCalibration] = {}
    for name in names or head.names:
        servo = head.servo(name)
        window = search.window(bus, servo)
        try:
            found[name] = search.servo(bus, servo, _Probe(bus, name, settle, sleep, clock), window)
        except BaseException:
            # Aborted mid-search: leave the servo as safe as it was found, with the head
            # file's range back in its limit registers and torque off.
            with contextlib.suppress(BusError):
                bus.write_register(name, "torque_enable", 0)
                bus.set_position_limits(name, servo.min, servo.max)
            raise
    return Calibration(head.name, found)


@dataclass(frozen=True)
class _Search:
    """How :func:`calibrate` searches: its questions, step, window and stall rule."""

    ask: Callable[[str], str]
    tell: Callable[[str], None]
    step: int
    span: int
    auto: bool
    stall_ticks: float
    effort_limit: float

    def window(self, bus: Bus, servo: ServoConfig) -> tuple[int, int]:
        """The search window of ``servo``, written to its limit registers."""
        low, high = ct.MODELS[servo.model].position_range  # an AX stops at 1023
        window = (max(low, servo.neutral - self.span), min(high, servo.neutral + self.span))
        self.tell(
            f"{servo.name} (ID {servo.id}): searching {window[0]}..{window[1]} in steps of "
            f"{self.step} ticks"
        )
        bus.set_position_limits(servo.name, *window)
        return window

    def servo(
        self, bus: Bus, servo: ServoConfig, probe: _Probe, window: tuple[int, int]
    ) -> ServoCalibration:
        """Search both sides of ``servo``, ask its neutral, write its limits, torque off."""
        name = servo.name
        bus.write_register(name, "torque_enable", 1)
        state = bus.read_states().get(name)
        home = int(min(max(state.position if state else servo.neutral, window[0]), window[1]))
        limits = {sense: self._side(probe, sense, home, window) for sense in (-1, 1)}
        low, high = sorted((limits[-1], limits[1]))
        neutral = self._neutral(name, min(max(servo.neutral, low), high))
        found = ServoCalibration(low, high, min(max(neutral, low), high))
        bus.set_position_limits(name, low, high)
        bus.write_register(name, "torque_enable", 0)
        self.tell(f"{name}: min {low}, max {high}, neutral {found.neutral}")
        return found

    def _answer(self, question: str) -> str:
        return "" if self.auto else self.ask(question).strip().lower()

    def _side(self, probe: _Probe, sense: int, home: int, window: tuple[int, int]) -> int:
        """The limit on side ``sense`` (-1: min, 1: max), searched from ``home``; the servo
        is stepped back home afterwards, never in a jump."""
        name, step, side = probe.name, self.step, "min" if sense < 0 else "max"
        goal = home
        position, effort = probe.move(goal)
        limit: int | None = None
        while limit is None:
            answer = self._answer(
                f"{name} {side}: at {position:.0f} ticks (effort {effort:+.2f}). "
                "Enter = step, m = mark here, b = back one step and mark, q = quit: "
            )
            if answer == "q":
                raise CalibrationAborted(f"calibration of {name} aborted by the user")
            if answer in ("m", "b"):
                limit = round(position - (sense * step if answer == "b" else 0))
            elif answer:
                self.tell(f"unknown answer {answer!r}; use Enter, m, b or q")
            elif goal == window[sense > 0]:
                self.tell(f"{name} {side}: reached the search window edge at {goal}")
                limit = goal
            else:
                goal = min(max(goal + sense * step, window[0]), window[1])
                position, effort = probe.move(goal)
                if abs(position - goal) > self.stall_ticks or abs(effort) > self.effort_limit:
                    limit = round(position - sense * step)
                    self.tell(
                        f"{name} {side}: stall at {position:.0f} (goal {goal}, effort "
                        f"{effort:+.2f}); limit one step inside, {limit}"
                    )
        for g in range(goal, home, step if home > goal else -step):
            probe.move(g)  # back home in steps, never a jump
        probe.move(home)
        return limit

    def _neutral(self, name: str, suggested: int) -> int:
        if self.auto:
            return suggested
        answer = self.ask(f"{name} neutral: Enter = {suggested}, or type ticks: ").strip()
        if not answer:
            return suggested
        try:
            return int(answer)
        except ValueError:
            raise CalibrationAborted(f"{answer!r} is not a tick count") from None
