"""``--speech VOICE.wav``: a recorded voice (or any TTS's WAV) and its text, as what ``say``,
``trajectory``, ``render`` and ``phones`` play.

The voice is aligned to its text by the project's aligner (:mod:`synthesis.align`), the
articulation follows the aligned phones, and the recording's own samples are the audio that
plays (sound card, ``--audio``, the MP4). A text the recording does not say is refused by the
aligner's measured rule (:data:`synthesis.align.match.MATCH_Z_MIN`), before anything moves.

The text comes from ``--text T``, ``--text-file F``, or ``NAME.txt`` beside ``NAME.wav``.
Everything that can be wrong with the input (no such file, not a WAV, empty, over
:data:`~talkinghead.limits.MAX_SPEECH_S`, no speech, a wrong text) is a ``ValueError`` with
one line naming it, which the command line turns into exit status 2.

The articulation is the default text model (``cohen-massaro``) on the aligned phones: the
audio-informed model (``--model cohen-massaro-audio``) is offered, not chosen, because on
held-out recordings it did not beat text-only on lip opening (the model card's section on it;
``benchmarks/bench_speech_real.py``).
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from synthesis.inputs import problem, read_text
from synthesis.types import Trajectory, Utterance
from talkinghead.limits import MAX_SAY_CHARS, MAX_SPEECH_S

TEXT_SUFFIX = ".txt"
"""The transcript beside a recording: ``take.wav`` -> ``take.txt``."""


@dataclass(frozen=True, eq=False)
class Voice:
    """A recording aligned to its text: ``utterance`` (aligned phones, the recording's audio,
    the words with their confidence) and ``match`` (the wrong-transcript rule's score)."""

    path: Path
    utterance: Utterance
    match: float
    warnings: tuple[str, ...] = ()

    def report(self) -> dict[str, Any]:
        """The report's ``speech`` block: the file, the match score against its threshold,
        and every word with its time and confidence."""
        from synthesis.align.match import MATCH_Z_MIN

        utt = self.utterance
        words = [
            {
                "text": w.text,
                "start": round(w.start, 3),
                "end": round(w.end, 3),
                "confidence": None if w.confidence is None else round(w.confidence, 3),
            }
            for w in utt.words
        ]
        known = [float(w.confidence) for w in utt.words if w.confidence is not None]
        return {
            "file": str(self.path),
            "text": utt.text,
            "language": utt.language,
            "duration_s": round(utt.duration, 3),
            "sample_rate": utt.sample_rate,
            "match_score": round(self.match, 3),
            "match_threshold": MATCH_Z_MIN,
            "mean_confidence": round(sum(known) / len(known), 3) if known else None,
            "words": words,
            "warnings": list(self.warnings),
        }


def transcript(wav: Path, text: str | None = None, text_file: Path | None = None) -> str:
    """The text of the recording ``wav``: ``text``, or the UTF-8 file ``text_file``, or the
    ``.txt`` beside ``wav``; ``ValueError`` naming what is missing or unreadable."""
    if text is not None and text_file is not None:
        raise ValueError("give the text of --speech as --text T or --text-file F, not both")
    if text is not None:
        return text
    if text_file is not None:
        return read_text_file(text_file).strip()
    source = wav.with_suffix(TEXT_SUFFIX)
    if problem(source) is not None:
        raise ValueError(
            f"--speech {wav} needs its text: give --text T or --text-file F, or put it in "
            f"{source} (UTF-8)"
        )
    said = read_text_file(source)
    return said.strip()


def read_text_file(path: Path) -> str:
    """The text of ``path`` (``-``: stdin), refused past ``MAX_SAY_CHARS`` without reading on.

    A path that is not a regular file (a FIFO, a device) is refused without waiting on it;
    stdin is read as it comes."""
    try:
        if str(path) == "-":
            text = sys.stdin.read(MAX_SAY_CHARS + 1)
        else:
            text = read_text(path, MAX_SAY_CHARS)
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"--text-file {path} is not UTF-8 text (offset {exc.start}); save it as UTF-8"
        ) from None
    except OSError as exc:
        raise ValueError(f"--text-file {path}: {exc.strerror}") from None
    if len(text) > MAX_SAY_CHARS:
        raise ValueError(
            f"--text-file {path} has more than {MAX_SAY_CHARS} characters, the limit; "
            "split it into several runs"
        )
    return text


class VoiceMismatch(ValueError):
    """A text the recording does not say: the message, and ``match``, the score that fell
    below :data:`synthesis.align.match.MATCH_Z_MIN`."""

    def __init__(self, message: str, match: float) -> None:
        super().__init__(message)
        self.match = match

    def __reduce__(self) -> tuple[Any, ...]:
        # Whole across a process boundary (the service's body parser).
        return (VoiceMismatch, (str(self), self.match))


def load_voice(
    wav: str | Path,
    text: str,
    language: str = "cs",
    *,
    label: str | None = None,
    max_seconds: float = MAX_SPEECH_S,
    limit: str = "MAX_SPEECH_S",
) -> Voice:
    """``wav`` aligned to ``text`` (see the module docstring); ``ValueError`` with one line
    for a file that is not a readable, non-empty WAV within ``max_seconds`` (named
    ``limit``), a recording without speech, or a text it does not say
    (:class:`VoiceMismatch`). Messages name the file as ``label`` (default ``--speech PATH``;
    the service says ``field 'speech'``)."""
    from synthesis.align import AlignError, TranscriptMismatch, align_speech
    from synthesis.frontend.audio import read_wav
    from synthesis.frontend.base import FrontendError

    path = Path(wav)
    name = label or f"--speech {path}"

    def named(exc: Exception) -> str:  # the lower layers name the file by its path
        return str(exc).replace(str(path), name) if label else f"--speech: {exc}"

    why = problem(path)
    if why is not None:
        raise ValueError(f"{name} {why}; give a WAV recording")
    if path.stat().st_size == 0:
        raise ValueError(f"{name} is empty (0 bytes); give a WAV recording")
    if not text.strip():
        raise ValueError(f"the text of {name} is empty; give what the recording says")
    try:
        audio, rate = read_wav(
            path, max_seconds=max_seconds, what=limit if label else f"--speech ({limit})"
        )
    except FrontendError as exc:
        raise ValueError(named(exc)) from None
    if audio.shape[0] == 0:
        raise ValueError(f"{name} holds no samples; give a WAV recording")
    try:
        utterance, alignment = align_speech(audio, text, language, rate=rate, source=str(path))
    except TranscriptMismatch as exc:
        score = float(exc.alignment.match)
        raise VoiceMismatch(
            f"{name}: the recording does not say the text (match score "
            f"{score:.2f}, below the {_threshold():g} every right transcript "
            f"reached); check the text or the {'lang' if label else '--lang'}",
            score,
        ) from None
    except AlignError as exc:  # its message names the file
        raise ValueError(named(exc)) from None
    return Voice(path, utterance, float(alignment.match), tuple(alignment.warnings))


def _threshold() -> float:
    from synthesis.align.match import MATCH_Z_MIN

    return MATCH_Z_MIN


def voice_trajectory(model: Any, voice: Voice, fps: float) -> Trajectory:
    """``model``'s trajectory on the voice's aligned phones, at rest at its first and last
    instant (:func:`synthesis.pipeline.articulate`); the phones keep the recording's times."""
    from synthesis.pipeline import articulate

    return articulate(model, voice.utterance, fps=fps)


def without_audio(voice: Voice) -> Utterance:
    """The voice's utterance with its samples dropped (for what needs only the phones)."""
    return dataclasses.replace(voice.utterance, audio=None)


SPEECH_HELP = (
    "a recorded voice (any WAV) to play instead of synthesized speech: aligned to its text "
    "(--text, --text-file, or NAME.txt beside NAME.wav), the articulation follows its phones "
    "and its own audio plays; a text it does not say is refused"
)


def add_speech_arguments(parser: Any, text_file: bool = True) -> None:
    """``--speech VOICE.wav`` and ``--text T`` (and ``--text-file F`` unless the command has
    its own) on a subcommand's ``parser``."""
    parser.add_argument("--speech", type=Path, metavar="VOICE.wav", help=SPEECH_HELP)
    parser.add_argument(
        "--text",
        dest="text_option",
        metavar="T",
        help="the text (the same as TEXT); with --speech, what the recording says",
    )
    if text_file:
        parser.add_argument(
            "--text-file", type=Path, metavar="F", help="read the text from this UTF-8 file"
        )


def merged_text(args: Any) -> str | None:
    """TEXT or ``--text T`` (``ValueError`` if both are given)."""
    option = getattr(args, "text_option", None)
    if option is not None and args.text is not None:
        raise ValueError("give the text once: TEXT or --text T, not both")
    return option if option is not None else args.text


def voice_from_args(args: Any) -> Voice:
    """The ``--speech`` recording of a command's ``args``, aligned to its text (``--text``,
    TEXT, ``--text-file`` or ``NAME.txt``) in ``--lang``."""
    wav = Path(args.speech)
    why = problem(wav)
    if why is not None:  # before looking for its text
        raise ValueError(f"--speech {wav} {why}; give a WAV recording")
    said = transcript(wav, merged_text(args), getattr(args, "text_file", None))
    return load_voice(wav, said, args.lang)
