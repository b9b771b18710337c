"""The ``talkinghead`` command line: one subcommand a module under :mod:`talkinghead.commands`."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import logging
import os
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from types import FrameType
from typing import Any

from talkinghead.atomic import OutputError, describe
from talkinghead.commands import COMMAND_MODULES

OPTIONAL_MODULES: dict[str, str] = {
    "dynamixel_sdk": "hardware",
    "serial": "hardware",
    "sounddevice": "hardware",
    "pyrender": "render",
    "OpenGL": "render",
    "trimesh": "render",
    "imageio": "render",
    "imageio_ffmpeg": "render",
    "PIL": "render",
    "networkx": "render",
    "cv2": "capture",
    "starlette": "serve",
    "uvicorn": "serve",
    "websockets": "serve",
}
"""Top-level modules of the optional extras, so a missing one names the extra to install."""


EXIT_CODES: dict[int, str] = {
    0: "done",
    1: "a fault or an output: the bus failed (its port cannot be opened or is in use, "
    "servos were lost, a servo ended the run limp or its torque could not be confirmed), "
    "the service failed or cannot be reached, or an output could not be written; one line on "
    "stderr says which",
    2: "bad input: an option, a file or a value the command cannot use, named in one line "
    "with the fix",
    130: "interrupted by SIGINT (Ctrl-C) or SIGTERM",
}
"""The exit statuses of every subcommand (the README's table is this one)."""

LOG_LEVELS: tuple[int, ...] = (
    logging.CRITICAL,  # -qq
    logging.ERROR,  # -q
    logging.WARNING,  # default
    logging.INFO,  # -v
    logging.DEBUG,  # -vv
)
"""Log levels by ``-v`` / ``-q`` count, quietest first; the default is the middle one."""

LOG_FORMAT = "%(levelname)s %(name)s: %(message)s"


class CliError(Exception):
    """An error the user can fix; printed as one line, without a traceback."""


def log_level(verbosity: int) -> int:
    """The logging level of ``verbosity`` (``-v`` count minus ``-q`` count)."""
    middle = LOG_LEVELS.index(logging.WARNING)
    return LOG_LEVELS[max(0, min(len(LOG_LEVELS) - 1, middle + verbosity))]


class _StderrHandler(logging.StreamHandler):
    """Writes to whatever ``sys.stderr`` is at the time (a test may have replaced it)."""

    @property
    def stream(self) -> Any:
        return sys.stderr

    @stream.setter
    def stream(self, _value: Any) -> None:
        pass


def configure_logging(verbosity: int = 0, fmt: str = LOG_FORMAT) -> int:
    """Set up logging on stderr for the level ``-v``/``-q`` chose; returns the level.

    The one logging setup of the command line: every subcommand (``serve``'s request log
    too) logs through it: one handler on the root logger, added once. ``-q`` also turns
    the progress lines off.
    """
    from talkinghead import progress

    level = log_level(verbosity)
    root = logging.getLogger()
    handler = next((h for h in root.handlers if isinstance(h, _StderrHandler)), None)
    if handler is None:
        handler = _StderrHandler()
        root.addHandler(handler)
    handler.setFormatter(logging.Formatter(fmt))
    root.setLevel(level)
    progress.set_quiet(verbosity < 0)
    return level


def _add_verbosity(parser: argparse.ArgumentParser, suffix: str = "") -> None:
    """``-v`` / ``-q`` on ``parser``; a subcommand's go to their own ``dest`` (``suffix``)
    because argparse lets a subparser's defaults overwrite the main parser's values."""
    group = parser.add_argument_group("logging (before or after the subcommand)")
    group.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=0,
        dest="verbose" + suffix,
        help="more on stderr: -v progress notes (info), -vv debug",
    )
    group.add_argument(
        "-q",
        "--quiet",
        action="count",
        default=0,
        dest="quiet" + suffix,
        help="less on stderr: -q errors only and no progress lines, -qq nothing but "
        "critical errors",
    )


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("talkinghead")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown (not installed)"


def _epilog() -> str:
    short = (f"{code} {text.split(':')[0]}" for code, text in EXIT_CODES.items())
    return f"exit status: {', '.join(short)} (the README's table says more)"


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser, with every subcommand registered, or just ``only``.

    Registering one subcommand imports only its module: ``talkinghead sim`` need not pay for
    scikit-learn or OpenGL.
    """
    parser = argparse.ArgumentParser(
        prog="talkinghead",
        description="A Czech talking head: speech, a 3D face and a Dynamixel head in sync.",
        epilog=_epilog(),
    )
    parser.add_argument("--version", action="version", version=f"talkinghead {_version()}")
    _add_verbosity(parser)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES if only not in COMMAND_MODULES else (only,):
        module = importlib.import_module(f"talkinghead.commands.{name}")
        module.register(sub)
        command = sub.choices[name]
        command.epilog = command.epilog or _epilog()
        _add_verbosity(command, "_sub")
    return parser


def _missing_extra(command: str, exc: ModuleNotFoundError) -> int:
    extra = OPTIONAL_MODULES.get((exc.name or "").split(".")[0])
    if extra is None:
        raise exc
    print(
        f"talkinghead {command}: error: {exc.name} is not installed; it comes with the "
        f"'{extra}' extra: pip install 'talkinghead[{extra}]' (or run make install)",
        file=sys.stderr,
    )
    return 2


def _sigterm(signum: int, frame: FrameType | None) -> None:
    # SIGTERM stops a command as Ctrl-C does: the same clean-up, the same exit status 130.
    raise KeyboardInterrupt


@contextlib.contextmanager
def _sigterm_interrupts() -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the process exit status (:data:`EXIT_CODES`)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    chosen = next((a for a in argv if not a.startswith("-")), None)
    try:
        parser = build_parser(chosen)
    except ModuleNotFoundError as exc:
        return _missing_extra(chosen or "", exc)
    with _sigterm_interrupts():
        try:
            args = parser.parse_args(argv)
            verbosity = args.verbose + args.verbose_sub - args.quiet - args.quiet_sub
            configure_logging(verbosity)
            return _run(args)
        except KeyboardInterrupt:  # before the command started, or while printing its error
            return 130


def _run(args: argparse.Namespace) -> int:
    """Run the chosen subcommand; every failure it raises becomes one line and a status."""
    from controller.bus import BusError

    try:
        status = args.func(args)
    except (CliError, ValueError, FileNotFoundError, KeyError) as exc:
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"talkinghead {args.command}: error: {message}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:
        return _missing_extra(args.command, exc)
    except KeyboardInterrupt:
        print(f"talkinghead {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader (e.g. `| head`) went away: not an error of ours. Point stdout at devnull
        # so the interpreter's final flush does not raise again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except BusError as exc:  # the port cannot be opened or is in use, the bus failed
        print(f"talkinghead {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except OutputError as exc:  # an output could not be written; nothing half-written
        print(f"talkinghead {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # e.g. a full disk while writing a file: one line, no traceback
        where = f" {exc.filename}" if exc.filename else ""
        print(f"talkinghead {args.command}: error:{where} {describe(exc)}", file=sys.stderr)
        return 1
    return int(status or 0)
