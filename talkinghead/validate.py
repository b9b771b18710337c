"""Checks of command-line input, made before the bus is touched or anything is rendered.

Each raises ``ValueError`` with one line that names the input and the fix (the CLI turns it
into exit status 2). Limits are the stated ones of :mod:`talkinghead.limits`.
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

from synthesis.types import EXPRESSIONS, PARAMETERS, Trajectory
from talkinghead.limits import FPS_RANGE, MAX_DURATION_S, MAX_FRAMES, MAX_SAY_CHARS
from talkinghead.producer import speakable


def check_text(text: str, what: str = "TEXT") -> None:
    """Refuse text that is empty, over ``MAX_SAY_CHARS`` or has nothing speakable."""
    if not text.strip():
        raise ValueError(f"{what} is empty; give something to say, e.g. 'Dobrý den'")
    if len(text) > MAX_SAY_CHARS:
        raise ValueError(
            f"{what} has {len(text)} characters, over the limit of {MAX_SAY_CHARS}; "
            "split it into several runs"
        )
    if not speakable(text):
        raise ValueError(
            f"{what} has nothing speakable (no letters or digits; emoji and symbols are "
            "skipped); give words to say"
        )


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
