"""Audio-informed articulation (synthesis/models/acoustic.py) on the Haskins recordings, the
shared ones with audio and measured articulation, leave one recording out."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from synthesis.corpora import load_corpus
from synthesis.models import CohenMassaro
from synthesis.models.acoustic import AcousticArticulator, acoustic_cues, leave_one_recording_out

SHARED = Path(__file__).resolve().parents[3] / "shared"
needs_shared = pytest.mark.skipif(
    not (SHARED / "corpus-samples").is_dir() or not (SHARED / "corpus-extra").is_dir(),
    reason=f"shared corpora not in {SHARED}",
)


@pytest.fixture(scope="module")
def corpus():  # type: ignore[no-untyped-def]
    return load_corpus([SHARED / "corpus-samples", SHARED / "corpus-extra"])


def test_cues_follow_loudness() -> None:
    rate = 16_000
    t = np.arange(rate) / rate
    audio = np.where(t < 0.5, 0.001, 0.5) * np.sin(2 * np.pi * 200 * t)
    cues = acoustic_cues(audio, rate, np.array([0.25, 0.75]))
    assert cues.shape == (2, 6)
    assert cues[0, 0] < 0.1 and cues[1, 0] > 0.9  # level: quiet half low, loud half high


@needs_shared
def test_without_audio_it_is_the_text_model(corpus) -> None:  # type: ignore[no-untyped-def]
    base = CohenMassaro.table()
    model = AcousticArticulator(base).fit(list(corpus))
    rec = next(r for r in corpus if r.utterance.audio is not None)
    silent = dataclasses.replace(rec.utterance, audio=None, energy=None)
    times = np.linspace(0.0, silent.duration, 50)
    np.testing.assert_array_equal(model.values_at(silent, times), base.values_at(silent, times))
    with_audio = model.values_at(rec.utterance, times)
    assert not np.allclose(with_audio[:, 0], base.values_at(rec.utterance, times)[:, 0])
    np.testing.assert_array_equal(with_audio[:, 1:3], base.values_at(rec.utterance, times)[:, 1:3])


@needs_shared
def test_audio_informed_jaw_beats_text_only_held_out(corpus) -> None:  # type: ignore[no-untyped-def]
    # With the speaker-general text model (it keeps only what the speakers share) the
    # correction helps the jaw of a held-out Haskins recording, not its lip opening: the card
    # says so, and --speech plays the text model on the aligned phones by default.
    result = leave_one_recording_out(corpus)
    text, audio = result["text"], result["audio"]
    print(
        f"\nlip_opening r text {text.r[0]:.3f} audio {audio.r[0]:.3f}; "
        f"jaw {text.r[3]:.3f} {audio.r[3]:.3f}"
    )
    assert len(result["held_out"]) == 2
    assert audio.r[3] > text.r[3] + 0.05  # jaw
    assert audio.rmse[3] < text.rmse[3]
    np.testing.assert_array_equal(audio.r[1:3], text.r[1:3])  # the others are the text's
