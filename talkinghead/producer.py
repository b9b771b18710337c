"""The synthesis stage: text (or a ready trajectory) → one :class:`Timeline`, in a thread.

One producer feeds one utterance's timeline. It synthesizes sentence by sentence, so playback
of sentence n overlaps synthesis of sentence n+1; once playback has begun (:meth:`playing`),
a sentence that is ready late is placed no earlier than the next servo frame, never in the
past. Any error closes the timeline with it, for the consumer to raise.
"""

from __future__ import annotations

import logging
import re
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

from controller.timeline import Timeline
from synthesis.types import Trajectory

if TYPE_CHECKING:  # importing the models pulls in scikit-learn: only when synthesizing
    from synthesis.models.base import ArticulatoryModel

log = logging.getLogger(__name__)

SYNTH_FPS = 100.0
"""Trajectory frame rate asked of the model; the player interpolates between frames."""


def split_sentences(text: str) -> list[str]:
    """Sentences of ``text``: split after . ! ? (and …) and at newlines; empty ones dropped."""
    parts = re.split(r"(?<=[.!?…])\s+|\n+", text.strip())
    return [p.strip() for p in parts if p and p.strip()]


class SynthesisProducer:
    """Fills ``timeline`` from ``text`` (with ``language`` and ``model``) or a ``trajectory``.

    ``model`` is a name or path for :func:`synthesis.models.load_model`, or a loaded model.
    ``period`` is the servo frame period: a late sentence starts at least one frame after
    the moment it is ready. ``clock`` is the playback clock. ``on_append`` is called with
    the timeline in this thread after each sentence is appended (e.g. to plan its goals).
    """

    def __init__(
        self,
        timeline: Timeline,
        *,
        text: str | None = None,
        trajectory: Trajectory | None = None,
        language: str = "cs",
        model: str | ArticulatoryModel | None = None,
        trust_model: bool = False,
        period: float = 0.02,
        clock: Callable[[], float] = time.monotonic,
        fps: float = SYNTH_FPS,
        on_append: Callable[[Timeline], None] | None = None,
    ) -> None:
        if (text is None) == (trajectory is None):
            raise ValueError("a producer takes either text or a trajectory, not both or neither")
        self.timeline = timeline
        self.text = text
        self.trajectory = trajectory
        self.language = language
        self.model = model
        self.trust_model = trust_model
        self.period = period
        self.clock = clock
        self.fps = fps
        self.on_append = on_append
        self._t0: float | None = None
        self._thread = threading.Thread(target=self._run, name="synthesis", daemon=True)

    def start(self) -> None:
        """Start synthesizing in the background."""
        self._thread.start()

    def playing(self, t0: float) -> None:
        """Playback of the timeline began at ``t0`` on the clock."""
        self._t0 = t0

    def join(self, timeout: float | None = None) -> None:
        """Wait for the thread to end."""
        self._thread.join(timeout)

    def _not_before(self, now: float) -> float:
        # Playing already? Then this sentence cannot start in the past.
        return 0.0 if self._t0 is None else now - self._t0 + self.period

    def _run(self) -> None:
        try:
            if self.trajectory is not None:
                self.timeline.append(self.trajectory)
                self._appended()
            else:
                self._synthesize(self.text or "")
        except BaseException as exc:
            self.timeline.close(exc)
            return
        self.timeline.close()

    def _synthesize(self, text: str) -> None:
        from synthesis.models import load_model
        from synthesis.pipeline import text_to_utterance

        # A loaded model (a service keeps them warm) is used as it is.
        model = (
            load_model(self.model, trust=self.trust_model)
            if self.model is None or isinstance(self.model, str)
            else self.model
        )
        for sentence in split_sentences(text):
            utterance = text_to_utterance(sentence, self.language)
            trajectory = model.trajectory(utterance, fps=self.fps)
            now = self.clock()
            self.timeline.append(trajectory, utterance, self._not_before(now), ready=now)
            self._appended()

    def _appended(self) -> None:
        if self.on_append is not None:
            self.on_append(self.timeline)
