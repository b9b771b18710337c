"""Audio sinks. The real choice on this machine (no PortAudio, no device) falls back to WAV
and says why. The sound-card sink is exercised with a thin fake of the ``sounddevice``
module (``FakeSoundDevice``: an output stream that pulls callback blocks), since no audio
device exists here."""

from __future__ import annotations

import wave
from pathlib import Path
from typing import Any

import numpy as np

from controller.timeline import Timeline
from synthesis.types import Phone, Trajectory, Utterance
from talkinghead.audio import SounddeviceSink, WavSink, choose_sink


def timeline(n: int = 2500, sr: int = 1000) -> Timeline:
    tl = Timeline(sample_rate=sr)
    audio = np.linspace(-0.5, 0.5, n).astype(np.float32)
    utt = Utterance("x", "cs", (Phone("a", 0.0, n / sr),), audio=audio, sample_rate=sr)
    tl.append(Trajectory(np.array([0.0, n / sr]), np.zeros((2, 4))), utt)
    tl.close()
    return tl


def test_choice_here_is_wav_with_a_reason(tmp_path: Path) -> None:
    sink = choose_sink(tmp_path / "a.wav")
    assert isinstance(sink, WavSink)
    assert sink.choice.kind == "wav" and "instead" in sink.choice.reason
    tl = timeline()
    sink.start(tl)
    sink.stop()
    with wave.open(str(tmp_path / "a.wav")) as w:
        assert w.getnframes() == 2500 and w.getframerate() == 1000


class FakeSoundDevice:
    """Stands in for the sounddevice module: one stream, blocks pulled on demand."""

    def __init__(self) -> None:
        self.stream: Any = None

    def OutputStream(self, **kw: Any) -> Any:
        fake = self

        class Stream:
            def __init__(self) -> None:
                self.kw, self.blocks, self.started = kw, [], False
                fake.stream = self

            def start(self) -> None:
                self.started = True

            def pull(self, frames: int) -> np.ndarray:
                out = np.full((frames, 1), 9.0, dtype=np.float32)
                self.kw["callback"](out, frames, None, None)
                self.blocks.append(out[:, 0].copy())
                return out

            def stop(self) -> None:
                self.started = False

            def close(self) -> None:
                pass

        return Stream()


def test_sounddevice_sink_plays_the_timeline_in_order() -> None:
    sd = FakeSoundDevice()
    sink = SounddeviceSink(sd, "fake", "output device found")
    tl = timeline()
    sink.start(tl)
    assert sd.stream.kw["samplerate"] == 1000 and sd.stream.kw["channels"] == 1
    for _ in range(3):
        sd.stream.pull(1000)  # 3000 frames: the 2500 samples, then silence
    played = np.concatenate(sd.stream.blocks)
    np.testing.assert_array_equal(played[:2500], tl.audio())
    assert np.all(played[2500:] == 0.0)
    sink.stop()
    assert sd.stream.started is False
