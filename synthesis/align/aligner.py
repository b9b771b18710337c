"""Align a recording to its text: synthesize the text, warp the synthetic speech onto the
recording (MFCC + DTW), refine the phone boundaries by Viterbi training, and read off phones,
words, per-word confidence and warnings.

1. The text is checked (speakable, in ``language``: :mod:`synthesis.align.languages`) and
   synthesized by espeak-ng, which gives every phone with its exact samples and the words of
   the text (:mod:`synthesis.align.words`).
2. Both signals become 5 ms MFCC frames (:mod:`synthesis.align.features`). The synthetic
   speech, stretched evenly to the length of the recording's speech span, is warped onto it
   by DTW on cosine distance (:mod:`synthesis.align.dtw`), 10 ms frames.
3. The mapped boundaries seed small HMMs trained on the recording itself, which re-segment it
   by Viterbi within 80 ms of the DTW places, with optional pauses between words
   (:mod:`synthesis.align.hmm`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from synthesis import inventory
from synthesis.align import cohort, dtw, hmm, match
from synthesis.align.features import HOP_S, Features, features, speech_span
from synthesis.align.languages import language_problem
from synthesis.align.words import text_words
from synthesis.frontend.base import FrontendError
from synthesis.frontend.espeak import EspeakBackend, event_phones
from synthesis.frontend.text import clean_text
from synthesis.types import PAUSE, Phone, Word

PIECE_S = 60.0
"""Longest recording aligned in one piece (DTW needs memory quadratic in the length); longer
ones are aligned in chunks of a few sentences (:mod:`synthesis.align.chunks`)."""
MAX_AUDIO_S = 1800.0
"""Longest recording aligned at all (30 minutes, in chunks): its samples are held in memory
as float32 (about 350 MB at 48 kHz), its features only a chunk at a time."""
MIN_AUDIO_S = 0.1
MIN_PAUSE_S = 0.03
"""Pauses the aligner finds shorter than this are given to the phone before them."""
LONG_SILENCE_S = 0.5
"""A pause inside the speech at least this long is reported as a warning."""
LOW_CONFIDENCE = 0.5
"""Words below this confidence (:func:`synthesis.align.match.word_confidence`: under
:data:`~synthesis.align.match.MATCH_Z_MIN` impostor deviations) are named as doubtful."""

_DTW_DECIMATE = 2  # DTW on every other 5 ms frame
_STRETCH_SHARE = 0.15  # the synthetic speech is stretched to the speech span less this share
OPEN_END_SHARE = 0.15
"""The DTW path may leave this share of the speech span unmatched at either end, and more
(up to :data:`QUIET_END_SHARE`) where the span's edge is quieter than speech (see
:func:`open_ends`)."""
QUIET_END_SHARE = 0.4
"""Most of the speech span the DTW may leave unmatched at an end, all of it quiet."""
_LOUD_RUN_FRAMES = 6  # 30 ms at the 5 ms hop
VOWEL_BELOW_TOP_DB = 15.0
"""A frame within this of the recording's loud frames (its 98th percentile) can be a vowel;
a breath, a click or background noise stays further below (GRID's breaths 25 dB or more)."""


def open_ends(
    energy_db: NDArray[np.float64], span: tuple[int, int], n_cols: int
) -> tuple[int, int]:
    """How many of the ``n_cols`` DTW columns of the speech ``span`` the path may leave
    unmatched at its start and at its end: :data:`OPEN_END_SHARE` of them, or as many as lie
    before the first (after the last) 30 ms loud enough to be a vowel (within
    :data:`VOWEL_BELOW_TOP_DB` of the recording's loud frames), up to :data:`QUIET_END_SHARE`.

    The span is found generously, and an audible breath before the speech or noise after it
    opens it: the path must be free to skip those. With the share alone, a 0.35 s breath
    28-32 dB under espeak-ng speech (its loudest frames 17-21 dB under the speech's; three
    sentences in English and Czech, three breaths each: ``tests/synthesis/test_align_breath.py``)
    put the first word's start up to 0.49 s early, 67 % within 60 ms; skipping what is quiet,
    all within 21 ms. A breath within :data:`VOWEL_BELOW_TOP_DB` of the loud frames (as loud
    as the speech's onset) may still be taken for speech. Loud speech is never skipped, so a
    short wrong text cannot match a part of a long recording and leave the rest out of the
    wrong-transcript rule of :mod:`synthesis.align.match`, which scores only what the path
    covers; the Haskins and stretched-Czech figures of ``benchmarks/bench_align.py`` are
    unchanged."""
    e = np.asarray(energy_db, dtype=np.float64)
    top = np.percentile(e, 98)
    # Loud for 30 ms on end: a vowel, not a click or a lip smack.
    above = (e[span[0] : span[1]] > top - VOWEL_BELOW_TOP_DB).astype(np.float64)
    run = _LOUD_RUN_FRAMES
    held = np.convolve(above, np.ones(run), mode="valid") >= run  # frames k..k+run-1 loud
    loud = np.flatnonzero(held)
    if loud.size:
        loud = np.concatenate([loud, [loud[-1] + run - 1]])
    narrow = int(OPEN_END_SHARE * n_cols)
    if loud.size == 0:
        return narrow, narrow
    wide = int(QUIET_END_SHARE * n_cols)
    length = span[1] - span[0]
    begin = min(max(narrow, int(loud[0]) // _DTW_DECIMATE), wide)
    end = min(max(narrow, (length - 1 - int(loud[-1])) // _DTW_DECIMATE), wide)
    return begin, end


class AlignError(ValueError):
    """Input the aligner cannot label; the message names the input and the fix."""


AlignedWord = Word
"""A word of the text placed in the recording, with a confidence in [0, 1]."""


@dataclass(frozen=True, eq=False)
class Alignment:
    """Phones (contiguous from 0 to the end of the audio) and words of one recording."""

    phones: tuple[Phone, ...]
    words: tuple[AlignedWord, ...]
    duration: float
    warnings: tuple[str, ...] = field(default=())
    source: str = "audio"
    match: float = float("inf")
    """The match score (:mod:`synthesis.align.match`; the lowest of any chunk): below
    :data:`~synthesis.align.match.MATCH_Z_MIN` the recording does not say the text."""

    @property
    def matches(self) -> bool:
        """Whether the recording says the text, by the measured rule of
        :data:`synthesis.align.match.MATCH_Z_MIN`."""
        return self.match >= match.MATCH_Z_MIN

    @property
    def confidence(self) -> float:
        """The mean word confidence."""
        return float(np.mean([w.confidence or 0.0 for w in self.words])) if self.words else 0.0


@cache
def _phone_count(token: str, language: str) -> int:
    try:
        return sum(len(w) for w in EspeakBackend().text_to_phonemes(token, language))
    except FrontendError:
        return len(token)


def _canonical(symbol: str, where: str) -> str:
    sym = inventory.canonical(symbol)
    if not inventory.is_known(sym):
        raise AlignError(f"{where}: espeak-ng gave the phone {symbol!r}, which the inventory lacks")
    return sym


def check_text(text: str, language: str, source: str = "text") -> str:
    """``text`` cleaned for synthesis, or :class:`AlignError` naming why it cannot be aligned."""
    try:
        cleaned = clean_text(text)
    except FrontendError as exc:
        raise AlignError(f"{source}: {exc}") from None
    problem = language_problem(cleaned, language)
    if problem is not None:
        raise AlignError(f"{source}: {problem}")
    return cleaned


def check_audio(audio: NDArray[np.floating], rate: int, source: str) -> NDArray[np.floating]:
    """``audio`` as finite mono floats (float32 stays float32: a long recording is never
    copied whole to float64), or :class:`AlignError` naming what is wrong."""
    x = np.asarray(audio)
    if not np.issubdtype(x.dtype, np.floating):
        x = x.astype(np.float64)
    if x.ndim != 1:
        raise AlignError(f"{source}: audio must be mono, shape (n,), got {x.shape}")
    if x.shape[0] == 0:
        raise AlignError(f"{source} holds no audio samples; record the utterance again")
    if not np.all(np.isfinite(x)):
        raise AlignError(f"{source} has NaN or infinite samples; re-export it as PCM WAV")
    seconds = x.shape[0] / rate
    if seconds < MIN_AUDIO_S:
        raise AlignError(f"{source} is only {seconds * 1000:.0f} ms long; nothing to align")
    if seconds > MAX_AUDIO_S:
        raise AlignError(
            f"{source} is {seconds:.1f} s long, more than the {MAX_AUDIO_S:g} s the aligner "
            f"takes; cut it at pauses into parts and align each"
        )
    return x


def _stretch(x: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """Rows of ``x`` (k, d) resampled linearly to ``n`` rows."""
    pos = np.linspace(0.0, x.shape[0] - 1.0, n)
    lo = np.floor(pos).astype(np.int64)
    hi = np.minimum(lo + 1, x.shape[0] - 1)
    frac = (pos - lo)[:, None]
    return x[lo] * (1.0 - frac) + x[hi] * frac


DTW_ENERGY_WEIGHT = 0.5
"""Weight of the normalized log energy (c0 and its slope) beside the 12 MFCCs and their
slopes in the DTW's cosine distance. Chosen on a development set of other synthesizers'
speech (Festival's Czech dita, machac, krb, ph and English kal, ked, slt voices: 84 sentences
with their word times), never on the Haskins recordings the aligner is scored on: word
boundaries within 60 ms went from 0.868 to 0.891 (English) and 0.942 to 0.944 (Czech)."""


def _dtw_feats(f: Features, span: tuple[int, int]) -> NDArray[np.float64]:
    """(T, 26) DTW features: MFCC 1..12 and slopes, and the weighted energy, normalized over
    ``span`` (energy is comparable within one recording only, so it is normalized too)."""
    m = f.matrix(True, span)
    return np.hstack([m[:, :24], DTW_ENERGY_WEIGHT * m[:, 24:26]])


@cache
def _cohort(language: str) -> tuple[NDArray[np.float64], ...]:
    return cohort.cohort_frames(language, _dtw_feats, _DTW_DECIMATE)


def _warp(
    synth: Features,
    rec: Features,
    s_span: tuple[int, int],
    r_span: tuple[int, int],
    points: NDArray[np.float64],
    pause_frames: NDArray[np.bool_],
    language: str = "",
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Map synthetic frame positions ``points`` (k,) into the recording by DTW of the
    synthetic speech onto the recording's speech span, with open ends inside the span's
    first and last columns (:func:`open_ends`: the span is found generously, so noise or a
    breath may lie at its edges). ``pause_frames`` marks the synthetic frames inside pauses,
    which may stretch or shrink freely. Also returns the match ratio of every 10 ms
    recording frame of the span (m,) and those of the cohort's impostors (C, m)
    (:mod:`synthesis.align.match`)."""
    d = _DTW_DECIMATE
    a = _dtw_feats(synth, s_span)[s_span[0] : s_span[1] : d]
    b = _dtw_feats(rec, r_span)[r_span[0] : r_span[1] : d]
    if a.shape[0] < 2 or b.shape[0] < 2:
        raise AlignError("the speech is too short to align (under 20 ms)")
    target = max(b.shape[0] - int(_STRETCH_SHARE * b.shape[0]), 2)
    slack = open_ends(rec.energy_db, r_span, b.shape[0])
    stretched = _stretch(a, target)
    marks = pause_frames[s_span[0] : s_span[1] : d].astype(np.float64)[:, None]
    pauses = _stretch(marks, target)[:, 0] > 0.5
    cost = dtw.cosine_cost(stretched, b)
    path = dtw.dtw_path(cost, open_begin=slack[0], open_end=slack[1], pause_rows=pauses)
    scale = (target - 1) / max(a.shape[0] - 1, 1)
    local = (np.asarray(points) - s_span[0]) / d * scale
    mapped = dtw.path_map(path, np.clip(local, 0, target - 1)) * d + r_span[0]
    # The best any speech explains each frame: the text's own, or the cohort's (cohort.py),
    # and how close the text's path and each cohort sentence's come to it (match.py).
    sentences = _cohort(language)
    best = np.minimum(cost.min(axis=0), cohort.best_match(sentences, b))
    ratio = match.path_ratio(cost, path, best)
    impostors = match.impostor_ratios(list(sentences), b, target, slack, best, _stretch)
    return mapped, ratio, impostors


def _units(
    symbols: Sequence[str],
    starts: NDArray[np.float64],
    ends: NDArray[np.float64],
    word_last: set[int],
    n_frames: int,
) -> tuple[list[hmm.Segment], list[int]]:
    """The HMM units: a leading and a trailing pause, the speech phones, optional pauses
    after every word. Returns the units and, per unit, the synthetic phone index (-1 for an
    inserted pause)."""
    units = [hmm.Segment(PAUSE, 0, round(starts[0]), optional=True)]
    owner = [-1]
    for k, sym in enumerate(symbols):
        a, b = round(starts[k]), round(ends[k])
        if sym == PAUSE:
            units.append(hmm.Segment(PAUSE, a, b, optional=True))
            owner.append(k)
            continue
        units.append(hmm.Segment(sym, a, b))
        owner.append(k)
        nxt = symbols[k + 1] if k + 1 < len(symbols) else None
        if k in word_last and nxt is not None and nxt != PAUSE:
            units.append(hmm.Segment(PAUSE, b, b, optional=True))
            owner.append(-1)
    units.append(hmm.Segment(PAUSE, round(ends[-1]), n_frames, optional=True))
    owner.append(-1)
    return units, owner


def align(
    audio: NDArray[np.floating],
    rate: int,
    text: str,
    language: str = "cs",
    source: str = "audio",
    rounds: int = hmm.ROUNDS,
) -> Alignment:
    """Label ``audio`` (n,) sampled at ``rate`` Hz with the phones and words of ``text``.

    ``rounds`` of Viterbi re-estimation refine the DTW boundaries (0: DTW only). A recording
    longer than :data:`PIECE_S` is aligned in chunks of a few sentences
    (:func:`synthesis.align.chunks.align_long`), up to :data:`MAX_AUDIO_S`.

    Raises :class:`AlignError` for input that cannot be aligned (no speech, empty or too long
    audio, unspeakable text, text in another language than ``language``).
    """
    x = check_audio(audio, rate, source)
    cleaned = check_text(text, language, f"the text for {source}")
    duration = x.shape[0] / rate
    if duration > PIECE_S:
        from synthesis.align.chunks import align_long

        phones, words, score = align_long(x, rate, cleaned, language, source, rounds)
    else:
        phones, words, score = align_piece(x, rate, cleaned, language, source, rounds)
    warnings = _warnings(phones, words, source, score)
    return Alignment(tuple(phones), tuple(words), duration, tuple(warnings), source, score)


def align_piece(
    x: NDArray[np.floating],
    rate: int,
    cleaned: str,
    language: str,
    source: str,
    rounds: int = hmm.ROUNDS,
) -> tuple[list[Phone], list[AlignedWord], float]:
    """Phones (contiguous over the audio), words and the match score
    (:func:`synthesis.align.match.z_score`) of one piece of at most :data:`PIECE_S`:
    ``cleaned`` is checked text (:func:`check_text`)."""
    backend = EspeakBackend()
    try:
        raw = backend.synthesize(cleaned, language)
        phones, event_phone = event_phones(raw.events, raw.audio.shape[0], raw.sample_rate)
    except FrontendError as exc:
        raise AlignError(f"the text for {source}: {exc}") from None
    words = text_words(
        cleaned, phones, event_phone, raw.words, lambda tok: _phone_count(tok, language)
    )
    speech = [i for i, p in enumerate(phones) if p.symbol != PAUSE]
    if not speech or not words:
        raise AlignError(f"the text for {source} has nothing espeak-ng speaks")
    rec = features(x, rate)
    r_span = speech_span(rec.energy_db)
    if r_span is None:
        raise AlignError(
            f"no speech in {source}: its level never rises 20 dB above its own noise floor "
            f"(peak {20 * np.log10(np.abs(x).max() + 1e-12):.0f} dBFS); check the recording"
        )
    synth = features(raw.audio.astype(np.float64) / 32768.0, raw.sample_rate)
    first, last = speech[0], speech[-1]
    inner = phones[first : last + 1]
    s_span = (round(inner[0].start / HOP_S), round(inner[-1].end / HOP_S))
    s_span = (
        min(s_span[0], synth.n_frames - 2),
        min(max(s_span[1], s_span[0] + 2), synth.n_frames),
    )
    edges = np.array([p.start / HOP_S for p in inner] + [inner[-1].end / HOP_S])
    pause_frames = np.zeros(synth.n_frames, dtype=bool)
    for p in inner:
        if p.symbol == PAUSE:
            pause_frames[round(p.start / HOP_S) : round(p.end / HOP_S)] = True
    mapped, ratio, impostors = _warp(synth, rec, s_span, r_span, edges, pause_frames, language)
    symbols = [
        _canonical(p.symbol, f"the text for {source}") if p.symbol != PAUSE else PAUSE
        for p in inner
    ]
    word_last = {w.last - first for w in words}
    units, owner = _units(symbols, mapped[:-1], mapped[1:], word_last, rec.n_frames)
    feats = rec.matrix(True, r_span)
    bounds, _ = hmm.refine(feats, units, rounds=rounds, window_frames=round(hmm.WINDOW_S / HOP_S))
    bounds = _speech_edges(bounds, rec.energy_db)
    duration = x.shape[0] / rate
    times = np.clip((bounds - 0.5) * HOP_S, 0.0, duration)
    times[0], times[-1] = 0.0, duration
    out_phones = _phones(units, times)
    aligned_words = []
    for w in words:
        a = owner.index(w.first - first)
        b = owner.index(w.last - first)
        lo = (int(bounds[a]) - r_span[0]) // _DTW_DECIMATE
        hi = -(-(int(bounds[b + 1]) - r_span[0]) // _DTW_DECIMATE)
        cols = slice(max(lo, 0), max(hi, lo + 1, 0))
        confidence = match.word_confidence(ratio[cols], impostors[:, cols])
        aligned_words.append(AlignedWord(w.text, float(times[a]), float(times[b + 1]), confidence))
    return out_phones, aligned_words, match.z_score(ratio, impostors)


EDGE_DB = 10.0
"""A frame this far above the recording's noise floor is still speech at the utterance edges."""
EDGE_REACH_S = 0.3
EDGE_GAP_S = 0.04


def _speech_edges(bounds: NDArray[np.int64], energy_db: NDArray[np.float64]) -> NDArray[np.int64]:
    """``bounds`` with the start of the first speech unit and the end of the last moved out
    to where the speech's energy begins and ends (within :data:`EDGE_REACH_S`).

    The pause models are trained on the recording's own silence, which a final fricative or
    stop release resembles more than any phone does (it is quiet), so Viterbi tends to end
    the last word early and start the first late; the energy says where sound is. Frames
    :data:`EDGE_DB` above the floor (the 5th percentile) count as sound, across gaps up to
    :data:`EDGE_GAP_S` (a stop's closure before its release)."""
    out = bounds.copy()
    n = energy_db.shape[0]
    if len(out) < 4:
        return out
    active = energy_db > np.percentile(energy_db, 5) + EDGE_DB
    reach, gap = round(EDGE_REACH_S / HOP_S), round(EDGE_GAP_S / HOP_S)

    def extent(start: int, step: int, limit: int) -> int:
        """The last active frame reached from ``start`` stepping by ``step`` over gaps."""
        best, quiet, k = start, 0, start
        while 0 <= k + step < n and abs(k + step - start) <= reach and k + step != limit:
            k += step
            if active[k]:
                best, quiet = k, 0
            else:
                quiet += 1
                if quiet > gap:
                    break
        return best

    end = int(out[-2])
    if end > 0:
        out[-2] = min(extent(end - 1, 1, int(out[-1])) + 1, int(out[-1]))
    start = int(out[1])
    if start < n:
        out[1] = max(extent(start, -1, -1), int(out[0]))
    return out


def _phones(units: Sequence[hmm.Segment], times: NDArray[np.float64]) -> list[Phone]:
    """Contiguous phones from the units' times: empty units dropped, pauses merged, short
    pauses given to the phone before (or after) them."""
    raw: list[tuple[str, float, float]] = []
    for u, unit in enumerate(units):
        a, b = float(times[u]), float(times[u + 1])
        if b <= a:
            continue
        if raw and unit.symbol == PAUSE and raw[-1][0] == PAUSE:
            raw[-1] = (PAUSE, raw[-1][1], b)
        else:
            raw.append((unit.symbol, a, b))
    merged: list[tuple[str, float, float]] = []
    for i, (sym, a, b) in enumerate(raw):
        inner = 0 < i < len(raw) - 1
        if sym == PAUSE and inner and b - a < MIN_PAUSE_S and merged:
            merged[-1] = (merged[-1][0], merged[-1][1], b)
            continue
        merged.append((sym, a, b))
    return [Phone(s, a, b) for s, a, b in merged]


def mismatch_message(source: str, score: float) -> str:
    """The one line that says a recording does not say its text (the rule of
    :data:`synthesis.align.match.MATCH_Z_MIN`)."""
    return (
        f"{source}: the audio does not match the text (match score {score:.2f}, below the "
        f"{match.MATCH_Z_MIN:g} every right transcript measured here reached); check the text"
    )


def _warnings(
    phones: Sequence[Phone], words: Sequence[AlignedWord], source: str, score: float
) -> list[str]:
    out = []
    speech = [p for p in phones if p.symbol != PAUSE]
    if speech:
        lo, hi = speech[0].start, speech[-1].end
        for p in phones:
            if p.symbol == PAUSE and p.start >= lo and p.end <= hi and p.duration >= LONG_SILENCE_S:
                before = [w.text for w in words if w.end <= p.start + 1e-9]
                after = [w.text for w in words if w.start >= p.end - 1e-9]
                between = f" between {before[-1]!r} and {after[0]!r}" if before and after else ""
                out.append(
                    f"{source}: long silence of {p.duration:.2f} s at {p.start:.2f}-{p.end:.2f} s"
                    f"{between}; check that the text has nothing missing there"
                )
    low = [w for w in words if (w.confidence or 0.0) < LOW_CONFIDENCE]
    if score < match.MATCH_Z_MIN:
        out.append(mismatch_message(source, score))
    elif low:
        shown = ", ".join(
            f"{w.text!r} at {w.start:.2f} s ({w.confidence:.2f})"
            for w in low[:5]
            if w.confidence is not None
        )
        out.append(f"{source}: doubtful words: {shown}")
    return out


def align_file(wav: str | Path, text: str, language: str = "cs") -> Alignment:
    """:func:`align` on a WAV file, with one-line errors for a missing or unreadable file."""
    from synthesis.frontend.audio import read_wav

    p = Path(wav)
    if not p.is_file():
        raise AlignError(f"audio file {p} does not exist")
    if p.stat().st_size == 0:
        raise AlignError(f"audio file {p} is empty (0 bytes); record it again")
    try:
        audio, rate = read_wav(p, max_seconds=MAX_AUDIO_S, what="the aligner")
    except FrontendError as exc:
        raise AlignError(str(exc)) from None
    return align(audio, rate, text, language, source=str(p))
