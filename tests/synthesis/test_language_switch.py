"""espeak-ng's language switches inside a sentence: the ``(en)`` ... ``(cs)`` markers are
pauses, the foreign word keeps the phones it is spoken with, and a foreign phone the
inventory lacks is shown as its nearest inventory phone. Real espeak-ng and panphon."""

from __future__ import annotations

import numpy as np
import pytest

from synthesis import inventory
from synthesis.frontend.espeak import LANGUAGE_SWITCH, EspeakBackend, resolve_switches
from synthesis.inventory.nearest import nearest
from synthesis.pipeline import text_to_utterance
from synthesis.types import PAUSE


def test_a_foreign_word_in_czech_is_spoken_with_its_english_phones() -> None:
    # espeak-ng's Czech dictionary reads C++ in English: "(en) p l ʌ s p l ʌ s (cs)".
    utterance = text_to_utterance("Programuji v C++.", "cs")
    symbols = [p.symbol for p in utterance.phones]
    assert not any(LANGUAGE_SWITCH.fullmatch(s) for s in symbols)
    assert all(inventory.is_known(s) for s in symbols)
    assert symbols.count("ʌ") == 2  # "plus plus", as spoken
    assert symbols[:4] == [PAUSE, "p", "r", "o"]
    # The phones still tile the audio: contiguous from 0 to its last sample.
    starts = np.array([p.start for p in utterance.phones])
    ends = np.array([p.end for p in utterance.phones])
    assert starts[0] == 0.0 and np.allclose(starts[1:], ends[:-1])
    assert utterance.audio is not None
    assert ends[-1] == pytest.approx(utterance.audio.shape[0] / utterance.sample_rate)


def test_the_marker_sits_on_silence_so_it_becomes_a_pause() -> None:
    raw = EspeakBackend().synthesize("Programuji v C++.", "cs")
    names = [name for _, name in raw.events]
    assert "(en)" not in names and "(cs)" not in names
    # The span espeak-ng gave the marker: silent audio, between "eː" and "p".
    samples = [s for s, _ in raw.events]
    i = names.index("p", names.index("ˈeː"))
    quiet = raw.audio[samples[i - 1] : samples[i]].astype(np.float64)
    assert names[i - 1] == "" and np.sqrt(np.mean(quiet**2)) < 50  # of 32768


def test_the_transcription_drops_the_markers_too() -> None:
    words = EspeakBackend().text_to_phonemes("Programuji v C++.", "cs")
    assert words[-1] == ["p", "l", "ˈʌ", "s", "p", "l", "ˈʌ", "s"]


def test_resolve_switches_maps_only_foreign_phones_the_inventory_lacks() -> None:
    names = ["a", "(fr)", "ɑ̃", "ʁ", "a", "(cs)", "ɑ̃", "(en)", "ʌ", "(cs)"]
    out = resolve_switches(names, "cs")
    assert out[0] == "a" and out[1] == "" and out[5] == "" and out[7] == ""
    assert out[2] == nearest("ɑ̃") and inventory.is_known(out[2])
    assert out[3] == nearest("ʁ") and out[4] == "a"
    assert out[6] == "ɑ̃"  # the main language's own phone is not the switch's to change
    assert out[8] == "ʌ"  # known: kept as spoken


@pytest.mark.parametrize("symbol", ["a", "t͡s", "r̝", "ʌ", "ŋ"])
def test_nearest_of_a_known_phone_is_itself(symbol: str) -> None:
    assert nearest(symbol) == inventory.canonical(symbol)


@pytest.mark.parametrize("symbol", ["y", "ʏ", "ø", "øː", "œ", "ɵ"])
def test_a_rounded_vowel_stays_rounded(symbol: str) -> None:
    # The lips are what the head shows: a front rounded vowel maps to a rounded vowel.
    mapped = inventory.get(nearest(symbol))
    assert "vowel" in mapped.classes and mapped.features["round"] == 1
    if "ː" in symbol:
        assert "long" in mapped.classes


@pytest.mark.parametrize(("symbol", "expected"), [("tɕ", "t͡ʃ"), ("ɕ", "ʃ"), ("ɑ̃", "ɑ")])
def test_nearest_of_polish_and_french_phones(symbol: str, expected: str) -> None:
    assert nearest(symbol) == expected
