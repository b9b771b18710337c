"""Run the servo node on a PC, on a pty, with a recorded pulse log (CPython only).

The same node code as on a board, with the PC HAL: a pty for the UART, the wall clock, and a
:class:`~firmware_proto.hal_sim.PulseLog` per channel. Any Dynamixel client opens the pty
path as a serial port (``dynamixel_sdk.PortHandler("/dev/pts/N")``)::

    python -m firmware_proto.pc --pty --ids 4,5
    python -m firmware_proto.pc --pty --config node_config.json --pulse-log pulses.csv

The first stdout line is the device path (flushed). It serves until SIGINT or SIGTERM, then
prints its counters as one JSON line and, with ``--pulse-log``, writes every pulse width set
(``t_ms,id,pulse_us``; an empty pulse_us where the pulses were released).

Several devices on one pty (:class:`SharedWire`): a node next to, for example, the
simulator's X-series servos, every byte reaching every device as on a real half-duplex bus.

In-process (tests)::

    with PtyNode(config) as node:
        port = dynamixel_sdk.PortHandler(node.path)
        ...
        node.pulse_logs[4].entries    # [(t_ms, pulse_us or None), ...]
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from collections.abc import Sequence
from typing import Any, Protocol

from dynamixel.pty import PtyHost
from firmware_proto.config import ChannelSpec, ConfigError, NodeConfig, load_config
from firmware_proto.hal import Clock
from firmware_proto.hal_sim import BufferUart, PulseLog
from firmware_proto.node import ServoNode


class MonotonicClock(Clock):
    """The PC's monotonic clock in milliseconds (never wraps)."""

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def ticks_ms(self) -> int:
        return int((time.monotonic() - self._t0) * 1000)

    def ticks_diff(self, a: int, b: int) -> int:
        return a - b

    def sleep_us(self, us: int) -> None:
        time.sleep(us / 1e6)


class WireTap(Protocol):
    """A device on a :class:`SharedWire`: it hears every byte, and says what it sends."""

    def hear(self, data: bytes) -> None:
        """Bytes that went over the wire (from the client or from another device)."""

    def speak(self) -> list[bytes]:
        """What the device puts on the wire now (called often; [] when nothing is due)."""
        ...


class NodeTap:
    """A :class:`ServoNode` on a shared wire, as a board would sit on a real bus."""

    def __init__(self, node: ServoNode) -> None:
        self.node = node
        self.uart = BufferUart()

    def hear(self, data: bytes) -> None:
        self.uart.inject(data)

    def speak(self) -> list[bytes]:
        self.node.poll(self.uart)
        data = self.uart.take()
        return [data] if data else []


class SharedWire(PtyHost):
    """One pty standing for a half-duplex bus with several devices on it.

    Every byte the client writes reaches every tap, and every byte a tap sends reaches the
    client and every other tap, as on the one data wire of a real bus. So a firmware node
    (:class:`NodeTap`) hears the other servos' replies and orders its own after them, exactly
    as on hardware. Served from a background thread (:class:`dynamixel.pty.PtyHost`):
    ``start() -> path``, ``stop()``, or ``serve_forever()`` in the caller's thread.
    """

    def __init__(self, taps: Sequence[WireTap]) -> None:
        super().__init__()
        self.taps = list(taps)
        self.bytes_from_client = 0
        self.bytes_from_taps = 0

    def _spread(self, data: bytes, source: WireTap | None) -> None:
        for tap in self.taps:
            if tap is not source:
                tap.hear(data)

    def _serve(self) -> None:
        port = self.port
        while not self.stopping.is_set() and not port.closed:
            data = port.read()
            if data:
                self.bytes_from_client += len(data)
                self._spread(data, None)
            busy = True
            while busy:  # replies may release further replies (a sync read's order)
                busy = False
                for tap in self.taps:
                    for chunk in tap.speak():
                        busy = True
                        self.bytes_from_taps += len(chunk)
                        port.write(chunk)
                        self._spread(chunk, tap)
            # Sleep until bytes come, or 1 ms so frames and watchdogs keep running.
            self.wait(0.001)

    def stop(self) -> None:
        """Stop serving and close the pty; a failure of the serve loop is raised here."""
        super().stop()
        if self.error is not None:
            raise RuntimeError(f"the serve loop failed: {self.error!r}") from self.error


class PtyNode(SharedWire):
    """A :class:`ServoNode` alone on a pty (a :class:`SharedWire` with one tap).

    ``pulse_logs`` holds each channel's recorded pulses by ID; ``stop()`` returns the node's
    counters.
    """

    def __init__(self, config: NodeConfig, clock: Clock | None = None) -> None:
        self.config = config
        self.clock = clock if clock is not None else MonotonicClock()
        self.pulse_logs: dict[int, PulseLog] = {}
        self.node = ServoNode(config, self.clock, self._pwm)
        super().__init__([NodeTap(self.node)])

    def _pwm(self, spec: ChannelSpec) -> PulseLog:
        log = PulseLog(self.clock)
        self.pulse_logs[spec.id] = log
        return log

    def stop(self) -> dict[str, Any]:  # type: ignore[override]
        """Stop serving, close the pty, return the node's counters."""
        super().stop()
        stats = self.node.stats()
        stats["overflow_bytes"] = self.port.overflow_bytes
        return stats

    def __enter__(self) -> PtyNode:
        self.start()
        return self

    def write_pulse_log(self, path: str) -> int:
        """Write every recorded pulse as CSV ``t_ms,id,pulse_us``; returns the row count."""
        # Sort on time and ID only: two pulses of one servo in the same millisecond may
        # differ in that one is None (output off), which does not order against a float.
        rows = sorted(
            ((t, dxl_id, us) for dxl_id, log in self.pulse_logs.items() for t, us in log.entries),
            key=lambda row: (row[0], row[1]),
        )
        with open(path, "w", encoding="utf-8") as fh:
            fh.write("t_ms,id,pulse_us\n")
            for t, dxl_id, us in rows:
                fh.write(f"{t},{dxl_id},{'' if us is None else f'{us:.3f}'}\n")
        return len(rows)


def parse_ids(text: str) -> list[int]:
    """``"4,5"`` -> ``[4, 5]``; ValueError naming the bad item otherwise."""
    ids = []
    for item in text.split(","):
        item = item.strip()
        if not item.isdigit() or not 0 <= int(item) <= 252:
            raise ValueError(f"--ids: {item!r} is not a Dynamixel ID; use numbers 0..252, e.g. 4,5")
        ids.append(int(item))
    return ids


def build_config(args: argparse.Namespace) -> NodeConfig:
    """The node configuration the command line asks for."""
    if args.config and args.ids:
        raise ValueError("give either --config FILE or --ids LIST, not both")
    if args.config:
        config = load_config(args.config)
        if args.watchdog_ms is not None:
            config = NodeConfig(
                config.channels,
                baud_rate=config.baud_rate,
                return_delay_us=2 * config.return_delay,
                watchdog_ms=args.watchdog_ms,
                uart=config.uart,
            )
        return config
    ids = parse_ids(args.ids or "4,5")
    kwargs: dict[str, Any] = {"return_delay_us": args.return_delay_us}
    if args.watchdog_ms is not None:
        kwargs["watchdog_ms"] = args.watchdog_ms
    return NodeConfig([ChannelSpec(i) for i in ids], **kwargs)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m firmware_proto.pc``: serve the node on a pty until SIGINT/SIGTERM."""
    parser = argparse.ArgumentParser(
        prog="python -m firmware_proto.pc",
        description="Serve the MicroPython servo node on a pty (PC HAL: pty, wall clock, "
        "recorded pulses). Prints the device path first.",
    )
    parser.add_argument("--pty", action="store_true", required=True, help="serve on a new pty")
    parser.add_argument("--config", help="node configuration JSON (see firmware_proto/README.md)")
    parser.add_argument("--ids", help="channel IDs with default calibration, e.g. 4,5 (default)")
    parser.add_argument("--watchdog-ms", type=int, help="watchdog timeout, 20 ms steps, 0 = off")
    parser.add_argument(
        "--return-delay-us", type=int, default=0, help="reply delay with --ids (default 0)"
    )
    parser.add_argument("--pulse-log", help="write every pulse width to this CSV at exit")
    args = parser.parse_args(argv)
    try:
        config = build_config(args)
    except (ConfigError, ValueError) as exc:
        print(f"firmware_proto.pc: error: {exc}", file=sys.stderr)
        return 2
    node = PtyNode(config)
    print(node.path, flush=True)

    def _on_signal(signum: int, frame: object) -> None:
        node.request_stop()

    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    node.serve_forever()
    stats = node.stop()
    if args.pulse_log:
        stats["pulse_log_rows"] = node.write_pulse_log(args.pulse_log)
    print(json.dumps(stats), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
