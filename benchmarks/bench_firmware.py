"""Firmware speed: packets per second the node's parser and dispatcher handle, on CPython and
on MicroPython (WebAssembly under Node.js), against what a 1 Mbps bus can carry.

The workload (firmware_proto/perf.py) is one control frame of a six-servo head, two of whose
servos are node channels: sync write of six goals, sync read of 126..135 for six, and the six
status replies, all of which the node hears. ``*_headroom`` is the node's rate over the
1 Mbps wire rate for the same frame: above 1 it keeps up with a saturated bus. A board runs
MicroPython many times slower than WebAssembly on a PC, so the board figure must be measured
on the board (``mpremote mount . exec "from firmware_proto import perf; perf.main()"``);
the head's own loop needs only its update rate (50 frames/s by default).

The WebAssembly build's ``time.ticks_us`` counts whole milliseconds, so each MicroPython
timing runs near a second or more (resolution under 0.2 %).

Run: ``.venv/bin/python benchmarks/bench_firmware.py``; the last line is JSON.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from envelope import emit

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from firmware_proto import perf  # noqa: E402 - after the path setup above
from tests.harness.micropython import harness  # noqa: E402

REPEATS = 3
CPYTHON_FRAMES = 2000
MICROPYTHON_FRAMES = 3000  # its ticks_us has 1 ms resolution: keep each timing near 1 s
KEYS = ("parser_packets_per_s", "node_frames_per_s", "node_packets_per_s")


def best(runs: list[dict[str, float]]) -> dict[str, float]:
    """The best of each figure over the repeats (the least disturbed run)."""
    return {key: max(run[key] for run in runs) for key in KEYS}


def micropython_figures() -> dict[str, float] | str:
    """The figures inside MicroPython, or the reason they could not be measured."""
    reason = harness.unavailable_reason()
    if reason:
        return reason
    main = "\n".join(
        [
            "import json",
            "from firmware_proto import perf",
            f"for _ in range({REPEATS}):",
            f"    print('@@PERF ' + json.dumps(perf.measure({MICROPYTHON_FRAMES})))",
        ]
    )
    proc = harness.run_code(main, timeout=300)
    runs = [json.loads(line[7:]) for line in proc.stdout.splitlines() if line.startswith("@@PERF ")]
    if len(runs) != REPEATS:
        return f"MicroPython run failed: {proc.stderr.strip()[-500:]}"
    return best(runs)


def main() -> None:
    wire = perf.wire_limits(1_000_000)
    cpython = best([perf.measure(CPYTHON_FRAMES) for _ in range(REPEATS)])
    micropython = micropython_figures()
    result: dict[str, object] = {
        "wire_1mbps_frame_bytes": wire["frame_bytes"],
        "wire_1mbps_frames_per_s": round(wire["frames_per_s"], 1),
        "wire_1mbps_packets_per_s": round(wire["packets_per_s"], 1),
        "wire_1mbps_max_packets_per_s": round(wire["max_packets_per_s"], 1),
    }
    for key in KEYS:
        result[f"cpython_{key}"] = round(cpython[key], 1)
    result["cpython_headroom"] = round(cpython["node_frames_per_s"] / wire["frames_per_s"], 2)
    if isinstance(micropython, str):
        result["micropython_skipped"] = micropython
    else:
        for key in KEYS:
            result[f"micropython_{key}"] = round(micropython[key], 1)
        result["micropython_headroom"] = round(
            micropython["node_frames_per_s"] / wire["frames_per_s"], 2
        )
        result["micropython_over_cpython"] = round(
            micropython["node_frames_per_s"] / cpython["node_frames_per_s"], 3
        )
    print(
        f"1 Mbps carries {wire['frames_per_s']:.0f} frames/s "
        f"({wire['frame_bytes']} bytes each, {wire['packets_per_s']:.0f} packets/s)"
    )
    print(f"CPython: node {cpython['node_frames_per_s']:.0f} frames/s")
    if not isinstance(micropython, str):
        print(f"MicroPython (WebAssembly): node {micropython['node_frames_per_s']:.0f} frames/s")
    emit("firmware", result)


if __name__ == "__main__":
    main()
