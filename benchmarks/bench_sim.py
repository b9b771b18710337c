"""Benchmark the simulated bus: a 6-servo sync write + sync read loop through the real SDK.

The loop a controller runs every frame: one GroupSyncWrite of Goal Position (4 bytes x 6
servos) and one GroupSyncRead of Present Position (4 bytes x 6), with dynamixel_sdk over
a real pty. Measured:

- the round-trip time of one loop (median and 99th percentile), and the highest sustained
  loop rate (back to back for a fixed time), with the server in its own process
  (``python -m sim``, what ``talkinghead sim`` runs) and in-process (``PtyServer`` in a
  thread of the client's process, what ``talkinghead say`` with no hardware uses);
- the same with wire timing on at 1 Mbps (Return Delay Time 0, as a tuned bus);
- the theoretical wire-limit rate of the same loop, computed from the packet sizes:
  10 bits a byte at the baud rate plus each servo's return delay.

Final line: one JSON object. Run: ``.venv/bin/python benchmarks/bench_sim.py``.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import dynamixel_sdk as sdk

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dynamixel import protocol2 as proto  # noqa: E402
from sim import PtyServer, SimServo  # noqa: E402

IDS = (1, 2, 3, 4, 5, 6)
MODELS = ("XM430", "XL430", "XL330", "XL330", "XL330", "XL330")
BAUD = 1_000_000
SECONDS = 3.0
ADDR_GOAL, ADDR_POSITION, ADDR_RETURN_DELAY = 116, 132, 9


def loop_bytes(n: int, data: int = 4) -> dict[str, int]:
    """Bytes on the wire of one loop, from the Protocol 2.0 packet layout."""
    sync_write = 10 + 4 + n * (1 + data)  # header..inst(8) + CRC(2), addr+len(4), id+data
    sync_read = 10 + 4 + n  # ... + one ID each
    status = 11 + data  # header..inst(8) + error(1) + data + CRC(2)
    return {"sync_write": sync_write, "sync_read": sync_read, "replies": n * status}


def theoretical_rate(baud: int, return_delay_us: float, n: int = len(IDS)) -> float:
    """Loops per second the wire allows: 10 bits a byte plus n return delays."""
    total = sum(loop_bytes(n).values())
    return 1.0 / (total * 10 / baud + n * return_delay_us * 1e-6)


def measure(path: str, return_delay: int | None) -> dict[str, float]:
    port = sdk.PortHandler(path)
    assert port.openPort() and port.setBaudRate(BAUD)
    ph = sdk.PacketHandler(2.0)
    if return_delay is not None:
        for i in IDS:
            result, error = ph.write1ByteTxRx(port, i, ADDR_RETURN_DELAY, return_delay)
            assert (result, error) == (sdk.COMM_SUCCESS, 0), (i, result, error)
    write = sdk.GroupSyncWrite(port, ph, ADDR_GOAL, 4)
    read = sdk.GroupSyncRead(port, ph, ADDR_POSITION, 4)
    for i in IDS:
        read.addParam(i)
    durations: list[float] = []
    failures = 0
    k = 0
    start = time.perf_counter()
    while time.perf_counter() - start < SECONDS:
        write.clearParam()
        goal = 2048 + (k % 200)
        for i in IDS:
            write.addParam(i, list(proto.le_bytes(goal, 4)))
        t0 = time.perf_counter()
        write.txPacket()
        if read.txRxPacket() != sdk.COMM_SUCCESS:
            failures += 1
        durations.append(time.perf_counter() - t0)
        k += 1
    elapsed = time.perf_counter() - start
    port.closePort()
    durations.sort()
    return {
        "loops": k,
        "failures": failures,
        "rate_hz": round(k / elapsed, 1),
        "rtt_median_ms": round(statistics.median(durations) * 1e3, 3),
        "rtt_p99_ms": round(durations[int(0.99 * (len(durations) - 1))] * 1e3, 3),
        # 1 / median: the rate without the scheduler's tail on a shared machine
        "rate_at_median_rtt_hz": round(1.0 / statistics.median(durations), 1),
    }


def run_subprocess(wire_timing: bool, return_delay: int | None) -> dict[str, float]:
    servos = ",".join(f"{i}:{m}" for i, m in zip(IDS, MODELS, strict=True))
    cmd = [sys.executable, "-m", "sim", "--servos", servos, "--baudrate", str(BAUD)]
    if wire_timing:
        cmd.append("--wire-timing")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert proc.stdout is not None
        path = proc.stdout.readline().strip()
        return measure(path, return_delay)
    finally:
        proc.terminate()
        proc.communicate(timeout=10)


def run_inprocess(wire_timing: bool, return_delay: int | None) -> dict[str, float]:
    servos = [SimServo(i, m, baudrate=BAUD) for i, m in zip(IDS, MODELS, strict=True)]
    server = PtyServer(servos, wire_timing=wire_timing, baudrate=BAUD)
    path = server.start()
    try:
        return measure(path, return_delay)
    finally:
        server.stop()


def main() -> None:
    sizes = loop_bytes(len(IDS))
    results = {
        "process_wire_off": run_subprocess(False, None),
        "inprocess_wire_off": run_inprocess(False, None),
        "process_wire_1mbps_rdt0": run_subprocess(True, 0),
        "inprocess_wire_1mbps_rdt0": run_inprocess(True, 0),
    }
    limit_rdt0 = theoretical_rate(BAUD, 0.0)
    limit_default = theoretical_rate(BAUD, 500.0)  # factory Return Delay Time 250 = 500 us
    for name, r in results.items():
        print(
            f"{name:28s} {r['rate_hz']:8.1f} loops/s  rtt median {r['rtt_median_ms']:.3f} ms"
            f"  p99 {r['rtt_p99_ms']:.3f} ms  failures {r['failures']}/{r['loops']}"
        )
    print(
        f"wire limit at 1 Mbps: {limit_rdt0:.1f} loops/s (Return Delay 0), "
        f"{limit_default:.1f} loops/s (factory 500 us); {sum(sizes.values())} bytes a loop"
    )
    wire = results["process_wire_1mbps_rdt0"]
    summary = {
        "benchmark": "sim_sync_write_read_6_servos",
        "bytes_per_loop": sizes,
        "theoretical_rate_hz_1mbps_rdt0": round(limit_rdt0, 1),
        "theoretical_rate_hz_1mbps_rdt_default": round(limit_default, 1),
        **results,
        "wire_timing_rate_vs_theoretical": round(wire["rate_hz"] / limit_rdt0, 3),
        "wire_timing_median_rate_vs_theoretical": round(
            wire["rate_at_median_rtt_hz"] / limit_rdt0, 3
        ),
        "inprocess_vs_process_rate_wire_off": round(
            results["inprocess_wire_off"]["rate_hz"] / results["process_wire_off"]["rate_hz"], 3
        ),
    }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
