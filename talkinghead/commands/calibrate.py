"""``talkinghead calibrate``: step each servo to its limits and write a calibration file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from controller.bus import BusError
from controller.calibration import Calibration, CalibrationAborted, calibrate
from controller.config import load_head
from controller.lag import calibrate_lag, with_lag
from talkinghead.stages.bus import connected


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``calibrate`` subcommand."""
    p = sub.add_parser(
        "calibrate",
        help="find each servo's limits by stepping it, write a calibration file",
        description=(
            "Moves one servo at a time in small steps toward its minimum, then its maximum, "
            "asking at each step (Enter = step, m = mark here, b = back one and mark, "
            "q = quit); a stall ends a side by itself. Answers may come from a script on "
            'stdin. Use the file with [head] calibration = "FILE" in the head file. With '
            "--lag it measures each servo's lag instead (small steps, within its limits) and "
            "adds delay, time constant and lead time to the file."
        ),
    )
    p.add_argument("--out", type=Path, required=True, help="calibration file to write (TOML)")
    p.add_argument("--head", type=Path, help="head file (default: the shipped mouth)")
    p.add_argument("--port", help="serial port, or 'sim' (default: the head file's)")
    p.add_argument("--servo", action="append", help="calibrate only this servo (repeatable)")
    p.add_argument("--step", type=int, default=16, help="step size in ticks (default 16)")
    p.add_argument("--span", type=int, default=600, help="search at most this far from neutral")
    p.add_argument("--auto", action="store_true", help="ask nothing: stop each side at a stall")
    p.add_argument(
        "--lag",
        action="store_true",
        help="measure each servo's delay and time constant with small steps inside its "
        "limits instead, and write them (with the lead times) into --out, keeping what the "
        "file already holds",
    )
    p.set_defaults(func=run)


def _ask(prompt: str) -> str:
    print(prompt, end="", flush=True)
    line = sys.stdin.readline()
    if not line:
        raise CalibrationAborted("stdin ended before calibration finished")
    return line


def run_lag(args: argparse.Namespace) -> int:
    """Measure the servos' lag and write it into ``--out``."""
    head = load_head(args.head)  # the calibrated ranges: the steps stay inside them
    for name in args.servo or []:
        head.servo(name)
    if not args.out.parent.exists():
        raise ValueError(f"directory of {args.out} does not exist")
    existing = Calibration.load(args.out) if args.out.exists() else None
    try:
        with connected(head, args.port) as bus:
            fits = calibrate_lag(bus, head, print, args.servo)
    except BusError as exc:
        print(f"talkinghead calibrate: error: {exc}; nothing written", file=sys.stderr)
        return 1
    if not fits:
        print(
            "talkinghead calibrate: error: no servo's lag measured; nothing written",
            file=sys.stderr,
        )
        return 1
    with_lag(head, fits, existing).save(args.out)
    print(f'wrote {args.out}; add  calibration = "{args.out}"  to the [head] table to use it')
    return 0


def run(args: argparse.Namespace) -> int:
    """Calibrate and write ``--out``."""
    if args.lag:
        return run_lag(args)
    head = load_head(args.head, apply_calibration=False)
    for name in args.servo or []:
        head.servo(name)  # a bad name fails before anything moves
    if not args.out.parent.exists():
        raise ValueError(f"directory of {args.out} does not exist")
    try:
        with connected(head, args.port, setup=False) as bus:
            cal = calibrate(
                bus,
                head,
                _ask,
                print,
                names=args.servo,
                step=args.step,
                span=args.span,
                auto=args.auto,
            )
    except (CalibrationAborted, BusError) as exc:
        print(f"talkinghead calibrate: error: {exc}; nothing written", file=sys.stderr)
        return 1
    cal.save(args.out)
    print(f'wrote {args.out}; add  calibration = "{args.out}"  to the [head] table to use it')
    return 0
