"""``talkinghead torque on|off|status``: switch or show the head's servo torque."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from controller.config import load_head
from talkinghead.stages.bus import connected


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``torque`` subcommand."""
    p = sub.add_parser(
        "torque",
        help="turn the head's servo torque on or off, or show it",
        description="Switch every servo of the head on or off (or only read it: status) and "
        "print each servo's torque as read back, as JSON; exit 1 if a servo did not answer.",
    )
    p.add_argument("state", choices=("on", "off", "status"))
    p.add_argument("--port", help="serial port (default: the head file's bus port)")
    p.add_argument("--head", type=Path, help="head file (default: the shipped mouth)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Apply and print the torque state per servo; exit 1 if a servo did not answer."""
    head = load_head(args.head)
    # A port that cannot be opened or is in use raises BusError: the CLI's exit 1.
    with connected(head, args.port, setup=False) as bus:
        if args.state != "status":
            bus.set_torque(args.state == "on", list(head.names))
        state = bus.read_torque(list(head.names))
        faults = dict(bus.faults.counts)
    print(
        json.dumps(
            {"torque": state, "silent": [n for n in head.names if n not in state], "faults": faults}
        )
    )
    return 0 if len(state) == len(head.names) else 1
