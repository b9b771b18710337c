"""What ``talkinghead serve`` logs, and at which level a user sees it.

Lines go to stderr, one event a line, with the time: ``2026-01-05 10:00:00,123 INFO
talkinghead.serve.access: 127.0.0.1:50412 POST /say 202 4.1 ms``.

| verbosity | what shows |
|---|---|
| ``-qq`` (-2) | errors |
| ``-q`` (-1) | also warnings: late frames, bus faults, a servo lost or rebooted, 5xx |
| default (0) | also one line per request (``talkinghead.serve.access``) |
| ``-v`` (1) | also the service's and the libraries' progress (INFO), uvicorn's own lines |
| ``-vv`` (2) | debug |

:func:`configure` is the hook: ``serve`` calls it with the verbosity the command line gave
(:func:`verbosity_of`: the ``-v`` count less the ``-q`` count, from whatever ``verbose*`` and
``quiet*`` values the parser stored). It keeps the handler the command line set up (adding
one if there is none) and gives it timestamps: a service's log is read afterwards.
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
    """The ``-v`` count less the ``-q`` count (flags or counts, before or after the
    subcommand: every ``verbose*`` and ``quiet*`` attribute of ``args``)."""
    items = vars(args).items()
    more = sum(int(v or 0) for k, v in items if k.startswith("verbose"))
    less = sum(int(v or 0) for k, v in items if k.startswith("quiet"))
    return more - less


def _level(verbosity: int) -> int:
    levels = (logging.ERROR, logging.WARNING, logging.WARNING, logging.INFO, logging.DEBUG)
    return levels[max(0, min(len(levels) - 1, verbosity + 2))]


def configure(verbosity: int) -> None:
    """Set up stderr logging for the service at ``verbosity`` (see the module docstring)."""
    root = logging.getLogger()
    if not root.handlers:
        logging.basicConfig()
    for handler in root.handlers:
        handler.setFormatter(logging.Formatter(FORMAT))
    root.setLevel(_level(verbosity))
    # The request lines are INFO on the service's own logger: shown by default, one notch
    # chattier than the other commands.
    serve = logging.INFO if verbosity == 0 else _level(verbosity)
    logging.getLogger("talkinghead.serve").setLevel(serve)
    logging.getLogger("uvicorn").setLevel(_level(verbosity))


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
