"""Alignment speed and accuracy (``talkinghead align``).

Measures, on this machine:

- speed: seconds to align each recording, as a real-time factor (time / audio length), on the
  Haskins recordings (44.1 kHz, cross-speaker) and on Czech espeak-ng speech time-stretched by
  0.8 and 1.25 (librosa); the baseline in the same run is DTW alone (``rounds=0``, no Viterbi
  refinement), so ``viterbi_cost_ratio`` is what the HMM pass adds;
- a 64 s recording (espeak-ng Czech sentences with pauses), aligned in chunks: its real-time
  factor and phone-boundary error (``long_*``);
- accuracy on the same inputs: Haskins word and phone boundaries against the corpus's own
  WORDS and PHONES, with the letter-count baseline (words spread over the speech span by
  their letter counts) in the same run, and the Czech phone boundaries against espeak-ng's
  own times.

Prints the figures as one JSON line (the last line). Needs ``../shared/corpus-samples`` and
``../shared/corpus-extra`` for the Haskins part (skipped, and said so, without them).
Run: ``.venv/bin/python benchmarks/bench_align.py``
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from envelope import emit

from synthesis.align import align
from synthesis.align.evaluate import (
    haskins_reference,
    letter_count_words,
    phone_boundary_errors,
    summary,
    word_boundary_errors,
)
from synthesis.align.features import HOP_S, features, speech_span
from synthesis.frontend import get_backend
from synthesis.frontend.base import Backend
from synthesis.types import PAUSE

SHARED = Path(__file__).resolve().parents[2] / "shared"
HASKINS = (
    SHARED / "corpus-samples" / "F01_B01_S01_R01_N.mat",
    SHARED / "corpus-extra" / "F01_B01_S01_R01_F.mat",
)
CZECH = (
    "Dobrý den, jak se máte?",
    "Král, který byl v Praze, řekl, že Pavel měl vůl a palmu.",
    "Mluvící hlava převádí psaný text na řeč a současně na pohyby rtů.",
    "Přečtěte si prosím tuto větu nahlas, pomalu a zřetelně.",
)


def _timed(fn):  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def _haskins(
    results: dict[str, object], spent: dict[str, float], audio_s: dict[str, float]
) -> None:
    """Haskins word and phone boundaries against the corpus's own labels (and the letter-count
    baseline); the time spent and the audio aligned go into ``spent`` and ``audio_s``."""
    if not all(p.is_file() for p in HASKINS):
        results["haskins"] = f"skipped: samples not in {SHARED}"
        return
    words, base, phones = [], [], []
    for path in HASKINS:
        ref = haskins_reference(path)
        seconds = ref.audio.shape[0] / ref.sample_rate
        for key, rounds in (("full", 3), ("dtw", 0)):
            result, dt = _timed(
                lambda r=ref, k=rounds: align(r.audio, r.sample_rate, r.text, "en-us", rounds=k)
            )
            spent[key] += dt
            audio_s[key] += seconds
            if key == "full":
                words.append(
                    word_boundary_errors(
                        [(w.text, w.start, w.end) for w in result.words], ref.words
                    )
                )
                phones.append(phone_boundary_errors(result.phones, ref.phones))
        span = speech_span(features(ref.audio, ref.sample_rate).energy_db)
        assert span is not None
        guess = letter_count_words(ref.text, span[0] * HOP_S, span[1] * HOP_S)
        base.append(word_boundary_errors(guess, ref.words))
    results["haskins_words"] = summary(np.concatenate(words))
    results["haskins_words_letter_count_baseline"] = summary(np.concatenate(base))
    results["haskins_phones"] = summary(np.concatenate(phones), within=0.020)


def _czech_stretched(
    espeak: Backend, spent: dict[str, float], audio_s: dict[str, float]
) -> dict[str, float]:
    """espeak-ng Czech time-stretched by 0.8 and 1.25: its own phone boundaries recovered."""
    import librosa

    cz = []
    for text in CZECH:
        utt = espeak.utterance(text)
        assert utt.audio is not None
        for rate in (0.8, 1.25):
            audio = librosa.effects.time_stretch(utt.audio, rate=rate)
            seconds = audio.shape[0] / utt.sample_rate
            for key, rounds in (("full", 3), ("dtw", 0)):
                result, dt = _timed(
                    lambda a=audio, t=text, k=rounds, sr=utt.sample_rate: align(
                        a, sr, t, "cs", rounds=k
                    )
                )
                spent[key] += dt
                audio_s[key] += seconds
                if key == "full":
                    known = [p.start / rate for p in utt.phones if p.symbol != PAUSE]
                    got = [p.start for p in result.phones if p.symbol != PAUSE]
                    if len(got) == len(known):
                        cz.append(np.array(got) - np.array(known))
    return summary(np.concatenate(cz), within=0.020)


def _long_recording(espeak: Backend, sample_rate: int, results: dict[str, object]) -> None:
    """A recording over one piece (60 s), aligned in chunks: 16 sentences with pauses."""
    long_audio, long_known, t0 = [], [], 0.0
    for i, text in enumerate(CZECH * 4):
        utt = espeak.utterance(text)
        assert utt.audio is not None
        gap = np.zeros(int(0.4 * utt.sample_rate) * (1 + i % 3), np.float32)
        long_known += [p.start + t0 for p in utt.phones if p.symbol != PAUSE]
        long_audio += [utt.audio, gap]
        t0 += (utt.audio.shape[0] + gap.shape[0]) / utt.sample_rate
    x = np.concatenate(long_audio)
    result, dt = _timed(lambda: align(x, sample_rate, " ".join(CZECH * 4), "cs"))
    got = [p.start for p in result.phones if p.symbol != PAUSE]
    results["long_recording_s"] = round(x.shape[0] / sample_rate, 1)
    results["long_align_rtf"] = round(dt / (x.shape[0] / sample_rate), 4)
    if len(got) == len(long_known):
        results["long_phones"] = summary(np.array(got) - np.array(long_known), within=0.020)


def main() -> None:
    results: dict[str, object] = {}
    espeak = get_backend("espeak")
    warm = espeak.utterance("Dobrý den.")
    assert warm.audio is not None
    align(warm.audio, warm.sample_rate, "Dobrý den.", "cs")  # first call loads espeak-ng

    audio_s = {"full": 0.0, "dtw": 0.0}
    spent = {"full": 0.0, "dtw": 0.0}
    _haskins(results, spent, audio_s)
    results["czech_stretched_phones"] = _czech_stretched(espeak, spent, audio_s)
    _long_recording(espeak, warm.sample_rate, results)
    results["audio_s"] = round(audio_s["full"], 2)
    results["align_time_s"] = round(spent["full"], 3)
    results["align_rtf"] = round(spent["full"] / audio_s["full"], 4)
    results["dtw_only_rtf"] = round(spent["dtw"] / audio_s["dtw"], 4)
    results["viterbi_cost_ratio"] = round(spent["full"] / spent["dtw"], 3)
    results["faster_than_real_time"] = spent["full"] < audio_s["full"]
    emit("align", results)


if __name__ == "__main__":
    main()
