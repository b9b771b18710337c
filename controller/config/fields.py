"""Field metadata for the head file's dataclasses, and the one validator that reads it.

Each key of a head-file table is a dataclass field declared with :func:`setting`: its
:class:`Setting` says what the key holds (kind, range, choices, a check), how an error
about it reads (problem and fix) and what it means (``doc``, which the README's key table
is generated from, :mod:`controller.config.docs`). :func:`validate` checks every field of
an instance in declaration order and raises the first :class:`ConfigError`, worded as
:func:`~controller.config.base.number` and :func:`~controller.config.base.integer` word
theirs; checks across keys stay hand-written in each class's ``__post_init__``.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Iterator
from dataclasses import MISSING, dataclass, field
from typing import Any

from controller.config.base import ConfigError, integer, number

__all__ = ["Setting", "required_keys", "setting", "settings", "validate"]


@dataclass(frozen=True)
class Setting:
    """What one head-file key holds.

    ``kind`` (``int``, ``float``, ``bool`` or ``str``): ``int`` and ``float`` are checked
    by ``integer``/``number`` (with ``low``, ``high``, ``positive``; ``fix`` replaces the
    default fix of a range error), ``bool`` must be true or false; a string is what its
    ``check`` or ``choices`` say. ``check`` is a predicate the value must pass and
    ``choices`` the values it may take; either's error reads ``problem`` (a format string
    of ``value``, ``choices`` and ``key``) and ``fix`` (the same, default "use one of
    ..."; a brace is doubled); a number's range error keeps ``fix`` as written. ``over`` is
    ``(limit, problem, fix)``: a number above ``limit`` is refused with these words.
    ``optional``: None is accepted (and kept). ``required``: a table must give the key even
    though the dataclass has a default. ``coerce`` turns the checked value into the stored
    one. ``doc`` is the key's meaning in the README's table; ``allowed`` and ``typename``
    override what the table shows as allowed values and type (default: from the metadata).
    """

    kind: type = str
    doc: str = ""
    low: float | None = None
    high: float | None = None
    positive: bool = False
    choices: tuple[Any, ...] | None = None
    check: Callable[[Any], bool] | None = None
    problem: str = "must be one of {choices}, got {value!r}"
    fix: str | None = None
    refuse_bool: bool = False
    over: tuple[float, str, str] | None = None
    optional: bool = False
    required: bool = False
    coerce: Callable[[Any], Any] | None = None
    allowed: str | None = None
    typename: str | None = None

    def checked(self, key: str, value: Any) -> Any:
        """``value`` checked as ``key`` and coerced; ConfigError naming ``key`` if bad."""
        if value is None and self.optional:
            return None
        if self.kind is float:
            value = self._number(key, value)
        elif self.kind is int:
            integer(key, value, low=_int(self.low), high=_int(self.high))
        elif self.kind is bool and not isinstance(value, bool):
            raise ConfigError(key, f"must be true or false, got {value!r}", self.fix or "")
        bad_choice = self.choices is not None and (
            (self.refuse_bool and isinstance(value, bool)) or value not in self.choices
        )
        if bad_choice or (self.check is not None and not self.check(value)):
            choices = ", ".join(map(str, self.choices or ()))
            words = {"value": value, "choices": choices, "key": key}
            raise ConfigError(
                key,
                self.problem.format(**words),
                (self.fix or "use one of {choices}").format(**words),
            )
        return value if self.coerce is None else self.coerce(value)

    def _number(self, key: str, value: Any) -> Any:
        checked = number(
            key, value, low=self.low, high=self.high, positive=self.positive, fix=self.fix
        )
        if self.over is not None and checked > self.over[0]:
            _limit, problem, fix = self.over
            raise ConfigError(key, problem.format(value=checked, key=key), fix.format(key=key))
        return value  # stored as given (an int stays an int), as the head file wrote it


def _int(bound: float | None) -> int | None:
    return None if bound is None else int(bound)


def setting(default: Any = MISSING, *, factory: Any = MISSING, **meta: Any) -> Any:
    """A dataclass field with a :class:`Setting` (keyword arguments) as its metadata."""
    info = {"setting": Setting(**meta)}
    if factory is not MISSING:
        return field(default_factory=factory, metadata=info)
    return field(default=default, metadata=info)


def settings(cls: type) -> Iterator[tuple[dataclasses.Field[Any], Setting]]:
    """``(field, setting)`` of each field of dataclass ``cls`` that has a :class:`Setting`."""
    return iter(_settings(cls))


@functools.cache
def _settings(cls: type) -> tuple[tuple[dataclasses.Field[Any], Setting], ...]:
    # Once per class: every servo of every head file is validated through this list.
    return tuple(
        (f, f.metadata["setting"]) for f in dataclasses.fields(cls) if "setting" in f.metadata
    )


def required_keys(cls: type) -> list[str]:
    """The keys a table for ``cls`` must give: fields without a default, and ``required``."""
    return [
        f.name
        for f, s in settings(cls)
        if s.required or (f.default is MISSING and f.default_factory is MISSING)
    ]


def validate(obj: Any) -> None:
    """Check every field of the dataclass instance ``obj`` by its :class:`Setting`, in
    declaration order, storing the coerced values (``obj`` may be frozen)."""
    for f, s in settings(type(obj)):
        value = getattr(obj, f.name)
        checked = s.checked(f.name, value)
        if checked is not value:
            object.__setattr__(obj, f.name, checked)
