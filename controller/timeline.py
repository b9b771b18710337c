"""One time axis for a whole ``say``: sentences appended as they are synthesized.

Audio start is t = 0. Sentence n+1 starts where sentence n ends, or later if its synthesis
was not ready in time (the gap is silence with the face held, and is reported). A producer
thread appends; the player and the audio sink read. Everything here is thread safe.
"""

from __future__ import annotations

import threading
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

    def __init__(self, names: tuple[str, ...] = PARAMETERS, sample_rate: int = 22050) -> None:
        self.names = names
        self.sample_rate = sample_rate
        self._segments: list[Segment] = []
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
            seg = Segment(start, trajectory, utterance, ready)
            self._segments.append(seg)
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
        """The segments so far."""
        with self._lock:
            return tuple(self._segments)

    def wait_first(self, timeout: float | None = None) -> bool:
        """Block until a segment exists or the timeline closes; True if one exists."""
        with self._changed:
            self._changed.wait_for(lambda: bool(self._segments) or self._closed, timeout)
            return bool(self._segments)

    def at(self, t: float | ArrayLike) -> NDArray[np.float64]:
        """Parameters at time(s) ``t``: (k,) for a scalar, (m, k) for (m,).

        Inside a gap or after the end the last segment's final frame holds; before the
        first segment its first frame.
        """
        segs = self.segments
        if not segs:
            raise RuntimeError("timeline is empty")
        ts = np.atleast_1d(np.asarray(t, dtype=np.float64))
        out = np.empty((ts.size, len(self.names)), dtype=np.float64)
        starts = np.array([s.start for s in segs])
        idx = np.clip(np.searchsorted(starts, ts, side="right") - 1, 0, len(segs) - 1)
        for i in np.unique(idx):
            sel = idx == i
            out[sel] = segs[i].trajectory.at(ts[sel] - segs[i].start)
        return out[0] if np.ndim(t) == 0 else out

    def audio(self) -> NDArray[np.float32]:
        """All audio so far on the timeline, gaps as silence, shape (n_samples,)."""
        segs = self.segments
        total = round((segs[-1].end if segs else 0.0) * self.sample_rate)
        out = np.zeros(total, dtype=np.float32)
        for seg in segs:
            if seg.utterance is None or seg.utterance.audio is None:
                continue
            a = seg.utterance.audio
            i0 = round(seg.start * self.sample_rate)
            n = min(a.size, total - i0)
            out[i0 : i0 + n] = a[:n]
        return out

    def phones(self) -> list[Phone]:
        """Every sentence's phones, shifted onto the timeline."""
        return [
            Phone(p.symbol, p.start + s.start, p.end + s.start)
            for s in self.segments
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
