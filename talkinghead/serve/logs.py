"""What ``talkinghead serve`` logs, and at which level a user sees it.

Lines go to stderr, one event a line, with the time: ``2026-01-05 10:00:00,123 INFO
talkinghead.serve.access: 127.0.0.1:50412 POST /say 202 4.1 ms``.

| verbosity | what shows |
|---|---|
| ``-q`` (-1) | warnings and errors: late frames, bus faults, a servo lost or rebooted, 5xx |
| default (0) | also one line per request (``talkinghead.serve.access``) |
| ``-v`` (1) | also the service's and the libraries' progress (INFO), uvicorn's own lines |
| ``-vv`` (2) | debug |

:func:`configure` is the hook: ``serve`` calls it with the verbosity the command line gave,
from ``args.verbose`` (a flag or a count) and ``args.quiet`` where the parser has them.
:func:`note_lateness` is the warning for late frames, one line an episode.
"""

from __future__ import annotations

import argparse
import logging
from typing import Any

FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"

LATE_FRACTION = 0.01
"""An episode (an utterance, an idle chunk) whose late or skipped frames pass this fraction
of its frames is logged as a warning."""

log = logging.getLogger("talkinghead.serve")


def verbosity_of(args: argparse.Namespace) -> int:
    """-1 (quiet), 0, 1 or more from ``args.verbose`` (bool or count) and ``args.quiet``."""
    if getattr(args, "quiet", False):
        return -1
    return int(getattr(args, "verbose", 0) or 0)


def configure(verbosity: int) -> None:
    """Set up stderr logging for the service at ``verbosity`` (see the module docstring)."""
    root = logging.INFO if verbosity >= 1 else logging.WARNING
    if verbosity >= 2:
        root = logging.DEBUG
    logging.basicConfig(level=root, format=FORMAT, force=True)
    serve = logging.WARNING if verbosity < 0 else logging.INFO
    logging.getLogger("talkinghead.serve").setLevel(logging.DEBUG if verbosity >= 2 else serve)
    logging.getLogger("uvicorn").setLevel(logging.INFO if verbosity >= 1 else logging.WARNING)


def note_lateness(what: str, recording: Any) -> None:
    """Warn when ``recording`` (a player's) has late or skipped frames over
    :data:`LATE_FRACTION`: the machine could not keep the servo rate."""
    if recording is None:
        return
    frames = len(recording.times) + recording.skipped
    bad = recording.late + recording.skipped
    if frames and bad > LATE_FRACTION * frames:
        log.warning(
            "%s: %d of %d frames late or skipped (%d late, %d skipped); the machine is too "
            "busy for the servo rate (another program, a page rendering?)",
            what,
            bad,
            frames,
            recording.late,
            recording.skipped,
        )
