"""Checks of command-line input, made before the bus is touched or anything is rendered.

Each raises ``ValueError`` with one line that names the input and the fix (the CLI turns it
into exit status 2). Limits are the stated ones of :mod:`talkinghead.limits`.
"""

from __future__ import annotations

import math
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from synthesis.types import EXPRESSIONS, PARAMETERS, Trajectory
from talkinghead.limits import FPS_RANGE, MAX_DURATION_S, MAX_FRAMES, MAX_SAY_CHARS
from talkinghead.stages.producer import chunks, iter_sentences, speakable

SPOKEN_S_PER_PHONE = 0.07
SPOKEN_S_PER_BREAK = 0.18
"""The estimate of :attr:`Reading.spoken_s`: seconds per phone and per punctuation pause,
fitted to espeak-ng's ``cs`` voice on this project's test texts (prose, digits, letters,
abbreviations); the real duration was 0.73 to 1.18 times the estimate
(``tests/talkinghead/test_speakable.py`` checks a spread of that size)."""

_BREAK = re.compile(r"[,;:.!?…]")


@dataclass(frozen=True)
class Reading:
    """What espeak-ng's transcription (no audio) finds in a text: ``phones`` it would speak,
    ``breaks`` (punctuation pauses), and the first phone the inventory lacks with the piece
    of text it is in (``unknown``), if any."""

    phones: int = 0
    breaks: int = 0
    unknown: tuple[str, str] | None = None

    @property
    def spoken_s(self) -> float:
        """About how long the text takes to say (see :data:`SPOKEN_S_PER_PHONE`)."""
        return SPOKEN_S_PER_PHONE * self.phones + SPOKEN_S_PER_BREAK * self.breaks


def read_text(text: str, language: str) -> Reading:
    """espeak-ng's transcription of ``text`` piece by piece, as the producer speaks it (the
    pieces with no letter or digit skipped). Fast: about 2 ms per 1000 characters."""
    from synthesis import inventory
    from synthesis.frontend.base import NothingToSay
    from synthesis.frontend.espeak import EspeakBackend

    backend = EspeakBackend()
    phones = breaks = 0
    unknown: tuple[str, str] | None = None
    for sentence in iter_sentences(text):
        for piece in chunks(sentence):
            if not speakable(piece):
                continue
            try:
                words = backend.text_to_phonemes(piece, language)
            except NothingToSay:
                continue
            names = [n for w in words for n in w]
            phones += len(names)
            breaks += len(_BREAK.findall(piece)) if names else 0
            if unknown is None:
                bad = [n for n in names if not inventory.is_known(inventory.canonical(n))]
                if bad:
                    unknown = (bad[0], piece)
    return Reading(phones, breaks, unknown)


def _not_unicode(text: str, what: str) -> str | None:
    """A message naming the first lone surrogate of ``text`` (bytes that were not UTF-8, as
    Python decodes them from a command line, or a broken ``\\ud800`` escape in JSON)."""
    for i, ch in enumerate(text):
        code = ord(ch)
        if 0xDC80 <= code <= 0xDCFF:
            return (
                f"{what} is not UTF-8: byte {code - 0xDC00:#04x} at character {i} is not "
                "text; convert it to UTF-8 (e.g. iconv -f ISO-8859-2 -t UTF-8) or set a "
                "UTF-8 locale"
            )
        if 0xD800 <= code <= 0xDFFF:
            return (
                f"{what} holds a lone surrogate U+{code:04X} at character {i}, which is not "
                "text; send valid Unicode (UTF-8)"
            )
    return None


def check_text(text: str, what: str = "TEXT", language: str | None = None) -> Reading | None:
    """Refuse text that is empty, over ``MAX_SAY_CHARS``, not valid Unicode or has nothing
    speakable: no letter or digit, or (with ``language``) nothing espeak-ng's voice speaks
    (digits it has no words for), or a phone the inventory lacks (another voice's own
    sounds). The one rule of ``say`` and ``POST /say``; with ``language`` it returns the
    :class:`Reading`."""
    if not text.strip():
        raise ValueError(f"{what} is empty; give something to say, e.g. 'Dobrý den'")
    if len(text) > MAX_SAY_CHARS:
        raise ValueError(
            f"{what} has {len(text)} characters, over the limit of {MAX_SAY_CHARS}; "
            "split it into several runs"
        )
    broken = _not_unicode(text, what)
    if broken is not None:
        raise ValueError(broken)
    if not speakable(text):
        raise ValueError(
            f"{what} has nothing speakable (no letters or digits; emoji and symbols are "
            "skipped); give words to say"
        )
    if language is None:
        return None
    reading = read_text(text, language)
    if reading.phones == 0:
        raise ValueError(
            f"{what} has nothing speakable: espeak-ng's {language!r} voice finds no word in "
            "it (digits or letters it cannot read); give words to say"
        )
    if reading.unknown is not None:
        phone, piece = reading.unknown
        raise ValueError(
            f"{what}: espeak-ng's {language!r} voice speaks {piece[:40]!r} with the phone "
            f"{phone!r}, which the phone inventory (Czech and English) lacks; use the language "
            "cs or en, or other words"
        )
    return reading


def check_language(language: str, backend: str = "espeak") -> None:
    """Refuse a language the front end has no voice for (the message lists the ones it has)."""
    from synthesis.frontend import get_backend

    get_backend(backend).check_language(language)


def check_output(path: Path | None, flag: str, suffixes: tuple[str, ...]) -> None:
    """Refuse an output path that has the wrong extension, is a directory or a device, or
    lies in a directory that does not exist or cannot be written."""
    if path is None:
        return
    if path.is_dir():
        raise ValueError(
            f"{flag} {path} is a directory; give a file name, e.g. {path / ('out' + suffixes[0])}"
        )
    if path.suffix.lower() not in suffixes:
        raise ValueError(f"{flag} {path}: use a file name ending in {' or '.join(suffixes)}")
    if path.exists() and not path.is_file():
        raise ValueError(f"{flag} {path} exists and is not a regular file; pick another path")
    parent = path.parent
    if not parent.is_dir():
        raise ValueError(
            f"{flag} {path}: directory {parent} does not exist; create it or pick another path"
        )
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"{flag} {path}: directory {parent} is not writable; pick another path")


def check_fps(fps: float, flag: str = "--fps") -> float:
    """``fps`` if finite and within ``FPS_RANGE``."""
    low, high = FPS_RANGE
    if not (math.isfinite(fps) and low <= fps <= high):
        raise ValueError(f"{flag} {fps:g}: frames per second must be in [{low:g}, {high:g}]")
    return fps


def check_frames(duration: float, fps: float, what: str) -> int:
    """The frame count of ``duration`` seconds at ``fps``, refused over ``MAX_FRAMES``."""
    frames = math.floor(duration * fps + 1e-9) + 1
    if frames > MAX_FRAMES:
        raise ValueError(
            f"{what} lasts {duration:.6g} s: {frames} frames at {fps:g} fps, over the limit of "
            f"{MAX_FRAMES}; lower the fps or shorten the input"
        )
    return frames


def unplayable_columns(names: tuple[str, ...]) -> list[str]:
    """The columns of ``names`` that are neither a parameter nor an expression (nothing
    plays them: e.g. ``capture``'s ``match_score``, or a misspelt parameter)."""
    return [n for n in names if n not in PARAMETERS and n not in EXPRESSIONS]


def read_trajectory(path: Path, flag: str = "--trajectory", *, complete: bool = True) -> Trajectory:
    """Read a trajectory CSV that can be played: every standard parameter present (with
    ``complete``; otherwise at least one), at most ``MAX_DURATION_S`` long.

    Columns that are neither a parameter nor an expression (``capture`` writes a
    ``match_score`` beside the parameters) are left out, with a note on stderr naming them.
    """
    traj = Trajectory.from_csv(path)
    other = unplayable_columns(traj.names)
    known = [n for n in traj.names if n not in other]
    if other and known:
        print(
            f"note: {flag} {path}: column {', '.join(other)} is not a parameter of the head "
            f"(known: {', '.join(PARAMETERS + EXPRESSIONS)}); it is not played",
            file=sys.stderr,
        )
        traj = traj.select(known)
    missing = [n for n in PARAMETERS if n not in traj.names]
    if (complete and missing) or len(missing) == len(PARAMETERS):
        raise ValueError(
            f"{flag} {path}: no column {', '.join(missing)}; the header must be "
            f"t,{','.join(PARAMETERS)}"
        )
    if traj.duration > MAX_DURATION_S:
        raise ValueError(
            f"{flag} {path} lasts {traj.duration:.6g} s, over the limit of {MAX_DURATION_S:g} s"
        )
    return traj
