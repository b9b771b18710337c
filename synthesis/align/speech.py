"""A recorded voice and its text as an :class:`~synthesis.types.Utterance`: the phones aligned
to the recording, the recording's own audio, per-phone energy and the words with their
alignment confidence. This is what ``--speech VOICE.wav`` builds on.

>>> from synthesis.align.speech import speech_utterance
>>> utt = speech_utterance("take1.wav", "Dobrý den, jak se máte?")   # any WAV kind, any rate
>>> [(w.text, round(w.confidence, 2)) for w in utt.words]

A text that the recording does not say (by the measured rule of
:data:`synthesis.align.match.MATCH_Z_MIN`) raises :class:`TranscriptMismatch`, which carries
the alignment; ``check=False`` returns the utterance anyway (the alignment's ``warnings`` say
why it is doubtful, :func:`align_speech` gives both).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from synthesis.align.aligner import (
    MAX_AUDIO_S,
    AlignError,
    Alignment,
    align,
    mismatch_message,
)
from synthesis.frontend.audio import phone_energy, read_wav
from synthesis.frontend.base import FrontendError
from synthesis.types import Utterance


class TranscriptMismatch(AlignError):
    """The recording does not say the text; ``alignment`` is what the aligner made of it."""

    def __init__(self, message: str, alignment: Alignment) -> None:
        super().__init__(message)
        self.alignment = alignment


def _load(
    speech: str | Path | NDArray[np.floating], rate: int | None, source: str | None = None
) -> tuple[NDArray[np.float32], int, str]:
    if isinstance(speech, str | Path):
        p = Path(speech)
        if not p.is_file():
            raise AlignError(f"speech file {p} does not exist; give a WAV recording")
        if rate is not None:
            raise AlignError(f"speech file {p}: the rate comes from the file; give no rate")
        try:
            audio, file_rate = read_wav(p, max_seconds=MAX_AUDIO_S, what="the aligner")
        except FrontendError as exc:
            raise AlignError(str(exc)) from None
        return audio, file_rate, str(p)
    if rate is None or int(rate) <= 0:
        raise AlignError(f"speech samples need their sample rate in Hz, got {rate!r}")
    audio = np.asarray(speech, dtype=np.float32)
    return audio, int(rate), source or "speech"


def align_speech(
    speech: str | Path | NDArray[np.floating],
    text: str,
    language: str = "cs",
    rate: int | None = None,
    check: bool = True,
    source: str | None = None,
) -> tuple[Utterance, Alignment]:
    """The utterance of a recording ``speech`` (a WAV path, or samples (n,) at ``rate`` Hz)
    saying ``text``, and the alignment behind it; ``source`` names samples in messages.

    Raises :class:`AlignError` for input the aligner cannot take (one line naming it), and
    :class:`TranscriptMismatch` when ``check`` and the recording does not say the text.
    """
    audio, sample_rate, source = _load(speech, rate, source)
    result = align(audio, sample_rate, text, language, source=source)
    if check and not result.matches:
        raise TranscriptMismatch(mismatch_message(source, result.match), result)
    utterance = Utterance(
        text=text,
        language=language,
        phones=result.phones,
        audio=audio,
        sample_rate=sample_rate,
        energy=phone_energy(audio, result.phones, sample_rate),
        words=tuple(w for w in result.words if w.end > w.start),
    )
    return utterance, result


def speech_utterance(
    speech: str | Path | NDArray[np.floating],
    text: str,
    language: str = "cs",
    rate: int | None = None,
    check: bool = True,
) -> Utterance:
    """:func:`align_speech`'s utterance alone."""
    return align_speech(speech, text, language, rate, check)[0]
