"""Calibration: each servo's found limits and neutral, a dataclass persisted as TOML.

:func:`calibrate` is the interactive procedure behind ``talkinghead calibrate``. It moves one
servo at a time in small steps, first toward its minimum, then toward its maximum, and
stops a side when the user marks it or when the servo stalls (it no longer reaches its
goal, or its effort is high: a mechanical stop). Questions go through an ``ask`` callable,
so a script (or a test) can answer on stdin.

File format::

    [calibration]
    head = "default-mouth"
    [servos.jaw]
    min = 2048
    max = 2560
    neutral = 2048
    lead_time = 0.0318       # optional, from 'calibrate --lag' (seconds)
    time_constant = 0.0199
    delay = 0.0002
"""

from __future__ import annotations

import contextlib
import time
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from controller import control_table as ct
from controller.bus import BusError
from controller.config import ConfigError, HeadConfig
from controller.dynamixel import DynamixelBus


class CalibrationAborted(RuntimeError):
    """The user quit (or stdin ended) before every servo was calibrated."""


LAG_KEYS: tuple[str, ...] = ("lead_time", "time_constant", "delay")
"""Optional keys of a servo's calibration, written by ``calibrate --lag`` (seconds)."""


@dataclass(frozen=True)
class ServoCalibration:
    """Limits and neutral of one servo, in ticks; its measured lag (s) if calibrated."""

    min: int
    max: int
    neutral: int
    lead_time: float | None = None
    time_constant: float | None = None
    delay: float | None = None

    def __post_init__(self) -> None:
        lo, hi = ct.POSITION_RANGE
        for key in ("min", "max", "neutral"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
                raise ConfigError(
                    key,
                    f"must be an integer tick in {lo}..{hi}, got {value!r}",
                    "re-run 'talkinghead calibrate'",
                )
        if not self.min <= self.neutral <= self.max or self.min >= self.max:
            raise ConfigError(
                "neutral",
                f"need min <= neutral <= max and min < max, got "
                f"{self.min}, {self.neutral}, {self.max}",
                "re-run 'talkinghead calibrate'",
            )


@dataclass(frozen=True)
class Calibration:
    """The calibration of one head: servo name → :class:`ServoCalibration`."""

    head: str
    servos: Mapping[str, ServoCalibration]

    def apply(self, head: HeadConfig) -> HeadConfig:
        """``head`` with these limits; every calibrated servo must exist in it."""
        unknown = set(self.servos) - set(head.names)
        if unknown:
            raise ConfigError(
                f"servos.{sorted(unknown)[0]}",
                f"head {head.name!r} has no such servo (it has {', '.join(head.names)})",
                "calibrate this head, or remove the servo from the file",
            )
        servos = tuple(
            replace(
                s,
                min=c.min,
                max=c.max,
                neutral=c.neutral,
                **{k: getattr(c, k) for k in LAG_KEYS if getattr(c, k) is not None},
            )
            if (c := self.servos.get(s.name))
            else s
            for s in head.servos
        )
        return replace(head, servos=servos)

    def to_toml(self) -> str:
        """The file's text."""
        lines = ["# Written by 'talkinghead calibrate'.", "[calibration]", f'head = "{self.head}"']
        for name, c in self.servos.items():
            lines += [
                "",
                f"[servos.{name}]",
                f"min = {c.min}",
                f"max = {c.max}",
                f"neutral = {c.neutral}",
            ]
            lines += [f"{k} = {getattr(c, k):.6g}" for k in LAG_KEYS if getattr(c, k) is not None]
        return "\n".join(lines) + "\n"

    def save(self, path: str | Path) -> None:
        """Write the TOML file."""
        Path(path).write_text(self.to_toml(), encoding="utf-8")

    @classmethod
    def load(cls, path: str | Path) -> Calibration:
        """Read a calibration file; errors name the file and the key."""
        source = str(path)
        try:
            data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except OSError as exc:
            raise ConfigError(
                "",
                f"cannot read the calibration file ({exc.strerror})",
                "run 'talkinghead calibrate --out FILE' first",
                source,
            ) from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError("", f"not valid TOML ({exc})", "fix the syntax", source) from None
        head = data.get("calibration", {}).get("head", "")
        servos = data.get("servos")
        if not isinstance(servos, dict) or not servos:
            raise ConfigError("servos", "missing or empty", "add [servos.NAME] tables", source)
        out = {}
        for name, table in servos.items():
            try:
                keys = set(table) if isinstance(table, dict) else set()
                if not {"min", "max", "neutral"} <= keys <= {"min", "max", "neutral", *LAG_KEYS}:
                    raise ConfigError(
                        "",
                        f"must have min, max and neutral (and optionally "
                        f"{', '.join(LAG_KEYS)}), got {table!r}",
                        "write min = .., max = .., neutral = ..",
                    )
                lag = {k: _seconds(k, table[k]) for k in LAG_KEYS if k in table}
                out[name] = ServoCalibration(table["min"], table["max"], table["neutral"], **lag)
            except ConfigError as exc:
                raise exc.at(source, f"servos.{name}") from None
        return cls(str(head), out)


def _seconds(key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0 <= value <= 0.5:
        raise ConfigError(
            key,
            f"must be a number of seconds in 0..0.5, got {value!r}",
            "re-run 'talkinghead calibrate --lag'",
        )
    return float(value)


@dataclass
class _Probe:
    bus: DynamixelBus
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
    bus: DynamixelBus,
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
    found: dict[str, ServoCalibration] = {}
    for name in names or head.names:
        servo = head.servo(name)
        lo_win = max(ct.POSITION_RANGE[0], servo.neutral - span)
        hi_win = min(ct.POSITION_RANGE[1], servo.neutral + span)
        tell(f"{name} (ID {servo.id}): searching {lo_win}..{hi_win} in steps of {step} ticks")
        bus.set_position_limits(name, lo_win, hi_win)
        try:
            bus.write_register(name, ct.TORQUE_ENABLE, 1)
            probe = _Probe(bus, name, settle, sleep, clock)
            state = bus.read_states().get(name)
            home = int(min(max(state.position if state else servo.neutral, lo_win), hi_win))
            limits: dict[int, int] = {}
            for sense, side in ((-1, "min"), (1, "max")):
                goal = home
                position, effort = probe.move(goal)
                while sense not in limits:
                    answer = (
                        ""
                        if auto
                        else ask(
                            f"{name} {side}: at {position:.0f} ticks (effort {effort:+.2f}). "
                            "Enter = step, m = mark here, b = back one step and mark, q = quit: "
                        )
                        .strip()
                        .lower()
                    )
                    if answer == "q":
                        raise CalibrationAborted(f"calibration of {name} aborted by the user")
                    if answer in ("m", "b"):
                        limits[sense] = round(position - (sense * step if answer == "b" else 0))
                        break
                    if answer:
                        tell(f"unknown answer {answer!r}; use Enter, m, b or q")
                        continue
                    edge = lo_win if sense < 0 else hi_win
                    if goal == edge:
                        tell(f"{name} {side}: reached the search window edge at {edge}")
                        limits[sense] = edge
                        break
                    goal = min(max(goal + sense * step, lo_win), hi_win)
                    position, effort = probe.move(goal)
                    if abs(position - goal) > stall_ticks or abs(effort) > effort_limit:
                        limits[sense] = round(position - sense * step)
                        tell(
                            f"{name} {side}: stall at {position:.0f} (goal {goal}, effort "
                            f"{effort:+.2f}); limit one step inside, {limits[sense]}"
                        )
                for g in range(goal, home, step if home > goal else -step):
                    probe.move(g)  # back home in steps, never a jump
                probe.move(home)
            low, high = sorted((limits[-1], limits[1]))
            neutral = min(max(servo.neutral, low), high)
            if not auto:
                answer = ask(f"{name} neutral: Enter = {neutral}, or type ticks: ").strip()
                if answer:
                    try:
                        neutral = int(answer)
                    except ValueError:
                        raise CalibrationAborted(f"{answer!r} is not a tick count") from None
            found[name] = ServoCalibration(low, high, min(max(neutral, low), high))
            bus.set_position_limits(name, low, high)
            bus.write_register(name, ct.TORQUE_ENABLE, 0)
            tell(f"{name}: min {low}, max {high}, neutral {found[name].neutral}")
        except BaseException:
            # Aborted mid-search: leave the servo as safe as it was found, with the head
            # file's range back in its limit registers and torque off.
            with contextlib.suppress(BusError):
                bus.write_register(name, ct.TORQUE_ENABLE, 0)
                bus.set_position_limits(name, servo.min, servo.max)
            raise
    return Calibration(head.name, found)
