"""Text that arrives while it is spoken: a streamed utterance's source for the producer.

A dialogue system writes its answer a few words at a time. :class:`TextSource` takes the
pieces (:meth:`TextSource.append`, from any thread) and gives the producer the text up to
the last clause or sentence boundary it holds (:meth:`TextSource.next_text`, blocking), so
speech starts at the first boundary and each later piece is as long as what has arrived.
A boundary is ``. ! ? …`` or ``, ; : – —`` followed by white space, or ending the text so far
(a dialogue system's chunk often ends at one), but not after a digit: ``3.`` then ``5`` is one
number. The source closes on :meth:`close` (``final``, a stop, shutdown) or when no text came
for ``idle_s`` seconds (:data:`talkinghead.limits.STREAM_IDLE_S`); the text still pending is
then given whole, and :attr:`closed_by` says why it closed.
"""

from __future__ import annotations

import re
import threading
import time
from collections.abc import Callable

from talkinghead.limits import STREAM_IDLE_S

BOUNDARY = re.compile(r"(?<!\d)[.!?…,;:–—](?=\s|$)|[.!?…,;:–—]\s")
"""A clause or sentence end: the punctuation of ``stages.producer``'s sentence and clause
splits, followed by white space, or ending the text so far when no digit comes before it."""


class TextSource:
    """The text of one streamed utterance, appended as it is written.

    ``idle_s`` is how long the source waits for more text before it closes itself
    (``closed_by == "timeout"``); ``clock`` is the service's clock.
    """

    def __init__(
        self, idle_s: float = STREAM_IDLE_S, clock: Callable[[], float] = time.monotonic
    ) -> None:
        if not idle_s > 0:
            raise ValueError(f"idle_s must be a positive number of seconds, got {idle_s!r}")
        self.idle_s = idle_s
        self.clock = clock
        self.closed_by: str | None = None  # final, timeout, stop, shutdown, error
        self.chunks = 0
        self.chars = 0
        self._pending = ""
        self._last = clock()
        self._changed = threading.Condition()

    @property
    def closed(self) -> bool:
        """True once no more text is taken (the idle time counts: a source no text came to
        for ``idle_s`` is closed from then on, whoever looks)."""
        with self._changed:
            self._check_idle()
            return self.closed_by is not None

    def _check_idle(self) -> None:
        # Called with the lock held.
        if self.closed_by is None and self.clock() - self._last >= self.idle_s:
            self.closed_by = "timeout"
            self._changed.notify_all()

    def append(self, text: str, final: bool = False) -> None:
        """Add ``text`` (``final``: the last of it). ``RuntimeError`` once closed."""
        with self._changed:
            self._check_idle()
            if self.closed_by is not None:
                raise RuntimeError(f"the stream is closed ({self.closed_by})")
            self._pending += text
            self.chunks += 1
            self.chars += len(text)
            self._last = self.clock()
            if final:
                self.closed_by = "final"
            self._changed.notify_all()

    def close(self, why: str) -> None:
        """Take no more text (``why`` is kept unless the source had closed already)."""
        with self._changed:
            if self.closed_by is None:
                self.closed_by = why
            self._changed.notify_all()

    def next_text(self) -> str | None:
        """Block until there is text up to a boundary (returned, and taken), or the source
        closed (the rest returned; then ``None`` once nothing is left)."""
        with self._changed:
            while True:
                self._check_idle()
                if self.closed_by is not None:
                    rest, self._pending = self._pending, ""
                    return rest if rest.strip() else None
                cut = last_boundary(self._pending)
                if cut:
                    ready, self._pending = self._pending[:cut], self._pending[cut:]
                    if ready.strip():
                        return ready
                    continue
                left = self.idle_s - (self.clock() - self._last)
                self._changed.wait(max(min(left, 0.5), 0.001))


def last_boundary(text: str) -> int:
    """The index just after the last clause or sentence boundary in ``text`` (0: none)."""
    end = 0
    for match in BOUNDARY.finditer(text):
        end = match.start() + 1
    return end
