"""The cohort: espeak-ng speech of other sentences, against which an alignment's match is judged.

A word's confidence asks how well the synthetic speech of *its own text* explains the
recording's frames where the alignment put it, against how well *any* speech of the language
explains them: for each recording frame, the best cosine distance to any frame of the cohort
(or of the text's own speech) over the distance along the alignment's path. A right
transcript comes near the best (ratio near 1: the sounds are the ones the text has, in its
order); a wrong one has to map the recording's sounds onto the wrong sounds (ratio well below
1), while a cohort of phonetically varied sentences still holds good matches for every frame.
Normalizing by a cohort is the usual way to make a match score speaker-independent (the
"cohort normalization" of speaker verification).

The cohort texts are data: for Czech, sentences covering its vowels and consonant classes;
for English, Harvard sentences (IEEE Recommended Practice for Speech Quality Measurements,
1969, lists 3 and 4; the recordings the aligner is scored on read lists 1 and 2). Other
languages have none, and their words are judged against the text's own speech only.
"""

from __future__ import annotations

from functools import cache

import numpy as np
from numpy.typing import NDArray

from synthesis.align.features import Features, features
from synthesis.frontend.base import FrontendError
from synthesis.frontend.espeak import EspeakBackend

COHORT_TEXTS: dict[str, tuple[str, ...]] = {
    "cs": (
        "Příliš žluťoučký kůň úpěl ďábelské ódy.",
        "Ve čtvrtek ráno jsme šli s dědečkem na houby.",
        "Učitelka vyprávěla dětem pohádku o drakovi.",
        "V obchodě prodávají chléb, mléko, sýr a ovoce.",
        "Myš utekla před kočkou do díry pod schody.",
        "Řeka se vylila z břehů a zatopila louky.",
    ),
    "en": (
        "The small pup gnawed a hole in the sock.",
        "The fish twisted and turned on the bent hook.",
        "Press the pants and sew a button on the vest.",
        "The swan dive was far short of perfect.",
        "The beauty of the view stunned the young boy.",
        "Two blue fish swam in the tank.",
        "Her purse was full of useless trash.",
        "The colt reared and threw the tall rider.",
    ),
}
"""Cohort sentences per language (the base of an espeak-ng voice name: ``en-us`` is ``en``)."""

_COLUMNS = 2048  # recording frames compared at a time, so memory stays a few MB per block


def _base(language: str) -> str:
    return language.split("-", 1)[0].lower()


@cache
def _cohort_speech(language: str) -> tuple[Features, ...]:
    """Features of espeak-ng's speech of each cohort sentence (cached per language)."""
    out = []
    backend = EspeakBackend()
    for text in COHORT_TEXTS.get(_base(language), ()):
        try:
            raw = backend.synthesize(text, language)
        except FrontendError:
            return ()
        out.append(features(raw.audio.astype(np.float64) / 32768.0, raw.sample_rate))
    return tuple(out)


def has_cohort(language: str) -> bool:
    """Whether ``language`` has cohort sentences."""
    return _base(language) in COHORT_TEXTS


def cohort_frames(
    language: str, to_matrix: object, decimate: int
) -> tuple[NDArray[np.float64], ...]:
    """Each cohort sentence's frames (k_i, d) as ``to_matrix(features, span)`` gives them
    (the aligner's DTW features, each sentence normalized over itself), every
    ``decimate``-th frame, speech only (frames within 30 dB of the sentence's loudest)."""
    rows = []
    for f in _cohort_speech(language):
        idx = np.flatnonzero(f.energy_db > f.energy_db.max() - 30.0)
        span = (int(idx[0]), int(idx[-1]) + 1) if idx.size else (0, f.n_frames)
        m = to_matrix(f, span)  # type: ignore[operator]
        rows.append(np.asarray(m)[span[0] : span[1] : decimate])
    return tuple(rows)


def best_match(
    sentences: tuple[NDArray[np.float64], ...], frames: NDArray[np.float64]
) -> NDArray[np.float64]:
    """For each row of ``frames`` (m, d), the smallest cosine distance to any frame of the
    cohort ``sentences`` (each (k_i, d)); shape (m,). Infinite where the cohort is empty."""
    if not sentences:
        return np.full(frames.shape[0], np.inf)
    cohort = np.vstack(sentences)
    cn = cohort / (np.linalg.norm(cohort, axis=1, keepdims=True) + 1e-12)
    fn = frames / (np.linalg.norm(frames, axis=1, keepdims=True) + 1e-12)
    out = np.empty(frames.shape[0])
    for a in range(0, frames.shape[0], _COLUMNS):
        sims = cn @ fn[a : a + _COLUMNS].T
        out[a : a + _COLUMNS] = np.clip(1.0 - sims.max(axis=0), 0.0, 2.0)
    return out
