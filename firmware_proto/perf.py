"""How fast the node parses and answers bus traffic, against what 1 Mbps can carry.

The workload is one control frame of a six-servo head whose IDs 4 and 5 are node channels
and 1, 2, 3, 6 other servos: a sync write of six goals, a sync read of Present Load,
Velocity and Position (126..135) for all six, and the six status replies. The node hears
all of it on the half-duplex line: it parses the four foreign replies too, executes the two
instructions and builds its two replies.

Runs anywhere the firmware runs: ``benchmarks/bench_firmware.py`` calls it under CPython and
under MicroPython (WebAssembly); on a board, ``mpremote mount . exec "from firmware_proto
import perf; perf.main()"`` gives the board's own figures.

MicroPython-compatible.
"""

from dynamixel import protocol2 as _p
from firmware_proto.config import ChannelSpec, NodeConfig
from firmware_proto.hal_sim import PulseLog, SimClock
from firmware_proto.node import ServoNode

BITS_PER_BYTE = 10  # start + 8 data + stop
ALL_IDS = (1, 2, 3, 4, 5, 6)
OUR_IDS = (4, 5)
CHUNK = 64  # bytes per UART read, as a board's main loop picks them up
BLOCK = 10  # frames cut into chunks once and replayed, so a board's RAM is not filled


def control_frame(goal=2100):
    """The bytes of one control frame on the wire, and how many packets it holds."""
    params = _p.le_bytes(116, 2) + _p.le_bytes(4, 2)
    for dxl_id in ALL_IDS:
        params += bytes([dxl_id]) + _p.le_bytes(goal, 4)
    wire = _p.build_packet(_p.BROADCAST_ID, _p.INST_SYNC_WRITE, params)
    read = _p.le_bytes(126, 2) + _p.le_bytes(10, 2) + bytes(ALL_IDS)
    wire += _p.build_packet(_p.BROADCAST_ID, _p.INST_SYNC_READ, read)
    for dxl_id in ALL_IDS:
        wire += _p.build_status(dxl_id, 0, bytes(10))
    return wire, 2 + len(ALL_IDS)


def wire_limits(baudrate=1000000):
    """Frames and packets per second the line itself can carry at ``baudrate``."""
    frame, packets = control_frame()
    frames = baudrate / (BITS_PER_BYTE * len(frame))
    ping = _p.build_packet(1, _p.INST_PING)
    return {
        "frame_bytes": len(frame),
        "frames_per_s": frames,
        "packets_per_s": frames * packets,
        "min_packet_bytes": len(ping),
        "max_packets_per_s": baudrate / (BITS_PER_BYTE * len(ping)),
    }


def _timer():
    """A seconds timer: ``time.perf_counter`` on CPython, ``ticks_us`` on MicroPython."""
    import time

    if hasattr(time, "perf_counter"):
        return time.perf_counter
    ticks_us, ticks_diff = time.ticks_us, time.ticks_diff
    start = ticks_us()
    return lambda: ticks_diff(ticks_us(), start) / 1e6


def _node():
    clock = SimClock()
    config = NodeConfig([ChannelSpec(i) for i in OUR_IDS], return_delay_us=0, watchdog_ms=0)
    return ServoNode(config, clock, lambda spec: PulseLog(clock, max_entries=16))


def measure(frames=300):
    """Parser-only and full-node throughput over ``frames`` control frames (a dict)."""
    now = _timer()
    frame, packets_per_frame = control_frame()
    block = frame * BLOCK
    chunks = [block[i : i + CHUNK] for i in range(0, len(block), CHUNK)]
    frames = max(BLOCK, frames - frames % BLOCK)
    rounds = range(frames // BLOCK)

    parser = _p.Parser()
    start = now()
    parsed = 0
    for _ in rounds:
        for chunk in chunks:
            parsed += len(parser.feed(chunk))
    parse_s = max(now() - start, 1e-6)  # a coarse timer can read 0 for a short run

    node = _node()
    replies = 0
    start = now()
    for _ in rounds:
        for chunk in chunks:
            replies += len(node.feed(chunk))
    node_s = max(now() - start, 1e-6)

    expected = frames * packets_per_frame
    if parsed != expected or replies != 2 * frames:
        raise RuntimeError(
            "benchmark stream decoded wrongly: %d of %d packets, %d of %d replies"
            % (parsed, expected, replies, 2 * frames)
        )
    return {
        "frames": frames,
        "parser_packets_per_s": parsed / parse_s,
        "node_frames_per_s": frames / node_s,
        "node_packets_per_s": parsed / node_s,
    }


def main(frames=300):
    """Print the figures as one JSON line (what a board run shows)."""
    import json

    result = measure(frames)
    result["wire_1mbps"] = wire_limits(1000000)
    print(json.dumps(result))
    return result
