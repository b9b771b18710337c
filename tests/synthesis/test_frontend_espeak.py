"""The espeak-ng front end, run for real on the library and data from the espeakng-loader wheel."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from synthesis.frontend import FrontendError, get_backend
from synthesis.frontend.espeak import EspeakBackend
from synthesis.types import PAUSE, Utterance


@pytest.fixture(scope="module")
def espeak() -> EspeakBackend:
    backend = get_backend("espeak")
    assert isinstance(backend, EspeakBackend)
    return backend


def _check_timeline(utt: Utterance) -> None:
    assert utt.audio is not None
    n = utt.audio.shape[0]
    assert utt.phones[0].start == 0.0
    # The last boundary is the sample count, exactly.
    assert round(utt.phones[-1].end * utt.sample_rate) == n
    for a, b in zip(utt.phones, utt.phones[1:], strict=False):
        assert a.end == pytest.approx(b.start, abs=1e-12)


def test_boundaries_are_the_event_samples(espeak: EspeakBackend) -> None:
    raw = espeak.synthesize("Dobrý den, jak se máte?")
    utt = espeak.to_utterance(raw, "Dobrý den, jak se máte?", "cs")
    _check_timeline(utt)
    assert utt.audio is not None and utt.audio.shape[0] == raw.audio.shape[0]
    boundaries = {round(p.start * utt.sample_rate) for p in utt.phones}
    named = {s for s, name in raw.events if name}
    # Every named phoneme event starts a phone at its own sample index.
    assert named <= boundaries
    assert utt.sample_rate == raw.sample_rate == 22050
    assert utt.audio is not None and utt.audio.dtype == np.float32
    assert np.abs(utt.audio).max() <= 1.0


def test_reresicha_has_r_caron_and_x(espeak: EspeakBackend) -> None:
    utt = espeak.utterance("Řeřicha")
    assert "r̝" in utt.symbols and "x" in utt.symbols
    assert "r" not in utt.symbols  # ř must not collapse into r


def test_dobry_den_is_pause_free_with_long_i(espeak: EspeakBackend) -> None:
    utt = espeak.utterance("Dobrý den")
    inner = [p.symbol for p in utt.phones if p.symbol != PAUSE]
    assert inner == ["d", "o", "b", "r", "iː", "d", "e", "n"]
    # Pauses only at the edges: none between the two words.
    assert utt.symbols[0] == PAUSE and utt.symbols[-1] == PAUSE
    assert PAUSE not in utt.symbols[1:-1]


def test_comma_pause_comes_from_the_events(espeak: EspeakBackend) -> None:
    utt = espeak.utterance("Dobrý den, jak se máte?")
    inner = utt.symbols[1:-1]
    assert inner.count(PAUSE) == 1
    pause = utt.phones[1 + inner.index(PAUSE)]
    assert pause.duration > 0.05


def test_energy_is_rms_inside_each_phone(espeak: EspeakBackend) -> None:
    utt = espeak.utterance("mama")
    assert utt.energy is not None and utt.audio is not None
    for phone, energy in zip(utt.phones, utt.energy, strict=True):
        seg = utt.audio[round(phone.start * utt.sample_rate) : round(phone.end * utt.sample_rate)]
        assert energy == pytest.approx(
            float(np.sqrt(np.mean(seg.astype(np.float64) ** 2))), rel=1e-6
        )
    vowels = [e for p, e in zip(utt.phones, utt.energy, strict=True) if p.symbol == "a"]
    assert min(vowels) > utt.energy[0]  # the vowels are louder than the leading silence


def test_other_voices_work(espeak: EspeakBackend) -> None:
    assert "en" in espeak.supported_languages() and "cs" in espeak.supported_languages()
    utt = espeak.utterance("Hello world", language="en")
    _check_timeline(utt)
    assert "l" in utt.symbols and "w" in utt.symbols


def test_digits_are_expanded(espeak: EspeakBackend) -> None:
    utt = espeak.utterance("5")
    assert [s for s in utt.symbols if s != PAUSE] == ["p", "j", "e", "t"]


def test_emoji_are_skipped_with_a_warning(
    espeak: EspeakBackend, caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.WARNING):
        utt = espeak.utterance("ahoj 🙂")
    assert "U+1F642" in caplog.text
    assert [s for s in utt.symbols if s != PAUSE] == ["a", "ɦ", "o", "j"]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "empty"),
        ("   \n\t", "empty"),
        ("🙂🙂", "nothing speakable"),
        ("?!…", "nothing speakable"),
    ],
)
def test_unspeakable_text_is_a_clear_error(espeak: EspeakBackend, text: str, match: str) -> None:
    with pytest.raises(FrontendError, match=match):
        espeak.utterance(text)


def test_unknown_language_is_named(espeak: EspeakBackend) -> None:
    with pytest.raises(FrontendError, match="unknown language 'xx-nope'"):
        espeak.utterance("ahoj", language="xx-nope")


def test_text_over_the_limit_is_refused(espeak: EspeakBackend) -> None:
    with pytest.raises(FrontendError, match="limit"):
        espeak.utterance("a" * 100_001)


@pytest.mark.slow
def test_twenty_thousand_characters(espeak: EspeakBackend) -> None:
    text = ("Dobrý den, jak se máte? Řeřicha roste na zahradě u domu. " * 400)[:20_000]
    utt = espeak.utterance(text)
    _check_timeline(utt)
    assert utt.duration > 600  # about 20 minutes of speech
    assert utt.symbols.count("r̝") >= 600
