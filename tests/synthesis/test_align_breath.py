"""An audible breath before the speech is not its first word (synthesis/align/aligner.py,
``open_ends``): espeak-ng speech, whose phone times are known, with a band-passed noise
breath 28-32 dB under it (its loudest frames 17-21 dB under the speech's; GRID's breaths
are 25 dB under) and a quiet gap before the first word, in background noise. A breath as
loud as the speech's onset (within 15 dB of its loud frames) may still be taken for it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, sosfilt

from synthesis.align import align
from synthesis.align.aligner import open_ends
from synthesis.frontend import get_backend
from synthesis.types import PAUSE

CASES = [("Please call Stella.", "en-us"), ("Máma mele maso.", "cs"), ("Pavel jede domů.", "cs")]


def _with_breath(
    audio: np.ndarray, rate: int, breath_db: float, gap_s: float, seed: int
) -> tuple[np.ndarray, float]:
    """The speech after 0.3 s of silence, a 0.35 s breath and ``gap_s`` of silence, in noise
    45 dB under it; returns the samples and where the speech starts (s)."""
    rng = np.random.default_rng(seed)
    x = audio.astype(np.float64)
    level = np.sqrt(np.mean(x[np.abs(x) > 0.05 * np.abs(x).max()] ** 2))
    n = int(0.35 * rate)
    band = butter(4, [500, 4000], btype="band", fs=rate, output="sos")
    breath = sosfilt(band, rng.normal(size=n))
    breath *= np.hanning(n)
    breath *= level * 10 ** (breath_db / 20) / np.sqrt(np.mean(breath**2))
    lead = np.concatenate([np.zeros(int(0.3 * rate)), breath, np.zeros(int(gap_s * rate))])
    y = np.concatenate([lead, x, np.zeros(int(0.6 * rate))])
    y += rng.normal(size=y.shape) * level * 10 ** (-45 / 20)
    return y.astype(np.float32), lead.shape[0] / rate


@pytest.mark.parametrize(("text", "lang"), CASES)
def test_the_first_word_starts_after_the_breath(text: str, lang: str) -> None:
    utt = get_backend("espeak").utterance(text, lang)
    assert utt.audio is not None
    first = next(p for p in utt.phones if p.symbol != PAUSE)
    for k, (breath_db, gap_s) in enumerate(((-28.0, 0.15), (-32.0, 0.1), (-30.0, 0.2))):
        audio, offset = _with_breath(utt.audio, utt.sample_rate, breath_db, gap_s, seed=k)
        result = align(audio, utt.sample_rate, text, lang)
        error = result.words[0].start - (first.start + offset)
        # The breath ends gap_s + a little before the speech: starting in it is >= 0.1 s early.
        assert abs(error) < 0.1, (text, breath_db, gap_s, error)
        assert result.matches  # the right text still passes the wrong-transcript rule


def test_open_ends_skip_only_what_is_quiet() -> None:
    hop = 0.005
    e = np.full(400, -70.0)  # 2 s of noise floor
    e[60:100] = -45.0  # a breath, 25 dB under the speech
    e[150:330] = -20.0  # speech
    span = (50, 350)
    cols = len(range(*span, 2))
    begin, end = open_ends(e, span, cols)
    # may skip up to the speech (50 columns of quiet), not into it
    assert begin == (150 - 50) // 2
    assert end == max(int(0.15 * cols), (350 - 1 - 329) // 2)
    e[60:100] = -25.0  # as loud as speech: not skippable beyond the narrow share
    assert open_ends(e, span, cols)[0] == int(0.15 * cols)
    assert hop * 2 * begin == pytest.approx(0.5)
