"""The one WAV writer (synthesis.frontend.wav.write_wav): what each sample becomes."""

from __future__ import annotations

import wave
from pathlib import Path

import numpy as np
import pytest

from synthesis.frontend.wav import read_wav_file, write_wav


def _pcm(path: Path) -> np.ndarray:
    with wave.open(str(path), "rb") as w:
        assert (w.getnchannels(), w.getsampwidth()) == (1, 2)
        return np.frombuffer(w.readframes(w.getnframes()), dtype="<i2")


def test_samples_are_rounded_to_the_nearest_step_and_clipped(tmp_path: Path) -> None:
    step = 1 / 32767
    x = np.array([0.0, 1.0, -1.0, 1.5, -1.5, 0.4 * step, 0.6 * step, -0.6 * step, 2.5 * step])
    path = write_wav(tmp_path / "a.wav", x, 8000)
    # By hand: x * 32767 rounded (ties to even: 2.5 -> 2), outside [-1, 1] clipped first.
    np.testing.assert_array_equal(_pcm(path), [0, 32767, -32767, 32767, -32767, 0, 1, -1, 2])


def test_what_is_written_reads_back_within_half_a_step(tmp_path: Path) -> None:
    x = 0.9 * np.sin(np.linspace(0, 40, 5000))
    path = write_wav(tmp_path / "s.wav", x, 16000)
    back, rate = read_wav_file(path)
    assert rate == 16000 and back.shape == x.shape
    # read_wav_file divides by 32768, write_wav multiplies by 32767: undo both.
    np.testing.assert_allclose(back * 32768 / 32767, x, atol=0.5 / 32767 + 1e-7)


@pytest.mark.parametrize(
    ("audio", "rate", "message"),
    [
        (np.array([0.0, np.nan]), 8000, "finite samples"),
        (np.zeros((2, 3)), 8000, "shape"),
        (np.zeros(3), 0, "sample_rate"),
        (np.zeros(3), 8000.0, "sample_rate"),
    ],
)
def test_bad_input_is_refused(tmp_path: Path, audio: np.ndarray, rate: int, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        write_wav(tmp_path / "x.wav", audio, rate)
