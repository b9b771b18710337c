"""``talkinghead sim``: serve a simulated Dynamixel bus on a pty until SIGINT or SIGTERM.

The first line on stdout is the pty device path (flushed), for ``dynamixel_sdk.PortHandler``
or ``talkinghead say --bus PATH``; when the server stops, its statistics follow as one
JSON line. With no ``--head`` and no ``--servos`` it serves the default head's servos.
The options and the serving loop are the simulator's own (:mod:`sim.cli`, also
``python -m sim``, which takes ``--servos`` only); reading the head file and its ``[sim]``
table is this side's (:mod:`talkinghead.stages.simulator`).
"""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``sim`` subcommand."""
    from sim.cli import DESCRIPTION, add_arguments

    p = sub.add_parser(
        "sim",
        help="serve simulated Dynamixel servos on a pty",
        description=DESCRIPTION + " With no --head and no --servos it serves the default head.",
    )
    source = add_arguments(p)
    source.add_argument("--head", help="head file (TOML) whose servos (and [sim] table) to serve")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Serve until a signal, the duration, or an unplug fault; print the stats."""
    from sim.cli import serve, setup_from_args

    setup = setup_from_args(args)
    if setup is None:
        from controller.config import load_head
        from talkinghead.stages.simulator import sim_setup

        if args.baudrate is not None:
            raise ValueError("--baudrate goes with --servos; a head file sets [bus] baudrate")
        setup = sim_setup(load_head(args.head))
    return serve(setup, args)
