"""Calibration data: each servo's found limits and neutral, a dataclass persisted as TOML.

The procedure that finds them (stepping servos on a bus) is :mod:`controller.calibration`;
this module only holds and checks the data, so the head file (:mod:`controller.config`) can
apply a calibration without importing anything that talks to a bus.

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

import os
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from controller.config.base import ConfigError, check_known, number, read_toml
from controller.control_table import POSITION_RANGE

if TYPE_CHECKING:
    from controller.config import HeadConfig

_FIX = "re-run 'talkinghead calibrate'"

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
        lo, hi = POSITION_RANGE
        for key in ("min", "max", "neutral"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
                problem = f"must be an integer tick in {lo}..{hi}, got {value!r}"
                raise ConfigError(key, problem, _FIX)
        if not self.min <= self.neutral <= self.max or self.min >= self.max:
            raise ConfigError(
                "neutral",
                f"need min <= neutral <= max and min < max, got "
                f"{self.min}, {self.neutral}, {self.max}",
                _FIX,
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
            lines += ["", f"[servos.{name}]", f"min = {c.min}", f"max = {c.max}"]
            lines.append(f"neutral = {c.neutral}")
            lines += [f"{k} = {getattr(c, k):.6g}" for k in LAG_KEYS if getattr(c, k) is not None]
        return "\n".join(lines) + "\n"

    def save(self, path: str | Path) -> None:
        """Write the TOML file: to a temporary file beside it, then renamed into place."""
        target = Path(path)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent or ".")
        try:
            os.fchmod(fd, 0o644)  # mkstemp's 0600 would hide the file from other users
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(self.to_toml())
            os.replace(tmp, target)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    @classmethod
    def load(cls, path: str | Path) -> Calibration:
        """Read a calibration file; errors name the file and the key."""
        source = str(path)
        data = read_toml(path, "calibration file", "run 'talkinghead calibrate --out FILE' first")
        try:
            check_known(data, ("calibration", "servos"), "", "table")
        except ConfigError as exc:
            raise exc.at(source) from None
        meta = data.get("calibration", {})
        head = meta.get("head", "") if isinstance(meta, dict) else ""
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
    return number(key, value, low=0.0, high=0.5, fix="re-run 'talkinghead calibrate --lag'")
