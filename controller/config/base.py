"""What every controller file format shares: :class:`ConfigError`, checked numbers, safe TOML.

The head file (:mod:`controller.config`) and the calibration file
(:mod:`controller.calibration_data`) are read through :func:`read_toml`, which names the file
in every error, refuses text that is not UTF-8, and bounds the size and the nesting depth
before :mod:`tomllib` sees the text (tomllib recurses once per nested array or inline table,
so a few hundred levels end in a RecursionError). A path that is not a regular file (a FIFO,
a device) is refused without waiting on it (:mod:`synthesis.inputs`).
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from synthesis.inputs import open_regular

MAX_FILE_BYTES = 1_000_000
"""A head or calibration file is a few kB; anything above this is not one."""

MAX_NESTING = 16
"""Deepest nesting of arrays and inline tables accepted (a head file needs 3: a curve)."""


class ConfigError(ValueError):
    """A bad head or calibration file: names the file, the key and the fix."""

    def __init__(self, key: str, problem: str, fix: str, source: str = "") -> None:
        self.key, self.problem, self.fix, self.source = key, problem, fix, source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}key '{key}': {problem}; fix: {fix}")

    def at(self, source: str, prefix: str = "") -> ConfigError:
        """The same error, located in ``source`` under the key prefix ``prefix``."""
        key = ".".join(k for k in (prefix, self.key) if k)
        return ConfigError(key, self.problem, self.fix, source or self.source)


def number(
    key: str,
    value: object,
    *,
    low: float | None = None,
    high: float | None = None,
    positive: bool = False,
    fix: str | None = None,
) -> float:
    """``value`` as a finite float in ``[low, high]`` (and ``> 0`` if ``positive``)."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(key, f"must be a finite number, got {value!r}", f"set {key} to a number")
    if positive and value <= 0:
        raise ConfigError(key, f"must be positive, got {value!r}", fix or f"set {key} above 0")
    if (low is not None and value < low) or (high is not None and value > high):
        span = _span(low, high)
        raise ConfigError(key, f"must be {span}, got {value!r}", fix or f"set {key} {span}")
    return float(value)


def integer(key: str, value: object, *, low: int | None = None, high: int | None = None) -> int:
    """``value`` as an int (not a bool) in ``[low, high]``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(key, f"must be an integer, got {value!r}", f"set {key} to a whole number")
    if (low is not None and value < low) or (high is not None and value > high):
        span = _span(low, high)
        raise ConfigError(key, f"must be {span}, got {value}", f"set {key} {span}")
    return value


def _span(low: float | None, high: float | None) -> str:
    if low is not None and high is not None:
        return f"between {low:g} and {high:g}"
    return f">= {low:g}" if low is not None else f"<= {high:g}"


def check_known(table: Mapping[str, Any], known: Iterable[str], prefix: str, what: str) -> None:
    """Refuse a key of ``table`` not in ``known``; the fix suggests the closest known one."""
    names = sorted(known)
    for key in table:
        if key not in names:
            close = difflib.get_close_matches(str(key), names, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise ConfigError(
                ".".join(k for k in (prefix, str(key)) if k),
                f"unknown {what}",
                f"{hint}remove it or use one of {', '.join(names)}",
            )


def nesting_depth(text: str, limit: int) -> int:
    """Deepest bracket nesting of TOML ``text`` outside strings and comments, up to ``limit + 1``.

    Stops counting once ``limit`` is passed, so a hostile file costs one linear scan.
    """
    depth = deepest = 0
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c == "#":
            end = text.find("\n", i)
            i = n if end < 0 else end
            continue
        if c in "\"'":
            triple = text.startswith(c * 3, i)
            quote = c * 3 if triple else c
            j = i + len(quote)
            while j < n:
                if c == '"' and text[j] == "\\":
                    j += 2
                    continue
                if text.startswith(quote, j):
                    break
                if not triple and text[j] == "\n":
                    break  # an unterminated string: tomllib will say so
                j += 1
            i = j + len(quote)
            continue
        if c in "[{":
            depth += 1
            deepest = max(deepest, depth)
            if deepest > limit:
                return deepest
        elif c in "]}":
            depth = max(0, depth - 1)
        i += 1
    return deepest


def read_toml(path: str | Path, what: str, missing_fix: str) -> dict[str, Any]:
    """Parse the TOML file ``path`` (a ``what``, e.g. "head file"); ConfigError names it."""
    source = str(path)
    try:
        with open_regular(path) as f:  # a FIFO would block a plain open()
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ConfigError(
            "", f"cannot read the {what} ({exc.strerror or exc})", missing_fix, source
        ) from None
    if len(raw) > MAX_FILE_BYTES:
        raise ConfigError(
            "",
            f"larger than {MAX_FILE_BYTES} bytes, not a {what}",
            f"pass the {what} itself (a few kB of TOML)",
            source,
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            "",
            f"not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start})",
            "save the file as UTF-8",
            source,
        ) from None
    if nesting_depth(text, MAX_NESTING) > MAX_NESTING:
        raise ConfigError(
            "",
            f"arrays or tables nested deeper than {MAX_NESTING} levels",
            f"a {what} needs at most 3 levels, e.g. curve = [[0, 0], [1, 1]]",
            source,
        )
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("", f"not valid TOML ({exc})", "fix the TOML syntax", source) from None
    except RecursionError:  # belt and braces: the depth scan should have caught it
        raise ConfigError(
            "", "nested too deeply to parse", "remove the deep nesting", source
        ) from None
