"""The phone inventory: every IPA phone the pipeline knows, with its phonetic classes.

>>> from synthesis.inventory import get, canonical
>>> canonical("ˈts")
't͡s'
>>> get("r̝").has("trill"), get("r̝").has("fricative"), get("r").has("fricative")
(True, True, False)

Classes and features come from panphon (its feature vectors, turned into classes by the rules
in :mod:`synthesis.inventory.classes`) with the small documented corrections of
:data:`synthesis.inventory.data.OVERRIDES`. Spellings are canonicalized by :func:`canonical`:

- stress and syllable marks (``ˈ ˌ .``) are removed;
- untied affricates and diphthongs get tie bars (``ts`` -> ``t͡s``, ``oʊ`` -> ``o͡ʊ``,
  ``eɪ`` -> ``e͡ɪ``, ``aɪə`` -> ``a͡ɪ͡ə``), as do the ligatures ``ʦ ʧ ʤ``;
- ASCII ``g`` becomes ``ɡ`` and ``:`` becomes ``ː``;
- ``h`` becomes ``ɦ`` (Czech h is voiced; espeak writes ``h``; English h shares the symbol,
  since voicing of a glottal fricative is invisible);
- every pause spelling of :data:`synthesis.types.PAUSE_ALIASES` becomes :data:`PAUSE`.

Czech ř is ``r̝`` (voiceless ``r̝̊``) and never collapses into ``r``.
ARPAbet and TIMIT labels are mapped by :func:`synthesis.inventory.arpabet.arpabet_to_ipa`.
"""

from __future__ import annotations

import unicodedata
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from types import MappingProxyType
from typing import Any

from synthesis.inventory.classes import CLASSES, composite_classes, derive_classes
from synthesis.inventory.data import (
    ALIASES,
    CENTRAL_VOWELS,
    CHARACTER_SPELLINGS,
    LANGUAGES,
    OVERRIDES,
    STRIPPED,
    TIE,
)
from synthesis.types import PAUSE, PAUSE_ALIASES

__all__ = [
    "CLASSES",
    "PAUSE",
    "PhoneInfo",
    "UnknownPhoneError",
    "canonical",
    "get",
    "is_known",
    "symbols",
]


class UnknownPhoneError(ValueError):
    """A phone symbol the inventory does not know; the message names it."""

    def __init__(self, symbol: str, raw: str | None = None, where: str = "") -> None:
        self.symbol = symbol
        shown = repr(symbol) if raw is None or raw == symbol else f"{raw!r} (read as {symbol!r})"
        prefix = f"{where}: " if where else ""
        super().__init__(
            f"{prefix}unknown phone {shown}: not in the phone inventory; use an IPA symbol from "
            f"synthesis.inventory.symbols() (e.g. 'a', 't͡s', 'r̝') or a pause "
            f"({', '.join(sorted(a for a in PAUSE_ALIASES if a))})"
        )


@dataclass(frozen=True)
class PhoneInfo:
    """One phone of the inventory.

    ``features`` is the panphon vector (feature name -> -1, 0 or +1; empty for the pause),
    ``components`` the parts of a diphthong (empty for a single segment), ``languages`` the
    languages whose symbol lists name the phone.
    """

    symbol: str
    classes: frozenset[str]
    features: Mapping[str, int]
    components: tuple[str, ...] = ()
    languages: frozenset[str] = field(default_factory=frozenset)

    def has(self, cls: str) -> bool:
        """Whether the phone is in class ``cls``; an unknown class name is an error."""
        if cls not in CLASSES:
            raise ValueError(f"unknown phone class {cls!r}; classes are {', '.join(CLASSES)}")
        return cls in self.classes

    @property
    def is_pause(self) -> bool:
        """True for :data:`PAUSE`."""
        return self.symbol == PAUSE


def _nfc(text: str) -> str:
    return unicodedata.normalize("NFC", text)


@cache
def _untied() -> dict[str, str]:
    """Spelling without tie bars -> canonical tied symbol, for every tied symbol."""
    return {s.replace(TIE, ""): s for s in _table() if TIE in s}


def canonical(raw: str) -> str:
    """The canonical spelling of ``raw`` (see the module docstring); never raises for a string.

    The result need not be known: :func:`get` or :func:`is_known` says whether it is.
    """
    if not isinstance(raw, str):
        raise ValueError(f"phone symbol must be a string, got {raw!r}")
    text = _nfc(raw.strip())
    if text.lower() in PAUSE_ALIASES:
        return PAUSE
    cleaned = "".join(CHARACTER_SPELLINGS.get(c, c) for c in text if c not in STRIPPED)
    cleaned = _nfc(cleaned)
    if not cleaned:
        return text
    cleaned = _untied().get(cleaned, cleaned)
    cleaned = ALIASES.get(cleaned, cleaned)
    return PAUSE if cleaned.lower() in PAUSE_ALIASES else cleaned


@cache
def _feature_table() -> Any:
    import panphon  # imported on first use: loading its tables takes a moment

    return panphon.FeatureTable()


def _features_of(symbol: str) -> list[dict[str, int]]:
    return [dict(seg.items()) for seg in _feature_table().word_fts(symbol)]


def _segments(symbol: str) -> list[dict[str, int]]:
    """panphon vectors of ``symbol`` with its override applied (one per segment)."""
    override = OVERRIDES.get(symbol)
    source = override.base if override is not None and override.base else symbol
    segments = _features_of(source)
    if override is not None and segments:
        segments[0] = {**segments[0], **override.features}
    return segments


def _build(symbol: str, languages: frozenset[str]) -> PhoneInfo:
    override = OVERRIDES.get(symbol)
    segments = _segments(symbol)
    parts: tuple[str, ...] = ()
    if len(segments) != 1:
        parts = tuple(symbol.split(TIE))
        segments = []
        for part in parts:
            seg = _segments(part)
            if len(seg) != 1:
                raise RuntimeError(f"inventory table: panphon cannot parse {part!r} of {symbol!r}")
            segments.append(seg[0])
    per_part = [derive_classes(f) for f in segments]
    classes = composite_classes(per_part) if parts else per_part[0]
    if "ː" in symbol.split(TIE)[0]:
        classes.add("long")
    if override is not None:
        classes |= override.add
        classes -= override.remove
    if "vowel" in classes and symbol.split(TIE)[0] in CENTRAL_VOWELS:
        classes -= {"front", "back"}
        classes.add("central")
    unknown = classes - set(CLASSES)
    if unknown:
        raise RuntimeError(f"inventory table: {symbol!r} has undeclared classes {unknown}")
    return PhoneInfo(
        symbol=symbol,
        classes=frozenset(classes),
        features=MappingProxyType(segments[0]),
        components=parts,
        languages=languages,
    )


@cache
def _table() -> dict[str, PhoneInfo]:
    langs: dict[str, set[str]] = {}
    for language, syms in LANGUAGES.items():
        for s in syms:
            langs.setdefault(_nfc(s), set()).add(language)
    table = {s: _build(s, frozenset(ls)) for s, ls in langs.items()}
    table[PAUSE] = PhoneInfo(
        PAUSE, frozenset({"pause"}), MappingProxyType({}), (), frozenset(LANGUAGES)
    )
    return table


def get(symbol: str) -> PhoneInfo:
    """The :class:`PhoneInfo` of ``symbol`` (canonicalized first).

    Raises :class:`UnknownPhoneError` (a ``ValueError``) naming the symbol if it is unknown.
    """
    key = canonical(symbol)
    info = _table().get(key)
    if info is None:
        raise UnknownPhoneError(key, symbol)
    return info


def is_known(symbol: str) -> bool:
    """Whether ``symbol`` (canonicalized) is in the inventory."""
    return canonical(symbol) in _table()


def symbols(language: str | None = None) -> tuple[str, ...]:
    """Canonical symbols of ``language`` ("cs", "en"; a region such as "en-us" is accepted) or
    of all languages when ``None``; the pause is included, first, then sorted."""
    table = _table()
    if language is None:
        return (PAUSE, *sorted(s for s in table if s != PAUSE))
    base = language.lower().replace("_", "-").split("-")[0]
    if base not in LANGUAGES:
        raise ValueError(
            f"unknown inventory language {language!r}; known: {', '.join(sorted(LANGUAGES))}"
        )
    return (PAUSE, *sorted(s for s, info in table.items() if base in info.languages))
