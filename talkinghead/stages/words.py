"""Words in time: each synthesized sentence's words with their spoken interval, and the
words of a whole timeline, for ``words_spoken`` in the report and ``word`` events on
``WS /live``.

espeak-ng says where each word starts in its phoneme events (its word events); the aligner's
:func:`synthesis.align.words.text_words` already turns those into the phones of each word of
the text, so the producer synthesizes through it once per sentence and keeps the words on
the :class:`~synthesis.types.Utterance` (a recorded voice's aligned utterance has its words
already). A word's interval is from the start of its first phone to the end of its last.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from typing import TYPE_CHECKING

from synthesis.timeline import Segment, Timeline
from synthesis.types import PAUSE, Utterance, Word

if TYPE_CHECKING:
    from synthesis.frontend.espeak import EspeakBackend

log = logging.getLogger(__name__)


def spoken_with_words(text: str, language: str) -> Utterance:
    """``text`` synthesized by espeak-ng as :func:`synthesis.pipeline.spoken` does (silence
    padded at its edges), with its ``words`` timed on the padded audio. Raises what the front
    end raises (:class:`~synthesis.frontend.base.NothingToSay` for nothing to say)."""
    from synthesis.align.words import text_words
    from synthesis.edges import pad_edges
    from synthesis.frontend.espeak import EspeakBackend, event_phones
    from synthesis.frontend.text import clean_text

    backend = EspeakBackend()
    raw = backend.synthesize(text, language)
    utterance = EspeakBackend.to_utterance(raw, text, language)  # NothingToSay if so
    phones, event_phone = event_phones(raw.events, raw.audio.shape[0], raw.sample_rate)
    cleaned = clean_text(text)  # espeak-ng's word events count in the text it was given
    # A token espeak-ng gave no word event of its own shares its group's phones by the
    # phone counts of its own transcription (asked only for such groups: rare).
    found = text_words(
        cleaned,
        phones,
        event_phone,
        raw.words,
        lambda tok: _phone_count(backend, tok, language),
    )
    padded = pad_edges(utterance)
    shift = _first_speech(padded) - _first_speech(utterance)  # the silence added before
    words: list[Word] = []
    for w in found:
        start, end = phones[w.first].start + shift, phones[w.last].end + shift
        if words and start < words[-1].end - 1e-9:
            # Word events out of order (never seen): the words are a side channel, the
            # speech must not fail for them, so the word is left out and logged.
            log.info("word %r of %r overlaps the one before; left out", w.text, text[:40])
            continue
        words.append(Word(w.text, start, end))
    return dataclasses.replace(padded, words=tuple(words))


def _phone_count(backend: EspeakBackend, token: str, language: str) -> int:
    from synthesis.frontend.base import FrontendError

    try:
        return sum(len(w) for w in backend.text_to_phonemes(token, language))
    except FrontendError:
        return len(token)


def _first_speech(utterance: Utterance) -> float:
    return next((p.start for p in utterance.phones if p.symbol != PAUSE), 0.0)


def segment_words(segments: Sequence[Segment]) -> list[Word]:
    """The words of ``segments``, shifted onto the timeline, in order."""
    return [
        Word(w.text, w.start + s.start, w.end + s.start, w.confidence)
        for s in segments
        if s.utterance is not None
        for w in s.utterance.words
    ]


def timeline_words(timeline: Timeline | None) -> list[Word]:
    """Every word of ``timeline`` on its time axis (none for ``None`` or a trajectory)."""
    return [] if timeline is None else segment_words(timeline.segments)


def words_spoken(words: Sequence[Word], last_t: float | None) -> list[str]:
    """The texts of the ``words`` whose spoken interval had begun by ``last_t`` (the time of
    the last servo frame sent, on the timeline), in order; none if nothing was played."""
    if last_t is None:
        return []
    return [w.text for w in words if w.start <= last_t]


class WordCursor:
    """Walks a growing timeline's words as playback passes them: :meth:`advance` gives the
    words that began since the last call (cheap per frame: segments are re-read only when
    the timeline has grown)."""

    def __init__(self, timeline: Timeline) -> None:
        self.timeline = timeline
        self._words: list[Word] = []
        self._segments = 0
        self._next = 0

    def advance(self, t: float) -> list[tuple[int, Word]]:
        """The words whose start is at or before ``t`` (timeline seconds) not given before,
        each with its index among the timeline's words."""
        n = len(self.timeline)
        if n != self._segments:
            new = self.timeline.tail(n - self._segments)
            self._words.extend(segment_words(new))
            self._segments = n
        out: list[tuple[int, Word]] = []
        while self._next < len(self._words) and self._words[self._next].start <= t:
            out.append((self._next, self._words[self._next]))
            self._next += 1
        return out
