"""Audio sinks, a sound card through sounddevice where one exists, else a WAV file; and the
streaming WAV writer.

:func:`choose_sink` picks automatically and says why: sounddevice needs the PortAudio
library and an output device, and either missing is a reason to fall back to the WAV sink:
no loudspeaker, the audio goes to the WAV file. Whatever the sink, ``--audio OUT.wav`` is
written by :class:`WavWriter` from the same samples, exactly as they play (t = 0 is the first
sample), while the timeline grows, so no utterance is ever held whole in memory.
"""

from __future__ import annotations

import abc
import contextlib
import logging
import threading
import wave
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from synthesis.timeline import AudioReader, Timeline
from talkinghead.atomic import OutputError, describe, fsync, open_for_writing, temp_beside

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SinkChoice:
    """Which sink plays the audio, and why that one."""

    kind: str  # "sounddevice" or "wav"
    reason: str
    device: str | None = None


def _pcm(samples: NDArray[np.float32]) -> bytes:
    return (np.clip(samples, -1.0, 1.0) * 32767.0).astype("<i2").tobytes()


class WavWriter:
    """Writes a timeline's audio to ``path`` as 16-bit PCM while the timeline grows.

    :meth:`start` opens a temporary file beside ``path`` and a thread that appends each new
    sentence's samples (gaps as silence) as it arrives; :meth:`finish` writes the rest up to
    the timeline's end, closes the file and renames it into place. A write that fails (a
    full disk) stops the writer, removes the temporary file and makes :meth:`finish` raise
    :class:`~talkinghead.atomic.OutputError`; the target is never left half written.
    """

    def __init__(self, path: str | Path, timeline: Timeline, what: str = "audio") -> None:
        self.path = Path(path)
        self.timeline = timeline
        self.what = what
        self.error: OutputError | None = None
        self._reader: AudioReader = timeline.reader()
        self._tmp: Path | None = None
        self._file: Any = None
        self._wav: Any = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="wav-writer", daemon=True)

    def start(self) -> WavWriter:
        """Begin writing in the background; returns self."""
        try:
            self._tmp = temp_beside(self.path)
        except OSError as exc:
            self._fail(exc)
            return self
        self._thread.start()
        return self

    def _fail(self, exc: OSError) -> None:
        # Reported once, when the run ends (finish raises it): no second line on stderr.
        self.error = OutputError(f"cannot write {self.what} {self.path}: {describe(exc)}")
        log.debug("%s", self.error)
        self._reader.close()  # holds no audio back from release any more

    def _write_available(self) -> None:
        if self.error is not None:
            return
        try:
            if self._wav is None:
                if not self.timeline.segments and not self.timeline.closed:
                    return  # the sample rate is the first sentence's
                assert self._tmp is not None
                self._file = open_for_writing(self._tmp)
                self._wav = wave.open(self._file, "wb")  # noqa: SIM115 - closed in finish
                self._wav.setnchannels(1)
                self._wav.setsampwidth(2)
                self._wav.setframerate(self.timeline.sample_rate)
            chunk = self._reader.read_available()
            if chunk.size:
                self._wav.writeframes(_pcm(chunk))
        except OSError as exc:
            self._fail(exc)

    def _run(self) -> None:
        while not self._stop.is_set() and self.error is None:
            self._write_available()
            if self.timeline.closed and self._reader.position >= self.timeline.n_samples:
                return  # all written; finish() closes the file (no spinning on a closed line)
            self.timeline.wait_change(0.25)

    def finish(self) -> None:
        """Write the rest, close, rename into place; raises ``OutputError`` if it failed."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        try:
            self._write_available()
            if self.error is None and self._wav is not None:
                try:
                    self._wav.close()  # patches the header's sizes
                    self._file.close()
                    assert self._tmp is not None
                    fsync(self._tmp)
                    self._tmp.replace(self.path)
                except OSError as exc:
                    self._fail(exc)
        finally:
            self._cleanup()
        if self.error is not None:
            raise self.error

    def abort(self) -> None:
        """Stop and remove the temporary file; the target is left as it was."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        self._cleanup()

    def _cleanup(self) -> None:
        self._reader.close()
        for closing in (self._wav, self._file):
            if closing is not None:
                # Already failed, or closed; the temporary file goes below.
                with contextlib.suppress(OSError, wave.Error):
                    closing.close()
        self._wav = self._file = None
        if self._tmp is not None:
            self._tmp.unlink(missing_ok=True)


class AudioSink(abc.ABC):
    """Plays a timeline's audio from ``start()`` on."""

    choice: SinkChoice

    def bind(self, timeline: Timeline) -> None:  # noqa: B027 - optional hook
        """Hold ``timeline``'s audio for this sink (call before synthesis starts)."""

    @abc.abstractmethod
    def start(self, timeline: Timeline) -> None:
        """Begin playing the timeline's audio now (this instant is t = 0)."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Stop playing (idempotent)."""


class WavSink(AudioSink):
    """The fallback sink: no loudspeaker; the audio goes to the WAV file ``path`` (if any),
    which :class:`WavWriter` writes."""

    def __init__(self, path: str | Path | None, reason: str) -> None:
        self.path = None if path is None else Path(path)
        self.choice = SinkChoice("wav", reason, str(self.path) if self.path else None)

    def start(self, timeline: Timeline) -> None:
        pass

    def stop(self) -> None:
        pass


class SounddeviceSink(AudioSink):
    """Plays through PortAudio; the callback pulls samples by its own frame count."""

    def __init__(self, sd: Any, device: str, reason: str) -> None:
        self._sd = sd
        self.choice = SinkChoice("sounddevice", reason, device)
        self._stream: Any = None
        self._reader: AudioReader | None = None
        self._lock = threading.Lock()

    def bind(self, timeline: Timeline) -> None:
        if self._reader is None or self._reader.timeline is not timeline:
            self._reader = timeline.reader()

    def start(self, timeline: Timeline) -> None:
        self.bind(timeline)
        reader = self._reader
        assert reader is not None

        def callback(out: Any, frames: int, _time: Any, _status: Any) -> None:
            with self._lock:
                chunk = reader.read(frames)  # O(frames), whatever the utterance's length
            out[:, 0] = chunk

        self._stream = self._sd.OutputStream(
            samplerate=timeline.sample_rate, channels=1, dtype="float32", callback=callback
        )
        self._stream.start()

    def stop(self) -> None:
        if self._stream is not None:
            self._stream.stop()
            self._stream.close()
            self._stream = None
        if self._reader is not None:
            self._reader.close()


def _no_card(why: str, wav_path: str | Path | None, elsewhere: str | None) -> WavSink:
    """The WAV sink, with a reason that says truthfully where the audio goes."""
    if wav_path is not None:
        where = f"the audio is written to {wav_path} instead"
    elif elsewhere is not None:
        where = f"the audio is not played; it goes only into {elsewhere}"
    else:
        where = "the audio is not played, and no audio file was asked for (--audio OUT.wav)"
    return WavSink(wav_path, f"{why}; {where}")


def choose_sink(
    wav_path: str | Path | None, prefer: str = "auto", *, elsewhere: str | None = None
) -> AudioSink:
    """A sounddevice sink if PortAudio and an output device exist (``prefer="auto"``), else WAV.

    ``prefer="wav"`` forces the file sink. The returned sink's ``choice.reason`` says why,
    and where the audio goes without a sound card: to ``wav_path``, only into ``elsewhere``
    (e.g. a video's sound track), or nowhere.
    """
    if prefer == "wav":
        return _no_card("WAV sink requested", wav_path, elsewhere)
    if prefer not in ("auto", "sounddevice"):
        raise ValueError(f"audio sink {prefer!r} is unknown; use auto, sounddevice or wav")
    try:
        import sounddevice as sd
    except OSError as exc:  # the module raises OSError when PortAudio is missing
        return _no_card(f"sounddevice unavailable ({exc})", wav_path, elsewhere)
    except ImportError:
        return _no_card("sounddevice is not installed", wav_path, elsewhere)
    try:
        info = sd.query_devices(kind="output")
    except Exception as exc:  # PortAudioError or ValueError: no default output device
        return _no_card(f"no audio output device ({exc})", wav_path, elsewhere)
    name = str(info.get("name", "default")) if isinstance(info, dict) else "default"
    return SounddeviceSink(sd, name, f"output device {name!r} found")
