"""Progress of long jobs on stderr: one line redrawn in place, only on a terminal.

``with Progress("scan", total=253, unit="IDs") as bar: bar.update(n)`` draws::

    scan  120/253 IDs  [#########...........]  47%  4 s left

on stderr when stderr is a terminal, at most every :data:`REDRAW_S` seconds, and clears it
when the job ends, so what the command prints next starts on a clean line. When stderr is
not a terminal (a pipe, a log file, a test) nothing is written at all, and ``-q`` turns it
off on a terminal too (:func:`set_quiet`, called by the CLI). The time left is the work left
at the rate seen since the first update (start-up is not work), so it is shown once some
work is done; a job whose total is
not known shows its count and the time so far. :class:`Ticker` redraws one from a thread
for jobs that report no steps of their own (a poll, playback, a model being fitted).
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import TextIO

REDRAW_S = 0.2
"""Least time between two redraws (the final state is always drawn)."""

BAR_WIDTH = 20

_quiet = False


def set_quiet(quiet: bool) -> None:
    """``-q``: no progress lines, even on a terminal."""
    global _quiet
    _quiet = quiet


def on_terminal(stream: TextIO | None = None) -> bool:
    """Whether progress goes to ``stream`` (default stderr): a terminal, and not ``-q``."""
    stream = sys.stderr if stream is None else stream
    try:
        return not _quiet and stream.isatty()
    except (AttributeError, ValueError):  # no isatty, or the stream is closed
        return False


def duration(seconds: float) -> str:
    """``4 s``, ``1:05 min``, ``2:03:10 h``."""
    s = max(0, round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60}:{s % 60:02d} min"
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d} h"


def _count(x: float) -> str:
    return f"{x:.0f}" if float(x).is_integer() else f"{x:.1f}"


class Progress:
    """A progress line for one job of ``total`` units (``None``: not known yet)."""

    def __init__(
        self,
        label: str,
        total: float | None = None,
        *,
        unit: str = "",
        stream: TextIO | None = None,
        enabled: bool | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.label = label
        self.total = total
        self.unit = unit
        self.stream = sys.stderr if stream is None else stream
        self.enabled = on_terminal(self.stream) if enabled is None else enabled
        self.clock = clock
        self.done = 0.0
        self.note = ""
        self.started = clock()
        self._drawn_at: float | None = None
        self._width = 0
        self._text = ""
        self._first: tuple[float, float] | None = None  # (time, done) of the first update
        self._lock = threading.Lock()

    def update(self, done: float, total: float | None = None, note: str | None = None) -> None:
        """``done`` units of ``total`` (if it changed) are done; ``note`` replaces the note."""
        with self._lock:
            if self._first is None:
                self._first = (self.clock(), done)
            self.done = done
            if total is not None:
                self.total = total
            if note is not None:
                self.note = note
            final = self.total is not None and done >= self.total
            now = self.clock()
            if self._drawn_at is None or final or now - self._drawn_at >= REDRAW_S:
                self._draw(now)

    def advance(self, n: float = 1.0) -> None:
        """``n`` more units are done."""
        self.update(self.done + n)

    def line(self, now: float | None = None) -> str:
        """The text of the line as it stands."""
        now = self.clock() if now is None else now
        elapsed = now - self.started
        unit = f" {self.unit}" if self.unit else ""
        parts = [self.label]
        if self.total:
            frac = min(1.0, max(0.0, self.done / self.total))
            filled = round(frac * BAR_WIDTH)
            parts.append(f"{_count(self.done)}/{_count(self.total)}{unit}")
            parts.append(f"[{'#' * filled}{'.' * (BAR_WIDTH - filled)}]  {frac * 100:3.0f}%")
            left = self._left(now)
            if left is not None:
                parts.append(f"{duration(left)} left")
        else:  # no total: the count so far (if the job counts anything) and the time
            if self.unit:
                parts.append(f"{_count(self.done)}{unit}")
            parts.append(f"{duration(elapsed)} so far")
        if self.note:
            parts.append(self.note)
        return "  ".join(parts)

    def _left(self, now: float) -> float | None:
        """Seconds left at the rate since the first update (a job's start-up, such as a
        renderer's, is not work done), or since the start when the first update was 0."""
        if self.total is None or not 0 < self.done < self.total:
            return None
        t0, d0 = self._first if self._first is not None else (self.started, 0.0)
        if self.done <= d0 or now <= t0:
            t0, d0 = self.started, 0.0
        if now <= t0:
            return None
        return (now - t0) * (self.total - self.done) / (self.done - d0)

    def _draw(self, now: float) -> None:
        if not self.enabled:
            return
        text = self.line(now)
        if text == self._text:  # nothing changed on the terminal: write nothing
            self._drawn_at = now
            return
        pad = " " * max(0, self._width - len(text))  # cover what a longer line left
        # Noted before the write: an interrupt in the middle of it still gets the line cleared.
        self._width, self._text, self._drawn_at = max(self._width, len(text)), text, now
        try:
            self.stream.write(f"\r{text}{pad}")
            self.stream.flush()
        except (OSError, ValueError):  # the terminal went away: stop drawing
            self.enabled = False

    def close(self) -> None:
        """Clear the line (the job is over); idempotent."""
        with self._lock:
            if self.enabled and self._width:
                try:
                    self.stream.write("\r" + " " * self._width + "\r")
                    self.stream.flush()
                except (OSError, ValueError):
                    pass
            self._drawn_at = None
            self._width = 0
            self._text = ""

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


class Ticker:
    """Redraws ``progress`` every :data:`REDRAW_S` from a thread with what ``poll()``
    returns, ``(done, total, note)``, for jobs that report no steps of their own. Runs only
    where the progress is shown; a context manager."""

    def __init__(
        self, progress: Progress, poll: Callable[[], tuple[float, float | None, str | None]]
    ) -> None:
        self.progress = progress
        self.poll = poll
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="progress", daemon=True)

    def _run(self) -> None:
        while not self._stop.wait(REDRAW_S):
            try:
                done, total, note = self.poll()
            except Exception:  # a poll of a half-built state: try again on the next tick
                continue
            self.progress.update(done, total, note)

    def __enter__(self) -> Ticker:
        if self.progress.enabled:
            self._thread.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        self.progress.close()


@contextlib.contextmanager
def working(label: str, note: str) -> Iterator[None]:
    """A line with the time so far (and ``note``) while the block runs, for a job that
    reports no steps of its own (loading a corpus, fitting a model)."""
    with Ticker(Progress(label), lambda: (0.0, None, note)):
        yield


def tell(line: str, stream: TextIO | None = None) -> None:
    """One line for the user on stderr (what was written, a note), left out under ``-q``."""
    if not _quiet:
        print(line, file=sys.stderr if stream is None else stream, flush=True)
