"""Aligning a recording longer than :data:`~synthesis.align.aligner.PIECE_S`, a few sentences
at a time, with memory bounded by a chunk.

The text is cut into sentences (a sentence of more than :data:`MAX_WORDS` words into runs of
that many) and the sentences into groups of about :data:`GROUP_S` seconds of espeak-ng speech.
The speaking rate of the recording against espeak-ng's is its speech span over the groups'
synthetic length. Group by group, from where the last one ended:

1. a window of the recording long enough for the group at that rate (with room to spare) is
   searched by DTW with an open end for where the group's speech ends
   (:func:`find_end`), and cut at the quietest frame just after it;
2. that piece is aligned as any short recording is (:func:`~synthesis.align.aligner.align_piece`),
   and the group's last word ends where the next group starts.

Features are only ever computed on one window, so a 30-minute recording costs its float32
samples plus a chunk's matrices (tens of MB), never a whole-recording DTW.
"""

from __future__ import annotations

import re

import numpy as np
from numpy.typing import NDArray

from synthesis.align import dtw
from synthesis.align.aligner import PIECE_S, AlignedWord, AlignError, align_piece
from synthesis.align.features import HOP_S, features, speech_span
from synthesis.frontend.base import FrontendError
from synthesis.frontend.espeak import EspeakBackend, event_phones
from synthesis.types import PAUSE, Phone

GROUP_S = 20.0
"""Seconds of espeak-ng speech aligned in one chunk."""
MAX_WORDS = 40
"""A sentence longer than this many words is cut into runs of this many."""
_SLACK_FACTOR = 1.6  # a window holds 1.6x the group's expected length ...
_SLACK_S = 3.0  # ... plus 3 s, for pauses and a slower stretch
_ENERGY_BLOCK_S = 30.0  # the speech span of the whole recording, 30 s of features at a time
_CUT_SEARCH_S = 0.3  # the cut goes to the quietest frame within this after the group's end
_SENTENCE_END = re.compile(r"(?<=[.!?;…])\s+")


def text_pieces(cleaned: str) -> list[str]:
    """``cleaned`` cut into sentences, and sentences of more than :data:`MAX_WORDS` words
    into runs of that many words."""
    out: list[str] = []
    for sentence in _SENTENCE_END.split(cleaned):
        words = sentence.split()
        for k in range(0, len(words), MAX_WORDS):
            out.append(" ".join(words[k : k + MAX_WORDS]))
    return [p for p in out if p.strip()]


def _synthetic_seconds(backend: EspeakBackend, text: str, language: str, source: str) -> float:
    """Length of espeak-ng's speech of ``text`` from its first to its last speech phone."""
    try:
        raw = backend.synthesize(text, language)
        phones, _ = event_phones(raw.events, raw.audio.shape[0], raw.sample_rate)
    except FrontendError as exc:
        raise AlignError(f"the text for {source}: {exc}") from None
    speech = [p for p in phones if p.symbol != PAUSE]
    return speech[-1].end - speech[0].start if speech else 0.0


def _groups(pieces: list[str], seconds: list[float]) -> list[tuple[str, float]]:
    """Consecutive pieces joined while their synthetic length stays within GROUP_S."""
    out: list[tuple[str, float]] = []
    text, length = "", 0.0
    for piece, s in zip(pieces, seconds, strict=True):
        if text and length + s > GROUP_S:
            out.append((text, length))
            text, length = "", 0.0
        text, length = f"{text} {piece}".strip(), length + s
    if text:
        out.append((text, length))
    return [(t, s) for t, s in out if s > 0]


def speech_bounds(x: NDArray[np.floating], rate: int) -> tuple[float, float] | None:
    """Seconds (start, end) of all the speech in ``x``, from its energy taken a block at a
    time (the whole recording's features are never held)."""
    block = round(_ENERGY_BLOCK_S * rate)
    parts = [features(x[a : a + block], rate).energy_db for a in range(0, x.shape[0], block)]
    span = speech_span(np.concatenate(parts))
    return None if span is None else (span[0] * HOP_S, span[1] * HOP_S)


def find_end(x: NDArray[np.floating], rate: int, text: str, language: str, source: str) -> float:
    """Seconds into ``x`` where the speech of ``text``, which starts near the beginning of
    ``x``, ends: DTW of espeak-ng's speech of it onto ``x`` with the path free to end
    anywhere, then the quietest frame within :data:`_CUT_SEARCH_S` after that."""
    try:
        raw = EspeakBackend().synthesize(text, language)
        phones, _ = event_phones(raw.events, raw.audio.shape[0], raw.sample_rate)
    except FrontendError as exc:
        raise AlignError(f"the text for {source}: {exc}") from None
    speech = [p for p in phones if p.symbol != PAUSE]
    synth = features(raw.audio.astype(np.float64) / 32768.0, raw.sample_rate)
    s0, s1 = round(speech[0].start / HOP_S), round(speech[-1].end / HOP_S)
    rec = features(x, rate)
    a = synth.matrix(False, (s0, s1))[s0:s1:2]
    b = rec.matrix(False)[::2]
    if a.shape[0] < 2 or b.shape[0] < 2:
        return x.shape[0] / rate
    cost = dtw.cosine_cost(a, b)
    try:
        path = dtw.dtw_path(cost, open_begin=min(50, b.shape[0] - 1), open_end=b.shape[0] - 1)
    except ValueError:
        return x.shape[0] / rate
    end = int(path[-1, 1]) * 2
    search = rec.energy_db[end : end + round(_CUT_SEARCH_S / HOP_S)]
    cut = end + (int(np.argmin(search)) if search.size else 0)
    return min(cut * HOP_S, x.shape[0] / rate)


def align_long(
    x: NDArray[np.floating],
    rate: int,
    cleaned: str,
    language: str,
    source: str,
    rounds: int,
) -> tuple[list[Phone], list[AlignedWord], float]:
    """Phones (contiguous over ``x``), words and the lowest match score of any chunk of a
    long recording, chunk by chunk (see the module docstring)."""
    backend = EspeakBackend()
    pieces = text_pieces(cleaned)
    groups = _groups(pieces, [_synthetic_seconds(backend, p, language, source) for p in pieces])
    if not groups:
        raise AlignError(f"the text for {source} has nothing espeak-ng speaks")
    duration = x.shape[0] / rate
    bounds = speech_bounds(x, rate)
    if bounds is None:
        raise AlignError(
            f"no speech in {source}: its level never rises 20 dB above its own noise floor; "
            "check the recording"
        )
    ratio = (bounds[1] - bounds[0]) / sum(s for _, s in groups)
    pos = max(bounds[0] - 0.5, 0.0)
    phones: list[Phone] = [Phone(PAUSE, 0.0, pos)] if pos > 0 else []
    words: list[AlignedWord] = []
    score = float("inf")
    for g, (text, seconds) in enumerate(groups):
        last = g == len(groups) - 1
        end = min(pos + _SLACK_FACTOR * seconds * ratio + _SLACK_S, duration, pos + PIECE_S)
        if last and duration - pos <= PIECE_S:
            end = duration
        a = round(pos * rate)
        whole = last and end == duration  # the rest of the recording is this group's
        cut = (
            end if whole else pos + find_end(x[a : round(end * rate)], rate, text, language, source)
        )
        piece_phones, piece_words, piece_score = align_piece(
            x[a : round(cut * rate)], rate, text, language, f"{source} at {pos:.1f} s", rounds
        )
        score = min(score, piece_score)
        shift = [Phone(p.symbol, p.start + pos, p.end + pos) for p in piece_phones]
        words += [
            AlignedWord(w.text, w.start + pos, w.end + pos, w.confidence) for w in piece_words
        ]
        stop = duration if whole else words[-1].end
        phones += [p for p in shift if p.end <= stop + 1e-9]
        pos = phones[-1].end if phones else pos
    if pos < duration - 1e-9:
        phones.append(Phone(PAUSE, pos, duration))
    elif phones:
        # A chunk's phones end at its own length plus its offset, which can miss the
        # recording's duration by a rounding error; the phones must cover it exactly.
        phones[-1] = Phone(phones[-1].symbol, phones[-1].start, duration)
    return _merge_pauses(phones), words, score


def _merge_pauses(phones: list[Phone]) -> list[Phone]:
    out: list[Phone] = []
    for p in phones:
        if out and p.symbol == PAUSE and out[-1].symbol == PAUSE:
            out[-1] = Phone(PAUSE, out[-1].start, p.end)
        else:
            out.append(p)
    return out
