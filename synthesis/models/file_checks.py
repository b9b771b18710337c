"""What a model file may hold, checked before anything is built from it.

Numbers: :func:`parse_json` parses a model file's bytes and refuses a non-finite number or one
beyond :data:`MAX_MODEL_NUMBER`, naming its field. Pickles: :func:`looks_like_pickle` tells a
pickle or joblib container from its name and first bytes without unpickling it, and
:func:`untrusted_message` is the one line that refuses it (:mod:`synthesis.models.files`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

__all__ = [
    "MAX_MODEL_NUMBER",
    "PICKLE_SUFFIXES",
    "looks_like_pickle",
    "parse_json",
    "untrusted_message",
]

MAX_MODEL_NUMBER = 1e15
"""Largest magnitude of a number in a model file (counts, tree thresholds, parameters are
far smaller); non-finite values are written as ``null``, so ``NaN``/``Infinity`` are refused."""

PICKLE_SUFFIXES = frozenset({".joblib", ".pkl", ".pickle", ".sav", ".gz", ".z", ".bz2", ".xz"})
# First bytes of a pickle (protocol 2+) and of the compressed containers joblib writes.
_PICKLE_MAGIC = (
    b"\x80",
    b"\x1f\x8b",
    b"BZh",
    b"\xfd7zXZ",
    b"ZF",
    b"\x78\x01",
    b"\x78\x9c",
    b"\x78\xda",
    b"\x04\x22\x4d\x18",
)


class _BadNumber:
    """Stands in for a number a model file may not hold, so its field can be named."""

    def __init__(self, text: str) -> None:
        self.text = text


def parse_json(raw: bytes, what: str) -> Any:
    """The JSON value of ``raw`` (``None`` if it is not JSON); ``ValueError`` naming the
    field of the first non-finite number or one beyond ``MAX_MODEL_NUMBER``."""
    bad: list[_BadNumber] = []

    def checked(text: str, cast: type) -> Any:
        value = cast(text) if len(text) <= 40 else math.inf  # no 4,300-digit integers
        if not math.isfinite(value) or abs(value) > MAX_MODEL_NUMBER:
            bad.append(_BadNumber(text if len(text) <= 40 else text[:20] + "..."))
            return bad[-1]
        return value

    try:
        data = json.loads(
            raw.decode("utf-8"),
            parse_constant=lambda text: checked(text, float),  # NaN, Infinity, -Infinity
            parse_int=lambda text: checked(text, int),
            parse_float=lambda text: checked(text, float),
        )
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        return None
    if bad:
        raise ValueError(
            f"{what}: field {_field_of(data, bad[0])} is {bad[0].text}; numbers in a model "
            f"file must be finite and within +-{MAX_MODEL_NUMBER:g} (MAX_MODEL_NUMBER); a "
            "non-finite value is written as null"
        )
    return data


def _field_of(data: Any, target: object) -> str:
    """The dotted path (``learned.n_frames``, ``learned.trees[3].alpha``) of ``target``."""
    stack: list[tuple[Any, str]] = [(data, "")]
    while stack:
        node, where = stack.pop()
        if node is target:
            return where or "(top level)"
        if isinstance(node, dict):
            stack.extend((v, f"{where}.{k}" if where else str(k)) for k, v in node.items())
        elif isinstance(node, list):
            stack.extend((v, f"{where}[{i}]") for i, v in enumerate(node))
    return "(unknown)"  # pragma: no cover  (the marker is in the data it came from)


def looks_like_pickle(path: Path, head: bytes) -> bool:
    """Whether a file is (probably) a pickle or a joblib container, from its name and bytes."""
    return path.suffix.lower() in PICKLE_SUFFIXES or head.startswith(_PICKLE_MAGIC)


def untrusted_message(path: Path) -> str:
    """The one line that refuses a pickle/joblib file and says what to do instead."""
    return (
        f"model file {path} is a pickle/joblib file, which can run arbitrary code when loaded, "
        f"so it was not loaded. If you trust its source, add --trust-model; better, convert it "
        f"once: talkinghead train --convert {path} --trust-model --out "
        f"{path.with_suffix('.json')} (or retrain: talkinghead train CORPUS --out MODEL.json)"
    )
