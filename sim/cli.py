"""The simulator's command line: ``python -m sim`` and ``talkinghead sim`` share it.

``add_arguments(parser)`` declares the options (and returns the group ``--servos`` is in,
where ``talkinghead sim`` adds ``--head``), ``serve(setup, args)`` serves a
:class:`sim.SimSetup` until SIGINT or SIGTERM (or ``--duration``, or an unplug fault): it
prints the pty device path as its first stdout line (flushed) and the statistics as one
JSON line at the end, and returns 130 after a signal (0 after ``--duration`` or an
unplug), as every ``talkinghead`` command does. ``run(args)`` is ``python -m sim``, which
needs ``--servos``: the simulator reads no head files (``talkinghead sim --head FILE``
turns one into a setup).
Bad input raises ``ValueError`` with a message naming the input and the fix.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from collections.abc import Sequence
from types import FrameType

from sim.faults import parse_fault_specs
from sim.pty_server import PtyServer
from sim.setup import SimSetup, setup_from_servo_list

DESCRIPTION = (
    "Serve simulated Dynamixel servos (real Protocol 2.0 or 1.0 bytes, real control tables, "
    "motor dynamics) on a pty. Prints the device path first, then serves until "
    "SIGINT/SIGTERM and prints statistics as JSON."
)


def add_arguments(p: argparse.ArgumentParser) -> argparse._MutuallyExclusiveGroup:
    """Declare the simulator's options on ``p``; returns the group ``--servos`` is in."""
    p.add_argument(
        "--pty",
        action="store_true",
        help="accepted for scripts that name it; a pty is the only transport, so it changes "
        "nothing",
    )
    source = p.add_mutually_exclusive_group()
    source.add_argument(
        "--servos",
        help="servos to serve, e.g. 1:XL430,2:XM430,3:XL330 or 1:AX-12A,2:AX-18A,3:MX-28 "
        "(one protocol a bus)",
    )
    p.add_argument(
        "--wire-timing",
        action="store_true",
        default=None,
        help="delay replies as the real bus would (10 bits a byte + return delay)",
    )
    p.add_argument(
        "--baudrate",
        type=int,
        help="bus baud rate for --servos (default 1000000; a head file gives its own)",
    )
    p.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="[ID:]KIND=VALUE",
        help="inject a fault (repeatable): drop=0.1, corrupt=0.05, jitter=2ms, unplug=30s, "
        "ID:stop-after=N, ID:stall=SECONDS, ID:overheat=SECONDS, ID:obstacle=TICKS",
    )
    p.add_argument("--seed", type=int, help="random seed for the faults (default 0)")
    p.add_argument("--duration", type=float, help="stop after this many seconds instead of waiting")
    return source


def setup_from_args(args: argparse.Namespace) -> SimSetup | None:
    """The setup ``--servos`` describes (with ``--baudrate``), or None without it."""
    if args.servos is None:
        return None
    return setup_from_servo_list(args.servos, baudrate=args.baudrate or 1_000_000)


def build_server(setup: SimSetup, args: argparse.Namespace) -> PtyServer:
    """The server for ``setup`` with the options' overrides (ValueError for bad input)."""
    faults = parse_fault_specs(args.fault)
    if args.duration is not None and not 0 < args.duration < float("inf"):
        raise ValueError(f"--duration {args.duration}: give a positive number of seconds")
    return PtyServer.from_setup(
        setup,
        wire_timing=args.wire_timing,
        faults=faults,
        seed=args.seed,
        client_in_process=False,
    )


def serve(setup: SimSetup, args: argparse.Namespace) -> int:
    """Serve until a signal, the duration, or an unplug fault; print the stats."""
    server = build_server(setup, args)
    signalled: list[int] = []

    def _stop(signum: int, frame: FrameType | None) -> None:
        # Only a list append: a handler runs between two bytecodes of the main thread, and
        # an Event.set() here deadlocked when the signal came while the main thread held
        # that Event's lock inside wait() (Ctrl-C then hung `talkinghead sim` for good).
        signalled.append(signum)

    old = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        path = server.start()
        print(path, flush=True)
        end = None if args.duration is None else time.monotonic() + args.duration
        while not signalled and server.running:  # not running: unplugged (or failed)
            if end is not None and time.monotonic() >= end:
                break
            time.sleep(0.05)  # a signal cuts it short (its handler runs, then the check)
    finally:
        stats = server.stop()
        for s, handler in old.items():
            signal.signal(s, handler)
    print(json.dumps(stats, sort_keys=True), flush=True)
    if stats.get("server_error"):
        print(f"sim: error: {stats['server_error']}", file=sys.stderr)
        return 1
    return 130 if signalled else 0  # stopped by SIGINT/SIGTERM: interrupted, as every command


def run(args: argparse.Namespace) -> int:
    """``python -m sim``: serve the ``--servos`` list."""
    setup = setup_from_args(args)
    if setup is None:
        raise ValueError(
            "give the servos to serve, e.g. --servos 1:XL430,2:XL330 (python -m sim reads no "
            "head files; talkinghead sim --head FILE serves a head's servos)"
        )
    return serve(setup, args)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m sim``: the same as ``talkinghead sim``."""
    parser = argparse.ArgumentParser(prog="python -m sim", description=DESCRIPTION)
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run(args)
    except ValueError as exc:
        print(f"sim: error: {exc}", file=sys.stderr)
        return 2
