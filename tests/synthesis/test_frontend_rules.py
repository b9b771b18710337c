"""The pure-Python Czech rule front end."""

from __future__ import annotations

import pytest

from synthesis.frontend import FrontendError, get_backend
from synthesis.frontend.czech_rules import number_to_words
from synthesis.types import PAUSE


def _inner(text: str) -> list[str]:
    return [s for s in get_backend("czech-rules").utterance(text).symbols if s != PAUSE]


@pytest.mark.parametrize(
    ("word", "phones"),
    [
        ("řeřicha", ["r̝", "e", "r̝", "i", "x", "a"]),
        ("dobrý den", ["d", "o", "b", "r", "iː", "d", "e", "n"]),
        ("led", ["l", "e", "t"]),  # final devoicing
        ("shoda", ["z", "ɦ", "o", "d", "a"]),  # regressive voicing: s before ɦ
        ("kvůli", ["k", "v", "uː", "l", "i"]),  # v does not voice the k before it
        ("v kuchyni", ["f", "k", "u", "x", "i", "ɲ", "i"]),
        ("banka", ["b", "a", "ŋ", "k", "a"]),
        ("dělat", ["ɟ", "e", "l", "a", "t"]),
        ("město", ["m", "ɲ", "e", "s", "t", "o"]),
        ("vlk", ["v", "l̩", "k"]),
        ("bobr", ["b", "o", "b", "r̩"]),
        ("dům", ["d", "uː", "m"]),
        ("auto", ["a͡ʊ", "t", "o"]),
        ("čaj", ["t͡ʃ", "a", "j"]),
        ("ťuk", ["c", "u", "k"]),
    ],
)
def test_spelling_rules(word: str, phones: list[str]) -> None:
    assert _inner(word) == phones


@pytest.mark.parametrize(
    ("n", "words"),
    [
        (0, "nula"),
        (7, "sedm"),
        (13, "třináct"),
        (21, "dvacet jedna"),
        (100, "sto"),
        (245, "dvě stě čtyřicet pět"),
        (1000, "tisíc"),
        (2000, "dva tisíce"),
        (5_000_000, "pět milionů"),
        (2_000_000_000, "dvě miliardy"),
    ],
)
def test_numbers(n: int, words: str) -> None:
    assert number_to_words(n) == words


def test_timeline_is_contiguous_deterministic_and_has_pauses() -> None:
    backend = get_backend("czech-rules")
    a = backend.utterance("Dobrý den, jak se máte?")
    b = backend.utterance("Dobrý den, jak se máte?")
    assert [(p.symbol, p.start, p.end) for p in a.phones] == [
        (p.symbol, p.start, p.end) for p in b.phones
    ]
    assert a.phones[0].start == 0.0 and a.audio is None
    for x, y in zip(a.phones, a.phones[1:], strict=False):
        assert x.end == pytest.approx(y.start)
    assert a.symbols.count(PAUSE) == 3  # leading, comma, final
    # Long vowels last longer than short ones in the same phrase.
    durations = {p.symbol: p.duration for p in a.phones}
    assert durations["aː"] > durations["e"]


def test_agrees_with_espeak_on_plain_words() -> None:
    espeak = get_backend("espeak")
    for text in ("Řeřicha", "Dobrý den", "mama pupa"):
        ours = _inner(text)
        theirs = [s for s in espeak.utterance(text).symbols if s != PAUSE]
        assert ours == theirs, text


def test_unpronounceable_letters_are_named() -> None:
    with pytest.raises(FrontendError, match="'ж'"):
        get_backend("czech-rules").utterance("жук")
    with pytest.raises(FrontendError, match="unknown language 'en'"):
        get_backend("czech-rules").utterance("hello", language="en")
