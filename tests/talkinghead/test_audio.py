"""Audio sinks and the streaming WAV writer. The real choice on this machine (no PortAudio,
no device) falls back to WAV and says why. The sound-card sink is exercised with a thin fake
of the ``sounddevice`` module (``FakeSoundDevice``: an output stream that pulls callback
blocks), since no audio device exists here. A full disk is faked at the write boundary:
``FullDisk``, a file object that raises ENOSPC after a few bytes, stands in for the file
``talkinghead.atomic.open_for_writing`` opens."""

from __future__ import annotations

import time
import wave
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from synthesis.timeline import Timeline
from synthesis.types import Phone, Trajectory, Utterance
from talkinghead.atomic import OutputError
from talkinghead.stages.audio import SounddeviceSink, WavSink, WavWriter, choose_sink
from tests.harness.fakes import FullDisk


def sentence(n: int, sr: int, value: float = 0.0) -> tuple[Trajectory, Utterance]:
    audio = (value + np.linspace(-0.25, 0.25, n)).astype(np.float32)
    utt = Utterance("x", "cs", (Phone("a", 0.0, n / sr),), audio=audio, sample_rate=sr)
    return Trajectory(np.array([0.0, n / sr]), np.zeros((2, 4))), utt


def timeline(n: int = 2500, sr: int = 1000) -> Timeline:
    tl = Timeline(sample_rate=sr)
    tl.append(*sentence(n, sr))
    tl.close()
    return tl


def read_wav(path: Path) -> tuple[np.ndarray, int]:
    with wave.open(str(path)) as w:
        pcm = np.frombuffer(w.readframes(w.getnframes()), dtype="<i2")
        return pcm.astype(np.float32) / 32767.0, w.getframerate()


def test_choice_here_is_wav_with_a_reason(tmp_path: Path) -> None:
    sink = choose_sink(tmp_path / "a.wav")
    assert isinstance(sink, WavSink)
    assert sink.choice.kind == "wav" and "instead" in sink.choice.reason
    assert f"written to {tmp_path / 'a.wav'}" in sink.choice.reason
    assert sink.choice.device == str(tmp_path / "a.wav")


def test_writer_streams_sentences_as_they_come_and_renames_at_the_end(tmp_path: Path) -> None:
    sr = 1000
    tl = Timeline(sample_rate=sr, keep_audio=False)
    target = tmp_path / "a.wav"
    writer = WavWriter(target, tl).start()
    tl.append(*sentence(800, sr, 0.1))
    tl.append(*sentence(400, sr, -0.1), not_before=1.0)  # a 0.2 s gap of silence

    def first_audio() -> Any:
        utt = tl.segments[0].utterance
        return None if utt is None else utt.audio

    deadline = time.monotonic() + 10.0
    while first_audio() is not None and time.monotonic() < deadline:
        time.sleep(0.01)
    # written, so released: the timeline no longer holds the first sentence's samples
    assert first_audio() is None
    assert not target.exists()  # nothing at the target until it is complete
    tl.append(*sentence(300, sr, 0.2))
    tl.close()
    writer.finish()
    samples, rate = read_wav(target)
    assert rate == sr and samples.size == 800 + 200 + 400 + 300
    expected = np.concatenate(
        [
            0.1 + np.linspace(-0.25, 0.25, 800),
            np.zeros(200),
            -0.1 + np.linspace(-0.25, 0.25, 400),
            0.2 + np.linspace(-0.25, 0.25, 300),
        ]
    )
    np.testing.assert_allclose(samples, expected, atol=1.0 / 32767 + 1e-6)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.wav"]  # no temporary file left
    with pytest.raises(RuntimeError, match="released"):
        tl.audio()


def test_full_disk_gives_one_error_and_no_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr("talkinghead.stages.audio.open_for_writing", lambda _path: FullDisk(1000))
    tl = timeline(n=5000)
    target = tmp_path / "a.wav"
    writer = WavWriter(target, tl).start()
    with pytest.raises(OutputError, match=r"cannot write audio .*a\.wav: No space left on device"):
        writer.finish()
    assert list(tmp_path.iterdir()) == []  # neither the target nor a temporary file
    assert tl.audio().size == 5000  # keep_audio on: nothing released


def test_abort_leaves_no_file(tmp_path: Path) -> None:
    tl = Timeline(sample_rate=1000)
    writer = WavWriter(tmp_path / "a.wav", tl).start()
    tl.append(*sentence(500, 1000))
    writer.abort()
    assert list(tmp_path.iterdir()) == []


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
    sink.bind(tl)
    sink.start(tl)
    assert sd.stream.kw["samplerate"] == 1000 and sd.stream.kw["channels"] == 1
    for _ in range(3):
        sd.stream.pull(1000)  # 3000 frames: the 2500 samples, then silence
    played = np.concatenate(sd.stream.blocks)
    np.testing.assert_array_equal(played[:2500], tl.audio())
    assert np.all(played[2500:] == 0.0)
    sink.stop()
    assert sd.stream.started is False


def test_sound_card_and_writer_both_get_every_sample_with_release_on(tmp_path: Path) -> None:
    # The writer runs ahead of playback; the sound card's cursor holds the audio back from
    # release until it has played it.
    sd = FakeSoundDevice()
    sink = SounddeviceSink(sd, "fake", "output device found")
    tl = Timeline(sample_rate=1000, keep_audio=False)
    sink.bind(tl)
    writer = WavWriter(tmp_path / "a.wav", tl).start()
    tl.append(*sentence(1500, 1000, 0.1))
    tl.append(*sentence(1500, 1000, -0.1))
    tl.close()
    writer.finish()  # everything written before anything played
    sink.start(tl)
    played = np.concatenate([sd.stream.pull(1000)[:, 0] for _ in range(3)])
    sink.stop()
    written, _ = read_wav(tmp_path / "a.wav")
    np.testing.assert_allclose(played, written, atol=1.0 / 32767 + 1e-6)
    assert all(s.utterance is not None and s.utterance.audio is None for s in tl.segments)


def test_writer_into_a_missing_directory_says_so() -> None:
    tl = Timeline(sample_rate=1000)
    writer = WavWriter(Path("/nonexistent-dir/a.wav"), tl).start()
    with pytest.raises(OutputError, match="cannot write audio /nonexistent-dir/a.wav"):
        writer.finish()


@pytest.mark.parametrize("closed", [True, False])
def test_an_idle_writer_uses_no_cpu(tmp_path: Path, closed: bool) -> None:
    # A writer with nothing left to write must wait, not spin: a spinning thread starves the
    # in-process simulator of the GIL and servo replies time out.
    tl = Timeline(sample_rate=1000)
    tl.append(*sentence(500, 1000))
    if closed:
        tl.close()
    writer = WavWriter(tmp_path / "a.wav", tl).start()
    time.sleep(0.2)  # everything there is gets written
    cpu = time.process_time()
    time.sleep(1.0)
    used = time.process_time() - cpu
    tl.close()
    writer.finish()
    assert used < 0.1, used
    samples, _ = read_wav(tmp_path / "a.wav")
    assert samples.size == 500
