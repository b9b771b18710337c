"""No phone is lost (issue #14 item 12): zero-length espeak-ng phoneme events get their share of
time, the phone sequence equals espeak-ng's own transcription, and every utterance starts with
a pause. Runs the real espeak-ng."""

from __future__ import annotations

import difflib
import itertools
import math
from collections import Counter

import numpy as np
import pytest

from synthesis import inventory
from synthesis.frontend import get_backend
from synthesis.frontend.czech_rules import typical_duration
from synthesis.frontend.espeak import MIN_LEADING_PAUSE_S, EspeakBackend, events_to_phones
from synthesis.types import PAUSE
from tests.synthesis.czech_words import WORDS

CODA_L = ("byl", "měl", "řekl", "král", "Pavel", "vůl", "palma", "král, který")

# Differences between the synthesis's phone events and espeak_TextToPhonemes that are allowed
# after canonicalization (inventory.canonical: stress off, tie bars on). None were found over
# WORDS, so the set is empty: a new class makes the test fail and names itself.
CANONICAL_DIFFERENCES: frozenset[tuple[str, str, str]] = frozenset()


@pytest.fixture(scope="module")
def espeak() -> EspeakBackend:
    backend = get_backend("espeak")
    assert isinstance(backend, EspeakBackend)
    return backend


def _speech(espeak: EspeakBackend, text: str) -> list[str]:
    return [p.symbol for p in espeak.utterance(text).phones if p.symbol != PAUSE]


def _transcribed(espeak: EspeakBackend, text: str) -> list[str]:
    return [inventory.canonical(n) for word in espeak.text_to_phonemes(text) for n in word]


def _mismatch_classes(a: list[str], b: list[str]) -> list[tuple[str, str, str]]:
    ops = difflib.SequenceMatcher(a=a, b=b, autojunk=False).get_opcodes()
    return [(op, " ".join(a[i:j]), " ".join(b[k:m])) for op, i, j, k, m in ops if op != "equal"]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("vůl", ["v", "uː", "l"]),
        ("palma", ["p", "a", "l", "m", "a"]),
        ("Pavel", ["p", "a", "v", "e", "l"]),
        ("byl", ["b", "i", "l"]),
        ("král, který", ["k", "r", "aː", "l", PAUSE, "k", "t", "e", "r", "iː"]),
    ],
)
def test_the_issue_examples_keep_their_l(espeak: EspeakBackend, text: str, expected: list[str]):
    symbols = list(espeak.utterance(text).symbols)
    assert symbols[0] == PAUSE and symbols[-1] == PAUSE
    assert symbols[1:-1] == expected


def test_the_raw_events_really_have_zero_length_phones(espeak: EspeakBackend) -> None:
    # The fix matters only if espeak-ng still emits them: 'l' shares its sample with the next
    # event in every coda-l word.
    for word in ("vůl", "palma", "byl"):
        events = espeak.synthesize(word).events
        starts = {s for s, name in events if name == "l"}
        assert any(s == t for s in starts for t, name in events if name != "l"), word


def test_every_common_word_matches_espeaks_own_transcription(espeak: EspeakBackend) -> None:
    words = tuple(dict.fromkeys(WORDS))
    assert len(words) >= 300 and all(w in words for w in CODA_L if " " not in w)
    found: Counter[tuple[str, str, str]] = Counter()
    example: dict[tuple[str, str, str], str] = {}
    for word in (*words, *CODA_L):
        for cls in _mismatch_classes(_transcribed(espeak, word), _speech(espeak, word)):
            found[cls] += 1
            example.setdefault(cls, word)
    unexpected = {c: n for c, n in found.items() if c not in CANONICAL_DIFFERENCES}
    assert not unexpected, "mismatch classes (op, TextToPhonemes, synthesis): " + "; ".join(
        f"{c} x{n} e.g. {example[c]!r}" for c, n in unexpected.items()
    )


def test_a_sentence_matches_too(espeak: EspeakBackend) -> None:
    text = "Král, který byl v Praze, řekl, že Pavel měl vůl a palmu."
    assert _speech(espeak, text) == _transcribed(espeak, text)


def test_a_zero_length_phone_takes_its_share_of_the_vowel_before() -> None:
    # 'a' 0..100, then 'l' with no samples, then a pause 100..130 (hand-made events).
    phones = events_to_phones(((0, "a"), (100, "l"), (100, "")), 130, 1000)
    assert [p.symbol for p in phones] == ["a", "l", PAUSE]
    share = typical_duration("a") / (typical_duration("a") + typical_duration("l"))
    assert phones[0].end == pytest.approx(round(100 * share) / 1000)
    assert phones[1].start == phones[0].end and phones[1].end == pytest.approx(0.1)
    assert phones[2].start == pytest.approx(0.1) and phones[2].end == pytest.approx(0.13)


def test_a_zero_length_phone_after_a_pause_takes_from_the_next_phone() -> None:
    phones = events_to_phones(((0, ""), (50, "l"), (50, "a"), (150, "")), 160, 1000)
    assert [p.symbol for p in phones] == [PAUSE, "l", "a", PAUSE]
    share = typical_duration("l") / (typical_duration("a") + typical_duration("l"))
    assert phones[1].duration == pytest.approx(round(100 * share) / 1000)
    assert phones[2].end == pytest.approx(0.15)
    for a, b in itertools.pairwise(phones):
        assert a.end == b.start


def test_two_zero_length_phones_split_one_donor_by_typical_durations() -> None:
    phones = events_to_phones(((0, "aː"), (300, "l"), (300, "m"), (300, "")), 310, 1000)
    assert [p.symbol for p in phones] == ["aː", "l", "m", PAUSE]
    w = np.array([typical_duration(s) for s in ("aː", "l", "m")])
    cuts = np.round(np.cumsum(w) / w.sum() * 300) / 1000
    assert [p.end for p in phones[:3]] == pytest.approx(list(cuts))


@pytest.mark.parametrize("word", ["les", "mír", "dům", "pán", "vůl", "ahoj"])
def test_every_word_starts_with_a_leading_pause(espeak: EspeakBackend, word: str) -> None:
    utt = espeak.utterance(word)
    assert utt.phones[0].symbol == PAUSE
    assert utt.phones[0].duration >= MIN_LEADING_PAUSE_S - 1e-9
    assert utt.audio is not None
    lead = utt.audio[: round(utt.phones[0].end * utt.sample_rate)]
    assert np.abs(lead).max() < 0.05  # it is silence


def test_padding_shifts_events_and_audio_together(espeak: EspeakBackend) -> None:
    raw = espeak.synthesize("les")  # espeak-ng itself starts 'l' at sample 0
    first = raw.events[0][0]
    assert first == math.ceil(MIN_LEADING_PAUSE_S * raw.sample_rate)
    assert not raw.audio[:first].any()
    utt = espeak.to_utterance(raw, "les", "cs")
    assert round(utt.duration * utt.sample_rate) == raw.audio.shape[0]


def test_text_to_phonemes_gives_words(espeak: EspeakBackend) -> None:
    words = espeak.text_to_phonemes("Dobrý den, jak se máte?")
    assert len(words) == 5
    assert [inventory.canonical(n) for n in words[1]] == ["d", "e", "n"]


def test_word_events_point_into_the_text(espeak: EspeakBackend) -> None:
    text = "Dobrý den, jak se máte?"
    raw = espeak.synthesize(text)
    spoken = [text[pos : pos + n] for _, pos, n in raw.words]
    assert spoken == ["Dobrý", "den", "jak", "se", "máte"]
    # Each word's first phoneme event follows its word event.
    names = [raw.events[i][1] for i, _, _ in raw.words]
    assert [inventory.canonical(n) for n in names] == ["d", "d", "j", "s", "m"]
