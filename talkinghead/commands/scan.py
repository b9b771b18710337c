"""``talkinghead scan``: list the servos on a port (IDs, models, firmware) across baud rates."""

from __future__ import annotations

import argparse
import json

from controller.bus import BusError
from controller.config import SDK_BAUDRATES
from controller.dynamixel import DEFAULT_SCAN_BAUDRATES, scan


def _ids(text: str) -> list[int]:
    try:
        if "-" in text:
            lo, hi = (int(x) for x in text.split("-", 1))
            return list(range(lo, hi + 1))
        return [int(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--ids {text!r}: use a range like 1-20 or 1,2,3"
        ) from None


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``scan`` subcommand."""
    p = sub.add_parser("scan", help="list servo IDs, models and firmware on a port")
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
    try:
        found = scan(args.port, bauds, args.ids)
    except BusError as exc:
        raise ValueError(str(exc)) from None
    if args.json:
        print(json.dumps([vars(f) for f in found]))
    else:
        print(f"{'baud':>8} {'id':>4}  {'model':<16} {'number':>6} {'firmware':>8}")
        for f in found:
            print(f"{f.baudrate:>8} {f.id:>4}  {f.model:<16} {f.model_number:>6} {f.firmware:>8}")
        scanned = ", ".join(map(str, bauds))
        print(f"{len(found)} servo(s) found on {args.port}; baud rates scanned: {scanned}")
    return 0 if found else 1
