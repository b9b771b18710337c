"""Align a recording to its text: phones and words with times, per-word confidence, warnings.

>>> from synthesis.align import align_file, write_alignment
>>> result = align_file("take1.wav", "Dobrý den, jak se máte?", language="cs")
>>> write_alignment(result, "take1.TextGrid")      # tiers 'phones' and 'words'

The method (:mod:`synthesis.align.aligner`): espeak-ng speaks the text with exact phone times,
DTW on MFCCs warps that synthetic speech onto the recording, and Viterbi training of small
per-phone HMMs on the recording refines the boundaries; each word's confidence and the
wrong-transcript rule compare the text's match with that of other sentences
(:mod:`synthesis.align.match`). Recordings over a minute are aligned in chunks
(:mod:`synthesis.align.chunks`). :func:`speech_utterance` turns a recording and its text into
an :class:`~synthesis.types.Utterance` (:mod:`synthesis.align.speech`). Alignment is
front-end work: this package imports nothing of ``face`` or ``controller``.
"""

from synthesis.align.aligner import (
    MAX_AUDIO_S,
    AlignedWord,
    AlignError,
    Alignment,
    align,
    align_file,
    check_text,
)
from synthesis.align.io import read_words, write_alignment
from synthesis.align.speech import TranscriptMismatch, align_speech, speech_utterance

__all__ = [
    "MAX_AUDIO_S",
    "AlignError",
    "AlignedWord",
    "Alignment",
    "TranscriptMismatch",
    "align",
    "align_file",
    "align_speech",
    "check_text",
    "read_words",
    "speech_utterance",
    "write_alignment",
]
