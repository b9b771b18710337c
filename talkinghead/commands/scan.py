"""``talkinghead scan``: list the servos on a port (IDs, models, firmware, protocol) across
baud rates, in both Dynamixel protocols (2.0 by broadcast ping; 1.0, which has none, ID by
ID: ``--ids`` makes that quick)."""

from __future__ import annotations

import argparse
import json

from controller.config import SDK_BAUDRATES
from controller.dxl import DEFAULT_SCAN_BAUDRATES, PROTOCOLS, scan
from talkinghead.progress import Progress

MAX_ID = 252
"""Highest servo ID (253..255 are reserved; 254 is broadcast)."""


def _ids(text: str) -> list[int]:
    fix = f"use a range like 1-20 or a list like 1,2,3 of IDs 0..{MAX_ID}"
    parts = text.split("-")
    try:
        if len(parts) == 2 and parts[0] and parts[1]:
            lo, hi = int(parts[0]), int(parts[1])
            if lo > hi:
                raise argparse.ArgumentTypeError(
                    f"--ids {text!r}: the range runs backwards ({lo} > {hi}); {fix}"
                )
            ids = [lo, hi]  # checked below before the range is built
        else:
            ids = [int(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--ids {text!r}: {fix}") from None
    bad = [i for i in ids if not 0 <= i <= MAX_ID]
    if bad:
        raise argparse.ArgumentTypeError(
            f"--ids {text!r}: ID {bad[0]} is not in 0..{MAX_ID}; {fix}"
        )
    return list(range(ids[0], ids[1] + 1)) if len(parts) == 2 and parts[0] else ids


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``scan`` subcommand."""
    p = sub.add_parser(
        "scan",
        help="list servo IDs, models and firmware on a port",
        description="Ping every servo ID on PORT at each baud rate, in Dynamixel Protocol 2.0 "
        "(broadcast ping) and 1.0 (ID by ID), and list what answered. A full scan of 1.0 "
        "takes some 10 s a baud rate; --ids and --protocol make it quick. Progress is shown "
        "on a terminal.",
    )
    p.add_argument("--port", required=True, help="serial port or pty, e.g. /dev/ttyUSB0")
    p.add_argument(
        "--baud",
        type=int,
        action="append",
        help="baud rate to try (repeatable; default "
        + ", ".join(map(str, DEFAULT_SCAN_BAUDRATES))
        + ")",
    )
    p.add_argument("--ids", type=_ids, help="ping these IDs one by one instead of broadcast")
    p.add_argument(
        "--protocol",
        choices=("1", "2", "both"),
        default="both",
        help="Dynamixel protocol to try (default both: 2.0 by broadcast ping, then 1.0 ID "
        "by ID, all IDs 0..252 unless --ids is given, skipped at a rate where 2.0 servos "
        "answered: one wire runs one protocol)",
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Scan and print what answered; exit 1 if nothing did."""
    bauds = args.baud or list(DEFAULT_SCAN_BAUDRATES)
    for b in bauds:
        if b not in SDK_BAUDRATES:
            raise ValueError(
                f"--baud {b} is not a rate dynamixel-sdk accepts; use one of "
                f"{', '.join(map(str, SDK_BAUDRATES))}"
            )
    protocols = PROTOCOLS if args.protocol == "both" else (int(args.protocol),)
    # A port that cannot be opened, or is in use, is a BusError: the CLI's exit 1.
    with Progress("scan", unit="IDs") as bar:
        found = scan(
            args.port,
            bauds,
            args.ids,
            protocols=protocols,
            progress=lambda done, total, what: bar.update(done, total, what),
        )
    if args.json:
        print(json.dumps([vars(f) for f in found]))
    else:
        print(f"{'baud':>8} {'id':>4}  {'model':<16} {'number':>6} {'firmware':>8} protocol")
        for f in found:
            print(
                f"{f.baudrate:>8} {f.id:>4}  {f.model:<16} {f.model_number:>6} "
                f"{f.firmware:>8} {f.protocol:.1f}"
            )
        scanned = ", ".join(map(str, bauds))
        tried = " and ".join(f"{p}.0" for p in protocols)
        print(
            f"{len(found)} servo(s) found on {args.port}; baud rates scanned: {scanned}; "
            f"protocols: {tried}"
        )
    return 0 if found else 1
