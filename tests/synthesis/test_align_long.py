"""A recording longer than one alignment piece (60 s) is aligned in chunks
(synthesis/align/chunks.py), on real espeak-ng Czech with known phone times."""

from __future__ import annotations

import numpy as np

from synthesis.align import align
from synthesis.align.aligner import PIECE_S
from synthesis.align.chunks import MAX_WORDS, text_pieces
from synthesis.align.evaluate import summary
from synthesis.frontend import get_backend
from synthesis.types import PAUSE

SENTENCES = (
    "Dobrý den, jak se máte?",
    "Král, který byl v Praze, řekl, že Pavel měl vůl a palmu.",
    "Mluvící hlava převádí psaný text na řeč a současně na pohyby rtů.",
    "Přečtěte si prosím tuto větu nahlas, pomalu a zřetelně.",
)


def test_text_pieces_are_sentences_and_long_ones_are_cut() -> None:
    assert text_pieces("Ahoj. Jak se máš? Dobře!") == ["Ahoj.", "Jak se máš?", "Dobře!"]
    long = " ".join(["slovo"] * (MAX_WORDS + 5)) + "."
    pieces = text_pieces(long)
    assert [len(p.split()) for p in pieces] == [MAX_WORDS, 5]


def test_a_recording_over_a_minute_is_aligned_in_chunks() -> None:
    espeak = get_backend("espeak")
    audio, known, t0 = [], [], 0.0
    texts = list(SENTENCES) * 4
    for i, text in enumerate(texts):
        utt = espeak.utterance(text)
        assert utt.audio is not None
        # Pauses of 0.4, 0.8 and 1.2 s between the sentences, as a reader takes them.
        gap = np.zeros(int(0.4 * utt.sample_rate) * (1 + i % 3), np.float32)
        known += [(p.symbol, p.start + t0) for p in utt.phones if p.symbol != PAUSE]
        audio += [utt.audio, gap]
        t0 += (utt.audio.shape[0] + gap.shape[0]) / utt.sample_rate
    x = np.concatenate(audio)
    assert x.shape[0] / 22050 > PIECE_S
    result = align(x, 22050, " ".join(texts), "cs")
    got = [(p.symbol, p.start) for p in result.phones if p.symbol != PAUSE]
    assert [s for s, _ in got] == [s for s, _ in known]
    errors = np.array([g for _, g in got]) - np.array([k for _, k in known])
    s = summary(errors, within=0.020)
    print(f"\n{x.shape[0] / 22050:.0f} s of espeak-ng Czech in chunks: {s}")
    assert s["median_ms"] <= 20.0
    assert np.max(np.abs(errors)) < 0.25  # no chunk went astray
    # Phones cover the recording without a gap; words in text order.
    assert result.phones[0].start == 0.0
    assert result.phones[-1].end == result.duration
    assert all(a.end == b.start for a, b in zip(result.phones, result.phones[1:], strict=False))
    assert len(result.words) == sum(len(t.replace(",", "").split()) for t in texts)
