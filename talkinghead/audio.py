"""Audio sinks: a sound card through sounddevice where one exists, else a WAV file.

:func:`choose_sink` picks automatically and says why: sounddevice needs the PortAudio
library and an output device, and either missing is a reason to fall back to the WAV sink,
which writes the timeline's audio exactly as it would have played (t = 0 is the first
sample). Whatever the sink, ``--audio OUT.wav`` is written from the same samples.
"""

from __future__ import annotations

import abc
import threading
import wave
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from controller.timeline import Timeline


@dataclass(frozen=True)
class SinkChoice:
    """Which sink plays the audio, and why that one."""

    kind: str  # "sounddevice" or "wav"
    reason: str
    device: str | None = None


def write_wav(path: str | Path, samples: NDArray[np.float32], sample_rate: int) -> None:
    """Write mono float samples as 16-bit PCM."""
    pcm = (np.clip(samples, -1.0, 1.0) * 32767.0).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(sample_rate)
        w.writeframes(pcm.tobytes())


class AudioSink(abc.ABC):
    """Plays a timeline's audio from ``start()`` on."""

    choice: SinkChoice

    @abc.abstractmethod
    def start(self, timeline: Timeline) -> None:
        """Begin playing the timeline's audio now (this instant is t = 0)."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Stop playing (idempotent)."""


class WavSink(AudioSink):
    """The fallback sink: the audio goes to a WAV file instead of a loudspeaker."""

    def __init__(self, path: str | Path | None, reason: str) -> None:
        self.path = None if path is None else Path(path)
        self.choice = SinkChoice("wav", reason, str(self.path) if self.path else None)
        self._timeline: Timeline | None = None

    def start(self, timeline: Timeline) -> None:
        self._timeline = timeline

    def stop(self) -> None:
        if self._timeline is not None and self.path is not None:
            write_wav(self.path, self._timeline.audio(), self._timeline.sample_rate)
        self._timeline = None


class SounddeviceSink(AudioSink):
    """Plays through PortAudio; the callback pulls samples by its own frame count."""

    def __init__(self, sd: Any, device: str, reason: str) -> None:
        self._sd = sd
        self.choice = SinkChoice("sounddevice", reason, device)
        self._stream: Any = None
        self._pos = 0
        self._lock = threading.Lock()

    def start(self, timeline: Timeline) -> None:
        def callback(out: Any, frames: int, _time: Any, _status: Any) -> None:
            audio = timeline.audio()  # cheap enough at callback sizes of ~1000 samples
            with self._lock:
                chunk = audio[self._pos : self._pos + frames]
                self._pos += frames
            out[:, 0] = 0.0
            out[: chunk.size, 0] = chunk

        self._stream = self._sd.OutputStream(
            samplerate=timeline.sample_rate, channels=1, dtype="float32", callback=callback
        )
        self._stream.start()

    def stop(self) -> None:
        if self._stream is not None:
            self._stream.stop()
            self._stream.close()
            self._stream = None


def choose_sink(wav_path: str | Path | None, prefer: str = "auto") -> AudioSink:
    """A sounddevice sink if PortAudio and an output device exist (``prefer="auto"``), else WAV.

    ``prefer="wav"`` forces the file sink. The returned sink's ``choice.reason`` says why.
    """
    if prefer == "wav":
        return WavSink(wav_path, "WAV sink requested")
    if prefer not in ("auto", "sounddevice"):
        raise ValueError(f"audio sink {prefer!r} is unknown; use auto, sounddevice or wav")
    try:
        import sounddevice as sd
    except OSError as exc:  # the module raises OSError when PortAudio is missing
        reason = f"sounddevice unavailable ({exc}); writing WAV instead"
        return WavSink(wav_path, reason)
    except ImportError:
        return WavSink(wav_path, "sounddevice is not installed; writing WAV instead")
    try:
        info = sd.query_devices(kind="output")
    except Exception as exc:  # PortAudioError or ValueError: no default output device
        return WavSink(wav_path, f"no audio output device ({exc}); writing WAV instead")
    name = str(info.get("name", "default")) if isinstance(info, dict) else "default"
    return SounddeviceSink(sd, name, f"output device {name!r} found")
