"""Scoring an alignment against a reference labelling, and the letter-count baseline.

Used by the tests and ``benchmarks/bench_align.py`` on the Haskins recordings (their AUDIO
with the corpus's own WORDS and PHONES) and on time-stretched espeak-ng speech.
"""

from __future__ import annotations

import difflib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from synthesis.align.words import tokens
from synthesis.types import PAUSE, Phone


@dataclass(frozen=True)
class Reference:
    """A recording with its own labelling: audio, text, words and phones (IPA)."""

    audio: NDArray[np.float32]
    sample_rate: int
    text: str
    words: tuple[tuple[str, float, float], ...]
    phones: tuple[Phone, ...]


def haskins_reference(path: str | Path) -> Reference:
    """AUDIO, SENTENCE, WORDS and PHONES (ARPAbet mapped to IPA) of a Haskins MVIEW file."""
    from synthesis.corpora.haskins import load_haskins

    recs, _ = load_haskins(path)
    utt = recs[0].utterance
    from scipy.io import loadmat

    mat = loadmat(str(path), squeeze_me=True, struct_as_record=False)
    (array,) = [v for k, v in mat.items() if not k.startswith("__")]
    audio_el = next(e for e in np.atleast_1d(array) if str(e.NAME).upper() == "AUDIO")
    words = tuple(
        (str(w.LABEL), float(w.OFFS[0]), float(w.OFFS[1]))
        for w in np.atleast_1d(audio_el.WORDS)
        if str(w.LABEL).strip().lower() not in ("sp", "sil", "")
    )
    assert utt.audio is not None
    return Reference(utt.audio, utt.sample_rate, utt.text, words, utt.phones)


def word_boundary_errors(
    predicted: Sequence[tuple[str, float, float]], reference: Sequence[tuple[str, float, float]]
) -> NDArray[np.float64]:
    """Signed errors (seconds) of every word's start and end, words paired in order.

    Shape (2 * k,) for k words; raises ``ValueError`` when the word counts differ."""
    if len(predicted) != len(reference):
        raise ValueError(f"{len(predicted)} predicted words against {len(reference)} reference")
    out = []
    for (_, ps, pe), (_, rs, re) in zip(predicted, reference, strict=True):
        out += [ps - rs, pe - re]
    return np.array(out)


def phone_boundary_errors(
    predicted: Sequence[Phone], reference: Sequence[Phone]
) -> NDArray[np.float64]:
    """Signed start-time errors (seconds) of the speech phones paired between the two
    sequences: phones the symbol sequences share (difflib matching), plus one-to-one
    substitutions (e.g. espeak's English ``ɔ`` for the corpus's ``ɑ``)."""
    p = [x for x in predicted if x.symbol != PAUSE]
    r = [x for x in reference if x.symbol != PAUSE]
    ops = difflib.SequenceMatcher(
        a=[x.symbol for x in p], b=[x.symbol for x in r], autojunk=False
    ).get_opcodes()
    out = []
    for op, i0, i1, j0, j1 in ops:
        if op == "equal" or (op == "replace" and i1 - i0 == j1 - j0):
            out += [
                p[i].start - r[j].start for i, j in zip(range(i0, i1), range(j0, j1), strict=True)
            ]
    return np.array(out)


def letter_count_words(text: str, start: float, end: float) -> list[tuple[str, float, float]]:
    """The baseline: the words of ``text`` spread over [start, end] by their letter counts."""
    toks = [w for _, _, w in tokens(text)]
    counts = np.array([len(w) for w in toks], dtype=np.float64)
    edges = start + np.concatenate(([0.0], np.cumsum(counts))) / counts.sum() * (end - start)
    return [(w, float(a), float(b)) for w, a, b in zip(toks, edges[:-1], edges[1:], strict=True)]


def summary(errors: NDArray[np.float64], within: float = 0.060) -> dict[str, float]:
    """Median and mean absolute error (ms) and the share within ``within`` seconds."""
    e = np.abs(np.asarray(errors, dtype=np.float64))
    return {
        "n": int(e.size),
        "median_ms": round(float(np.median(e)) * 1000, 1),
        "mean_ms": round(float(np.mean(e)) * 1000, 1),
        f"within_{round(within * 1000)}ms": round(float(np.mean(e <= within + 1e-9)), 3),
    }
