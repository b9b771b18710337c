"""The parameters of a Cohen–Massaro model: the hand table plus fitted adjustments (data only).

A phone s gets, per parameter p (order :data:`synthesis.types.PARAMETERS`):

- target ``T = T_table(k) + Δ_class(c) + Δ_key(k)``;
- dominance magnitude ``log α = log α_table(k) + ε_class(c)``;
- decay rates ``θ_before = θ_table,before(k) · exp(g_before + η_before(c))`` and the same after
  the centre, floored at :data:`THETA_FLOOR`,
- a ``lead`` per parameter (seconds, the table's is 0): the gestures run that much ahead of
  the phones' times (the model is read at t + lead), as articulation leads the acoustic
  boundaries phone labels mark,

where k is the phone's target key (:func:`synthesis.inventory.czech_map.target_key`: its Czech
equivalent, length removed) and c its class (:func:`fit_class`) when ``mapped``; with
``mapped`` false (the hand table itself) k is the phone's own symbol. A class or key without a
fitted value has adjustment 0, so an unseen phone keeps the table's values plus its class's
shift. Everything here is plain numbers: :meth:`CMParameters.to_dict` and
:meth:`CMParameters.from_dict` are the JSON form of model files.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from synthesis import inventory
from synthesis.inventory.czech_map import target_key
from synthesis.models.cm_table import EXPONENT_C, phone_class, table_entry
from synthesis.types import PARAMETERS

THETA_FLOOR: float = 5.0
"""Smallest decay rate θ (1/s, for c = 1: a spread of at most 0.2 s). A gesture that reaches
further than a few segments is not coarticulation any more; the floor also keeps the fitted
dominance within :data:`MAX_REACH`."""

MAX_REACH: float = 1.0
"""Seconds beyond which (past a held pause's interior) a phone has no dominance at a frame.
At the floor rate its weight there is below exp(-5) of its peak."""

MAX_LEAD: float = 0.1
"""Largest lead (seconds) a model may have: articulation leads its acoustic boundaries by tens
of milliseconds, not by a phone or more."""

Quad = tuple[float, float, float, float]


@cache
def fit_class(key: str) -> str:
    """The class whose fitted adjustments a target key shares: its table class
    (:func:`cm_table.phone_class`), kept apart (suffix ``[en]``) for a key the Czech inventory
    lacks, so that an English phone without a Czech counterpart (American ɔ, which is low
    and weakly rounded) never moves the class of a Czech phone (o)."""
    klass = phone_class(key)
    return klass if "cs" in inventory.get(key).languages else f"{klass} [en]"


_FIELDS = (
    "class_target",
    "key_target",
    "class_log_alpha",
    "class_log_theta_before",
    "class_log_theta_after",
)


def _quad(value: Any, what: str) -> Quad:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (len(PARAMETERS),) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be {len(PARAMETERS)} finite numbers, got {value!r}")
    return tuple(float(v) for v in arr)  # type: ignore[return-value]


@dataclass(frozen=True)
class CMParameters:
    """Adjustments of the hand table (see the module docstring); all zero is the table."""

    mapped: bool = True
    exponent: float = EXPONENT_C
    class_target: Mapping[str, Quad] = field(default_factory=dict)
    key_target: Mapping[str, Quad] = field(default_factory=dict)
    class_log_alpha: Mapping[str, Quad] = field(default_factory=dict)
    class_log_theta_before: Mapping[str, Quad] = field(default_factory=dict)
    class_log_theta_after: Mapping[str, Quad] = field(default_factory=dict)
    log_theta_before: Quad = (0.0, 0.0, 0.0, 0.0)
    log_theta_after: Quad = (0.0, 0.0, 0.0, 0.0)
    lead: Quad = (0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not (isinstance(self.exponent, int | float) and 0.25 <= self.exponent <= 4.0):
            raise ValueError(f"exponent c must lie in [0.25, 4], got {self.exponent!r}")
        for name in _FIELDS:
            table = {str(k): _quad(v, f"{name}[{k!r}]") for k, v in getattr(self, name).items()}
            object.__setattr__(self, name, table)
        for name in ("log_theta_before", "log_theta_after", "lead"):
            object.__setattr__(self, name, _quad(getattr(self, name), name))
        if max(abs(v) for v in self.lead) > MAX_LEAD:
            raise ValueError(f"lead must lie within ±{MAX_LEAD:g} s, got {self.lead!r}")
        object.__setattr__(self, "_cache", {})

    @classmethod
    def table(cls) -> CMParameters:
        """The hand table of :mod:`synthesis.models.cm_table`, unmapped and unadjusted."""
        return cls(mapped=False)

    def key(self, symbol: str) -> str:
        """The symbol whose table entry and key adjustment ``symbol`` uses."""
        return target_key(symbol) if self.mapped else inventory.get(symbol).symbol

    def entry(self, symbol: str) -> tuple[Quad, Quad, Quad, Quad]:
        """(target, log α, θ before, θ after) of one phone, each per parameter."""
        cache: dict[str, tuple[Quad, Quad, Quad, Quad]] = self._cache  # type: ignore[attr-defined]
        hit = cache.get(symbol)
        if hit is not None:
            return hit
        key = self.key(symbol)
        base = table_entry(key)
        klass = fit_class(key)
        zero = np.zeros(len(PARAMETERS))

        def adj(name: str, k: str) -> NDArray[np.float64]:
            return np.asarray(getattr(self, name).get(k, zero))

        target = np.asarray(base.target) + adj("class_target", klass) + adj("key_target", key)
        log_alpha = np.log(base.alpha) + adj("class_log_alpha", klass)
        c = float(self.exponent)
        shift_b = np.asarray(self.log_theta_before) + adj("class_log_theta_before", klass)
        shift_a = np.asarray(self.log_theta_after) + adj("class_log_theta_after", klass)
        theta_b = np.asarray(base.spread_before) ** (-c) * np.exp(shift_b)
        theta_a = np.asarray(base.spread_after) ** (-c) * np.exp(shift_a)
        theta_b, theta_a = np.maximum(theta_b, THETA_FLOOR), np.maximum(theta_a, THETA_FLOOR)
        out = tuple(tuple(float(v) for v in a) for a in (target, log_alpha, theta_b, theta_a))
        cache[symbol] = out  # type: ignore[assignment]
        return out  # type: ignore[return-value]

    def arrays(
        self, symbols: Sequence[str]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Targets, log α, θ before, θ after of each phone, each of shape (n, 4)."""
        entries = [self.entry(s) for s in symbols]
        if not entries:
            empty = np.zeros((0, len(PARAMETERS)))
            return empty, empty, empty, empty
        parts = [np.array([e[k] for e in entries], dtype=np.float64) for k in range(4)]
        return parts[0], parts[1], parts[2], parts[3]

    # --- JSON form -------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready numbers: per-parameter lists keyed by :data:`PARAMETERS` order."""
        out: dict[str, Any] = {"mapped": self.mapped, "exponent": self.exponent}
        for name in _FIELDS:
            out[name] = {k: list(v) for k, v in sorted(getattr(self, name).items())}
        out["log_theta_before"] = list(self.log_theta_before)
        out["log_theta_after"] = list(self.log_theta_after)
        out["lead"] = list(self.lead)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CMParameters:
        """The inverse of :meth:`to_dict`; raises ``ValueError`` naming a bad field."""
        if not isinstance(data, Mapping):
            raise ValueError(f"Cohen–Massaro parameters must be a JSON object, got {data!r}")
        known = {"mapped", "exponent", *_FIELDS, "log_theta_before", "log_theta_after", "lead"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown Cohen–Massaro parameter fields {unknown}")
        kwargs: dict[str, Any] = {}
        for name in _FIELDS:
            value = data.get(name, {})
            if not isinstance(value, Mapping):
                raise ValueError(f"{name} must map names to {len(PARAMETERS)} numbers")
            kwargs[name] = value
        mapped = data.get("mapped", True)
        exponent = data.get("exponent", EXPONENT_C)
        if not isinstance(mapped, bool):
            raise ValueError(f"mapped must be true or false, got {mapped!r}")
        if not isinstance(exponent, int | float) or not math.isfinite(exponent):
            raise ValueError(f"exponent must be a number, got {exponent!r}")
        return cls(
            mapped=mapped,
            exponent=float(exponent),
            log_theta_before=data.get("log_theta_before", (0.0,) * 4),
            log_theta_after=data.get("log_theta_after", (0.0,) * 4),
            lead=data.get("lead", (0.0,) * 4),
            **kwargs,
        )
