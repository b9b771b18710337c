"""One time axis for a whole ``say``: sentences appended as they are synthesized.

Audio start is t = 0. Sentence n+1 starts where sentence n ends, or later if its synthesis
was not ready in time (the gap is silence with the face held, and is reported). A producer
thread appends; the player and the audio sinks read. Everything here is thread safe.

Memory stays flat however long the text: a lookup costs O(log n) in the number of
sentences, audio is read in spans through :class:`AudioReader` cursors, and with
``keep_audio=False`` a sentence's samples are dropped once every reader has passed them, or
on arrival when no reader is open (its phones and trajectory stay, for the report and the
video).
"""

from __future__ import annotations

import bisect
import dataclasses
import threading
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from synthesis.types import PARAMETERS, Phone, Trajectory, Utterance


@dataclass(frozen=True)
class Segment:
    """One sentence placed on the timeline at ``start`` seconds."""

    start: float
    trajectory: Trajectory
    utterance: Utterance | None
    ready: float | None = None  # when the producer delivered it (its own clock), if known

    @property
    def end(self) -> float:
        """Where the segment's audio (or trajectory) ends on the timeline."""
        own = self.trajectory.duration
        if self.utterance is not None:
            own = max(own, self.utterance.duration)
        return self.start + own


class Timeline:
    """Segments on one axis; ``at(t)`` gives the parameters, ``audio()`` the samples."""

    def __init__(
        self,
        names: tuple[str, ...] = PARAMETERS,
        sample_rate: int = 22050,
        *,
        keep_audio: bool = True,
    ) -> None:
        self.names = names
        self.sample_rate = sample_rate
        # False: drop a sentence's samples once every open AudioReader has read past them
        # (at once when none is open: open readers before appending).
        self.keep_audio = keep_audio
        self._segments: list[Segment] = []
        self._starts: list[float] = []  # segment starts, for bisect
        self._readers: list[AudioReader] = []
        self._released = 0  # segments [0, _released) have had their audio dropped
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._closed = False
        self.error: BaseException | None = None
        self.gaps: list[tuple[float, float]] = []

    # --- producer side ------------------------------------------------------------------

    def append(
        self,
        trajectory: Trajectory,
        utterance: Utterance | None = None,
        not_before: float = 0.0,
        ready: float | None = None,
    ) -> Segment:
        """Place a sentence after the last one, no earlier than ``not_before`` seconds.

        ``ready`` records when it was delivered (for the report), on any clock.
        """
        if trajectory.names != self.names:
            trajectory = trajectory.select(self.names)
        if utterance is not None and utterance.sample_rate != self.sample_rate:
            if self._segments and any(s.utterance for s in self._segments):
                raise ValueError(
                    f"sentence audio at {utterance.sample_rate} Hz, the timeline is at "
                    f"{self.sample_rate} Hz"
                )
            self.sample_rate = utterance.sample_rate
        with self._changed:
            if self._closed:
                raise RuntimeError("timeline is closed")
            end = self._segments[-1].end if self._segments else 0.0
            start = max(end, float(not_before))
            if start > end + 1e-9 and self._segments:
                self.gaps.append((end, start))
            # A segment's own t = 0 (its audio start) sits at ``start`` on the timeline.
            if not self.keep_audio and not self._readers and utterance is not None:
                # Nobody reads this timeline's audio (no file, no sound card): keep none.
                utterance = dataclasses.replace(utterance, audio=None)
            seg = Segment(start, trajectory, utterance, ready)
            self._segments.append(seg)
            self._starts.append(start)
            self._changed.notify_all()
            return seg

    def close(self, error: BaseException | None = None) -> None:
        """No more segments (``error``: the producer failed with it)."""
        with self._changed:
            self._closed = True
            self.error = error
            self._changed.notify_all()

    # --- consumer side ------------------------------------------------------------------

    @property
    def closed(self) -> bool:
        """True once the producer is done."""
        with self._lock:
            return self._closed

    @property
    def end(self) -> float:
        """End of the last segment so far (0 when empty)."""
        with self._lock:
            return self._segments[-1].end if self._segments else 0.0

    @property
    def segments(self) -> tuple[Segment, ...]:
        """The segments so far (a copy: O(n); per-frame code uses :meth:`tail` or :meth:`at`)."""
        with self._lock:
            return tuple(self._segments)

    def __len__(self) -> int:
        with self._lock:
            return len(self._segments)

    def tail(self, k: int) -> tuple[Segment, ...]:
        """The last ``k`` segments (fewer if there are fewer)."""
        with self._lock:
            return tuple(self._segments[-k:]) if k > 0 else ()

    def wait_first(self, timeout: float | None = None) -> bool:
        """Block until a segment exists or the timeline closes; True if one exists."""
        with self._changed:
            self._changed.wait_for(lambda: bool(self._segments) or self._closed, timeout)
            return bool(self._segments)

    def wait_change(self, timeout: float | None = None) -> None:
        """Block until a segment is appended, the timeline closes, or ``timeout`` passes."""
        with self._changed:
            if not self._closed:
                self._changed.wait(timeout)

    def at(self, t: float | ArrayLike) -> NDArray[np.float64]:
        """Parameters at time(s) ``t``: (k,) for a scalar, (m, k) for (m,).

        Inside a gap or after the end the last segment's final frame holds; before the
        first segment its first frame. Cost O(m log n) for n segments.
        """
        ts = np.atleast_1d(np.asarray(t, dtype=np.float64))
        with self._lock:
            if not self._segments:
                raise RuntimeError("timeline is empty")
            # Only the segments the query spans are touched: bisect on the starts.
            lo = max(bisect.bisect_right(self._starts, float(ts.min())) - 1, 0)
            hi = max(bisect.bisect_right(self._starts, float(ts.max())), lo + 1)
            segs = self._segments[lo:hi]
            starts = np.asarray(self._starts[lo:hi])
        out = np.empty((ts.size, len(self.names)), dtype=np.float64)
        idx = np.clip(np.searchsorted(starts, ts, side="right") - 1, 0, len(segs) - 1)
        for i in np.unique(idx):
            sel = idx == i
            out[sel] = segs[i].trajectory.at(ts[sel] - segs[i].start)
        return out[0] if np.ndim(t) == 0 else out

    @property
    def n_samples(self) -> int:
        """Length of the audio so far in samples (the end of the last segment)."""
        return round(self.end * self.sample_rate)

    def audio(self) -> NDArray[np.float32]:
        """All audio so far on the timeline, gaps as silence, shape (n_samples,)."""
        return self.audio_span(0, self.n_samples)

    def audio_span(self, start: int, stop: int) -> NDArray[np.float32]:
        """Samples ``[start, stop)`` of the timeline's audio: (stop - start,), float32.

        Gaps, segments without audio and samples past the end are silence. Raises
        ``RuntimeError`` for samples whose audio was already dropped (``keep_audio=False``).
        """
        if stop < start:
            raise ValueError(f"audio span [{start}, {stop}) is reversed")
        out = np.zeros(stop - start, dtype=np.float32)
        sr = self.sample_rate
        with self._lock:
            first = max(bisect.bisect_right(self._starts, start / sr) - 1, 0)
            for i in range(first, len(self._segments)):
                seg = self._segments[i]
                i0 = round(seg.start * sr)
                if i0 >= stop:
                    break
                i1 = round(seg.end * sr)
                if i1 <= start:
                    continue
                if i < self._released:
                    raise RuntimeError(
                        f"timeline audio of sentence {i} was released; read audio with an "
                        "AudioReader opened before playback"
                    )
                audio = seg.utterance.audio if seg.utterance is not None else None
                if audio is None:
                    continue
                a0, a1 = max(start, i0), min(stop, i1, i0 + audio.size)
                if a1 > a0:
                    out[a0 - start : a1 - start] = audio[a0 - i0 : a1 - i0]
        return out

    def reader(self) -> AudioReader:
        """A cursor reading this timeline's audio from sample 0 (see :class:`AudioReader`)."""
        reader = AudioReader(self)
        with self._lock:
            self._readers.append(reader)
        return reader

    def _release(self) -> None:
        """Drop the audio of segments every open reader has read past (``keep_audio`` off)."""
        if self.keep_audio:
            return
        with self._lock:
            if not self._readers:
                return
            low = min(r.position for r in self._readers) / self.sample_rate
            while (
                self._released < len(self._segments) and self._segments[self._released].end <= low
            ):
                seg = self._segments[self._released]
                if seg.utterance is not None and seg.utterance.audio is not None:
                    self._segments[self._released] = dataclasses.replace(
                        seg, utterance=dataclasses.replace(seg.utterance, audio=None)
                    )
                self._released += 1

    def _close_reader(self, reader: AudioReader) -> None:
        with self._lock:
            if reader in self._readers:
                self._readers.remove(reader)
        self._release()

    def phones(self) -> list[Phone]:
        """Every sentence's phones, shifted onto the timeline."""
        return self._phones_of(self.segments)

    def phones_between(self, start: float, end: float) -> list[Phone]:
        """The phones of the sentences that overlap ``[start, end]`` seconds, shifted onto
        the timeline: O(log n + k), for per-sentence work late in a long text."""
        with self._lock:
            lo = max(bisect.bisect_right(self._starts, start) - 1, 0)
            hi = bisect.bisect_right(self._starts, end)
            segs = self._segments[lo:hi]
        return self._phones_of(segs)

    @staticmethod
    def _phones_of(segments: Sequence[Segment]) -> list[Phone]:
        return [
            Phone(p.symbol, p.start + s.start, p.end + s.start)
            for s in segments
            if s.utterance is not None
            for p in s.utterance.phones
        ]

    def text(self) -> str:
        """The sentences' texts joined."""
        return " ".join(s.utterance.text for s in self.segments if s.utterance is not None)

    def sample(self, fps: float, end: float | None = None) -> Trajectory:
        """The commanded parameters on a uniform grid k/fps, k = 0 .. while <= ``end``."""
        stop = self.end if end is None else end
        n = int(np.floor(stop * fps + 1e-9)) + 1
        grid = np.arange(n, dtype=np.float64) / fps
        return Trajectory(grid, self.at(grid), self.names)


class AudioReader:
    """A read cursor on a timeline's audio (from :meth:`Timeline.reader`).

    ``read(n)`` gives the next ``n`` samples (silence past the end); ``read_available()``
    everything up to the current end. With ``keep_audio=False`` on the timeline, audio all
    open readers have passed is dropped, so a reader must be opened before reading starts.
    """

    def __init__(self, timeline: Timeline) -> None:
        self.timeline = timeline
        self.position = 0
        self.closed = False

    def read(self, n: int) -> NDArray[np.float32]:
        """The next ``n`` samples, shape (n,)."""
        out = self.timeline.audio_span(self.position, self.position + n)
        self.position += n
        self.timeline._release()
        return out

    def read_available(self) -> NDArray[np.float32]:
        """The samples from the cursor to the current end of the timeline (maybe none)."""
        return self.read(max(self.timeline.n_samples - self.position, 0))

    def close(self) -> None:
        """Stop holding audio back from release (idempotent)."""
        if not self.closed:
            self.closed = True
            self.timeline._close_reader(self)
