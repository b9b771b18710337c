"""The synthesis stage: text (or a recorded voice's aligned utterance, or a ready trajectory)
→ one :class:`Timeline`, in a thread.

One producer feeds one utterance's timeline. It synthesizes sentence by sentence, so playback
of sentence n overlaps synthesis of sentence n+1, and stays at most ``lookahead`` sentences
ahead of playback: memory is flat in the length of the text. Once playback has begun
(:meth:`playing`), a sentence that is ready late is placed no earlier than the next servo
frame, never in the past. A sentence longer than ``MAX_CHUNK_CHARS`` is cut at clause
punctuation, then at spaces; a piece with no letter or digit (``...``, an emoji), or one
in which the voice finds nothing to say, is skipped and counted. Any error closes the
timeline with it, for the consumer to raise; :meth:`stop` ends the producer early (barge-in,
or playback failed).

Text may also come from a :class:`~talkinghead.stages.textsource.TextSource` while it is
written (a streamed ``POST /say``): the producer waits on it for text up to a clause or
sentence boundary, speaks that, and waits again until the source closes. Each synthesized
sentence carries its words in time (:func:`talkinghead.stages.words.spoken_with_words`).
"""

from __future__ import annotations

import logging
import re
import threading
import time
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

from synthesis.timeline import Timeline
from synthesis.types import Trajectory, Utterance
from talkinghead.limits import LOOKAHEAD_SENTENCES, MAX_CHUNK_CHARS

if TYPE_CHECKING:  # importing the models pulls in scikit-learn: only when synthesizing
    from synthesis.models.base import ArticulatoryModel
    from talkinghead.stages.textsource import TextSource

log = logging.getLogger(__name__)

SYNTH_FPS = 100.0
"""Trajectory frame rate asked of the model; the player interpolates between frames."""

_SENTENCE_END = re.compile(r"(?<=[.!?…])\s+|\n+")
_CLAUSE_END = re.compile(r"(?<=[,;:–—])\s+")


def iter_sentences(text: str) -> Iterator[str]:
    """Sentences of ``text``, lazily: split after . ! ? (and …) and at newlines; empty
    ones dropped."""
    pos = 0
    for match in _SENTENCE_END.finditer(text):
        piece = text[pos : match.start()].strip()
        pos = match.end()
        if piece:
            yield piece
    tail = text[pos:].strip()
    if tail:
        yield tail


def split_sentences(text: str) -> list[str]:
    """Sentences of ``text``: split after . ! ? (and …) and at newlines; empty ones dropped."""
    return list(iter_sentences(text))


def _pack(pieces: list[str], limit: int) -> Iterator[str]:
    """Join consecutive ``pieces`` with spaces into runs of at most ``limit`` characters."""
    run = ""
    for piece in pieces:
        if run and len(run) + 1 + len(piece) > limit:
            yield run
            run = ""
        run = f"{run} {piece}" if run else piece
    if run:
        yield run


def chunks(sentence: str, limit: int = MAX_CHUNK_CHARS) -> Iterator[str]:
    """``sentence`` in pieces of at most ``limit`` characters, cut at clause punctuation
    (, ; : dashes) where it can, else at spaces, else (one long word) every ``limit``."""
    if len(sentence) <= limit:
        yield sentence
        return
    for clause in _pack(_CLAUSE_END.split(sentence), limit):
        if len(clause) <= limit:
            yield clause
            continue
        words: list[str] = []
        for word in clause.split():
            words.extend(word[i : i + limit] for i in range(0, len(word), limit))
        yield from _pack(words, limit)


def speakable(text: str) -> bool:
    """True if ``text`` has a letter or a digit (what any voice reads aloud)."""
    return any(ch.isalnum() for ch in text)


class SynthesisProducer:
    """Fills ``timeline`` from ``text`` (with ``language`` and ``model``), a streamed
    ``source`` of text, a ``trajectory``, or a recorded voice's ``utterance`` (aligned phones
    and its own audio, :mod:`talkinghead.stages.speech`): ``model`` articulates its phones,
    its samples are the audio.

    ``model`` is a name or path for :func:`synthesis.models.load_model`, or a loaded model.
    ``period`` is the servo frame period: a late sentence starts at least one frame after
    the moment it is ready. ``clock`` is the playback clock. At most ``lookahead``
    synthesized sentences wait ahead of the playhead. ``skipped`` counts pieces with
    nothing to say. ``on_append`` is called with the timeline in this thread after each
    sentence is appended (e.g. to plan its goals).
    """

    def __init__(
        self,
        timeline: Timeline,
        *,
        text: str | None = None,
        trajectory: Trajectory | None = None,
        utterance: Utterance | None = None,
        source: TextSource | None = None,
        language: str = "cs",
        model: str | ArticulatoryModel | None = None,
        trust_model: bool = False,
        period: float = 0.02,
        clock: Callable[[], float] = time.monotonic,
        fps: float = SYNTH_FPS,
        lookahead: int = LOOKAHEAD_SENTENCES,
        on_append: Callable[[Timeline], None] | None = None,
    ) -> None:
        if sum(x is not None for x in (text, trajectory, utterance, source)) != 1:
            raise ValueError(
                "a producer takes one of text, a text source, a trajectory or an utterance"
            )
        if lookahead < 1:
            raise ValueError(f"lookahead must be at least 1 sentence, got {lookahead}")
        self.timeline = timeline
        self.text = text
        self.trajectory = trajectory
        self.utterance = utterance
        self.source = source
        self.language = language
        self.model = model
        self.trust_model = trust_model
        self.period = period
        self.clock = clock
        self.fps = fps
        self.lookahead = lookahead
        self.skipped = 0
        self.most_ahead = 0  # most sentences seen waiting ahead of the playhead
        self.on_append = on_append
        self._t0: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="synthesis", daemon=True)

    def start(self) -> None:
        """Start synthesizing in the background."""
        self._thread.start()

    def playing(self, t0: float) -> None:
        """Playback of the timeline began at ``t0`` on the clock."""
        self._t0 = t0

    def stop(self) -> None:
        """Synthesize no further sentence; the timeline closes with what it has (a text
        source takes no more text)."""
        self._stop.set()
        if self.source is not None:
            self.source.close("stop")

    def join(self, timeout: float | None = None) -> None:
        """Wait for the thread to end."""
        if self._thread.is_alive() or self._thread.ident is not None:
            self._thread.join(timeout)

    def _not_before(self, now: float) -> float:
        # Playing already? Then this sentence cannot start in the past.
        return 0.0 if self._t0 is None else now - self._t0 + self.period

    def _wait_for_room(self) -> None:
        """Block while ``lookahead`` sentences are waiting ahead of the playhead."""
        while not self._stop.is_set():
            tail = self.timeline.tail(self.lookahead)
            if len(tail) < self.lookahead:
                return
            if self._t0 is None:  # not playing yet: the queue is full
                self._stop.wait(0.02)
                continue
            playhead = self.clock() - self._t0
            ahead = sum(seg.end > playhead for seg in tail)
            self.most_ahead = max(self.most_ahead, ahead)
            if ahead < self.lookahead:
                return
            # The oldest waiting sentence ends first; look again then (or sooner).
            self._stop.wait(min(max(tail[0].end - playhead, 0.005), 0.5))

    def _run(self) -> None:
        try:
            if self.trajectory is not None:
                self.timeline.append(self.trajectory)
                self._appended()
            elif self.utterance is not None:
                self._voice(self.utterance)
            elif self.source is not None:
                self._stream(self.source)
            else:
                self._synthesize(self.text or "")
        except BaseException as exc:
            if self.source is not None:  # no more text goes to a failed utterance
                self.source.close("error")
            self.timeline.close(exc)
            return
        self.timeline.close()

    def _model(self) -> ArticulatoryModel:
        """The model: loaded by name or path, or as given (a service keeps them warm)."""
        from synthesis.models import load_model

        if self.model is None or isinstance(self.model, str):
            return load_model(self.model, trust=self.trust_model)
        return self.model

    def _voice(self, utterance: Utterance) -> None:
        """A recorded voice: one segment, its phones articulated, its own audio played."""
        from synthesis.pipeline import articulate

        trajectory = articulate(self._model(), utterance, fps=self.fps)
        now = self.clock()
        self.timeline.append(trajectory, utterance, self._not_before(now), ready=now)
        self._appended()

    def _stream(self, source: TextSource) -> None:
        """Speak the source's text as it comes, up to each boundary, until it closes."""
        model = self._model()
        while not self._stop.is_set():
            text = source.next_text()
            if text is None:
                return
            if not self._synthesize(text, model):
                return

    def _synthesize(self, text: str, model: ArticulatoryModel | None = None) -> bool:
        """Speak ``text`` sentence by sentence; False if stopped."""
        from synthesis.frontend.base import NothingToSay
        from synthesis.pipeline import articulate
        from talkinghead.stages.words import spoken_with_words

        model = model or self._model()
        for sentence in iter_sentences(text):
            for piece in chunks(sentence):
                if not speakable(piece):
                    self.skipped += 1
                    log.info("nothing to say in %r; skipped", piece[:40])
                    continue
                self._wait_for_room()
                if self._stop.is_set():
                    return False
                # Silence at its edges, and the lips at rest there: consecutive sentences
                # are ~0.3 s apart, and the head rests between them (synthesis.edges).
                try:
                    utterance = spoken_with_words(piece, self.language)
                except NothingToSay:  # letters the voice has no words for (e.g. ١٢٣)
                    self.skipped += 1
                    log.info("espeak-ng finds nothing to say in %r; skipped", piece[:40])
                    continue
                trajectory = articulate(model, utterance, fps=self.fps)
                now = self.clock()
                self.timeline.append(trajectory, utterance, self._not_before(now), ready=now)
                self._appended()
        return True

    def _appended(self) -> None:
        if self.on_append is not None:
            self.on_append(self.timeline)
