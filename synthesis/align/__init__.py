"""Align a recording to its text: phones and words with times, per-word confidence, warnings.

>>> from synthesis.align import align_file, write_alignment
>>> result = align_file("take1.wav", "Dobrý den, jak se máte?", language="cs")
>>> write_alignment(result, "take1.TextGrid")      # tiers 'phones' and 'words'

The method (:mod:`synthesis.align.aligner`): espeak-ng speaks the text with exact phone times,
DTW on MFCCs warps that synthetic speech onto the recording, and Viterbi training of small
per-phone HMMs on the recording refines the boundaries. Alignment is front-end work: this
package imports nothing of ``face`` or ``controller``.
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

__all__ = [
    "MAX_AUDIO_S",
    "AlignError",
    "AlignedWord",
    "Alignment",
    "align",
    "align_file",
    "check_text",
    "read_words",
    "write_alignment",
]
