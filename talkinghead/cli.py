"""The ``talkinghead`` command line: one subcommand a module under :mod:`talkinghead.commands`."""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from collections.abc import Sequence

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


class CliError(Exception):
    """An error the user can fix; printed as one line, without a traceback."""


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser, with every subcommand registered, or just ``only``.

    Registering one subcommand imports only its module: ``talkinghead sim`` need not pay for
    scikit-learn or OpenGL.
    """
    parser = argparse.ArgumentParser(
        prog="talkinghead",
        description="A Czech talking head: speech, a 3D face and a Dynamixel head in sync.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES if only not in COMMAND_MODULES else (only,):
        module = importlib.import_module(f"talkinghead.commands.{name}")
        module.register(sub)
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


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the process exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    chosen = next((a for a in argv if not a.startswith("-")), None)
    try:
        parser = build_parser(chosen)
    except ModuleNotFoundError as exc:
        return _missing_extra(chosen or "", exc)
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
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
    except OutputError as exc:  # an output could not be written; nothing half-written
        print(f"talkinghead {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # e.g. a full disk while writing a file: one line, no traceback
        where = f" {exc.filename}" if exc.filename else ""
        print(f"talkinghead {args.command}: error:{where} {describe(exc)}", file=sys.stderr)
        return 1
    return int(status or 0)
