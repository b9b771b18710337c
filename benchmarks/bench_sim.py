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
  10 bits a byte at the baud rate plus each servo's return delay;
- the same loop reading with FAST_SYNC_READ (``GroupSyncRead.fastSyncRead()``: one status
  packet for all six, one return delay), in the same run, against plain sync read: the
  ``fast_vs_sync_*`` ratios, and its own wire limit;
- Protocol 1.0: six AX-12A, a sync write of Goal Position(30) and six READs of Present
  Position(36) (1.0 has no sync read on AX), with wire timing at 1 Mbps, beside its limit.

Final line: the envelope (``benchmarks/envelope.py``) of a 6-servo sync write + sync read
loop's figures. Run: ``.venv/bin/python benchmarks/bench_sim.py``.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from pathlib import Path

import dynamixel_sdk as sdk
from envelope import emit

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dynamixel import protocol2 as proto  # noqa: E402
from sim import PtyServer, SimServo, SimServo1  # noqa: E402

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


def fast_loop_bytes(n: int, data: int = 4) -> dict[str, int]:
    """Bytes of the loop with FAST_SYNC_READ: one status packet of n parts."""
    sizes = loop_bytes(n, data)
    # header..LEN(7) + INST(1) + n x (ERR ID DATA CRC): the last CRC is the packet's
    sizes["replies"] = 8 + n * (4 + data)
    return sizes


def fast_theoretical_rate(baud: int, return_delay_us: float, n: int = len(IDS)) -> float:
    """Loops per second with FAST_SYNC_READ: one return delay, the parts back to back."""
    total = sum(fast_loop_bytes(n).values())
    return 1.0 / (total * 10 / baud + return_delay_us * 1e-6)


def p1_loop_bytes(n: int, data: int = 2) -> dict[str, int]:
    """Protocol 1.0: a sync write of 2-byte goals, then one READ and its status per servo."""
    return {
        "sync_write": 8 + n * (1 + data),  # FF FF ID LEN INST ADDR L ... CHK
        "reads": n * 8,  # FF FF ID 04 02 ADDR LEN CHK
        "replies": n * (6 + data),  # FF FF ID LEN ERR DATA CHK
    }


def p1_theoretical_rate(baud: int, return_delay_us: float, n: int = len(IDS)) -> float:
    """Loops per second the 1.0 wire allows (n round trips, n return delays)."""
    total = sum(p1_loop_bytes(n).values())
    return 1.0 / (total * 10 / baud + n * return_delay_us * 1e-6)


def measure(path: str, return_delay: int | None) -> dict[str, float]:
    """The plain loop (sync write + sync read) back to back for ``SECONDS``."""
    return measure_modes(path, return_delay, ("sync",))["sync"]


def measure_modes(
    path: str, return_delay: int | None, modes: tuple[str, ...]
) -> dict[str, dict[str, float]]:
    """The loop with each read mode ("sync": GroupSyncRead.txRxPacket, "fast": its
    fastSyncRead), interleaved loop by loop on one port, so every mode sees the same
    machine load; each mode's rate is its loops over the time spent in them."""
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
    durations: dict[str, list[float]] = {mode: [] for mode in modes}
    failures = dict.fromkeys(modes, 0)
    k = 0
    start = time.perf_counter()
    while time.perf_counter() - start < SECONDS * len(modes):
        mode = modes[k % len(modes)]
        write.clearParam()
        goal = 2048 + (k % 200)
        for i in IDS:
            write.addParam(i, list(proto.le_bytes(goal, 4)))
        t0 = time.perf_counter()
        write.txPacket()
        result = read.fastSyncRead() if mode == "fast" else read.txRxPacket()
        if result != sdk.COMM_SUCCESS:
            failures[mode] += 1
        durations[mode].append(time.perf_counter() - t0)
        k += 1
    port.closePort()
    return {
        mode: _summary(times, len(times), failures[mode], sum(times))
        for mode, times in durations.items()
    }


def _summary(durations: list[float], k: int, failures: int, elapsed: float) -> dict[str, float]:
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


def measure_p1(path: str) -> dict[str, float]:
    """The Protocol 1.0 loop: sync write of Goal Position(30), a READ of 36 per servo."""
    port = sdk.PortHandler(path)
    assert port.openPort() and port.setBaudRate(BAUD)
    ph = sdk.PacketHandler(1.0)
    for i in IDS:
        assert ph.write1ByteTxRx(port, i, 5, 0) == (sdk.COMM_SUCCESS, 0)  # Return Delay 0
    write = sdk.GroupSyncWrite(port, ph, 30, 2)
    durations: list[float] = []
    failures = 0
    k = 0
    start = time.perf_counter()
    while time.perf_counter() - start < SECONDS:
        write.clearParam()
        goal = 512 + (k % 200)
        for i in IDS:
            write.addParam(i, list(proto.le_bytes(goal, 2)))
        t0 = time.perf_counter()
        write.txPacket()
        for i in IDS:
            if ph.read2ByteTxRx(port, i, 36)[1] != sdk.COMM_SUCCESS:
                failures += 1
        durations.append(time.perf_counter() - t0)
        k += 1
    elapsed = time.perf_counter() - start
    port.closePort()
    return _summary(durations, k, failures, elapsed)


def run_p1_inprocess() -> dict[str, float]:
    servos = [SimServo1(i, "AX-12A", baudrate=BAUD) for i in IDS]
    server = PtyServer(servos, wire_timing=True, baudrate=BAUD)
    path = server.start()
    try:
        return measure_p1(path)
    finally:
        server.stop()


def serve_subprocess(wire_timing: bool) -> tuple[subprocess.Popen[str], str]:
    """``python -m sim`` with the six servos; returns the process and its pty path."""
    servos = ",".join(f"{i}:{m}" for i, m in zip(IDS, MODELS, strict=True))
    cmd = [sys.executable, "-m", "sim", "--servos", servos, "--baudrate", str(BAUD)]
    if wire_timing:
        cmd.append("--wire-timing")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, cwd=ROOT)
    assert proc.stdout is not None
    return proc, proc.stdout.readline().strip()


def run_subprocess(wire_timing: bool, return_delay: int | None) -> dict[str, float]:
    proc, path = serve_subprocess(wire_timing)
    try:
        return measure(path, return_delay)
    finally:
        proc.terminate()
        proc.communicate(timeout=10)


def run_fast_vs_sync(wire_timing: bool, return_delay: int | None) -> dict[str, dict[str, float]]:
    """Plain and fast sync read interleaved against one ``python -m sim`` process."""
    proc, path = serve_subprocess(wire_timing)
    try:
        return measure_modes(path, return_delay, ("sync", "fast"))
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
        "p1_ax12_inprocess_wire_1mbps_rdt0": run_p1_inprocess(),
    }
    # FAST_SYNC_READ against plain sync read: interleaved in one run each, same load.
    compare = {
        "wire_off": run_fast_vs_sync(False, None),
        "wire_1mbps_rdt0": run_fast_vs_sync(True, 0),
        "wire_1mbps_rdt_default": run_fast_vs_sync(True, None),  # factory 500 us
    }
    limit_rdt0 = theoretical_rate(BAUD, 0.0)
    limit_default = theoretical_rate(BAUD, 500.0)  # factory Return Delay Time 250 = 500 us
    for name, pair in compare.items():
        for mode, r in pair.items():
            results[f"{mode}_interleaved_{name}"] = r
    for name, r in results.items():
        print(
            f"{name:28s} {r['rate_hz']:8.1f} loops/s  rtt median {r['rtt_median_ms']:.3f} ms"
            f"  p99 {r['rtt_p99_ms']:.3f} ms  failures {r['failures']}/{r['loops']}"
        )
    fast_rdt0 = fast_theoretical_rate(BAUD, 0.0)
    fast_default = fast_theoretical_rate(BAUD, 500.0)
    p1_rdt0 = p1_theoretical_rate(BAUD, 0.0)
    print(
        f"wire limit at 1 Mbps: {limit_rdt0:.1f} loops/s (Return Delay 0), "
        f"{limit_default:.1f} loops/s (factory 500 us); {sum(sizes.values())} bytes a loop"
    )
    print(
        f"fast sync read wire limit: {fast_rdt0:.1f} loops/s (Return Delay 0), "
        f"{fast_default:.1f} loops/s (500 us); Protocol 1.0 (6 AX, a READ each): "
        f"{p1_rdt0:.1f} loops/s"
    )
    wire = results["process_wire_1mbps_rdt0"]
    summary = {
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
        "fast_bytes_per_loop": fast_loop_bytes(len(IDS)),
        "fast_theoretical_rate_hz_1mbps_rdt0": round(fast_rdt0, 1),
        "fast_theoretical_rate_hz_1mbps_rdt_default": round(fast_default, 1),
        **{f"fast_vs_sync_rate_{name}": _ratio(pair, "rate_hz") for name, pair in compare.items()},
        **{
            f"fast_vs_sync_median_rtt_{name}": _ratio(pair, "rate_at_median_rtt_hz")
            for name, pair in compare.items()
        },
        "fast_vs_sync_theoretical_1mbps_rdt0": round(fast_rdt0 / limit_rdt0, 3),
        "fast_vs_sync_theoretical_1mbps_rdt_default": round(fast_default / limit_default, 3),
        "p1_bytes_per_loop": p1_loop_bytes(len(IDS)),
        "p1_theoretical_rate_hz_1mbps_rdt0": round(p1_rdt0, 1),
        "p1_wire_timing_rate_vs_theoretical": round(
            results["p1_ax12_inprocess_wire_1mbps_rdt0"]["rate_hz"] / p1_rdt0, 3
        ),
    }
    emit("sim", summary)


def _ratio(pair: dict[str, dict[str, float]], key: str) -> float:
    """Fast over plain sync read for ``key``, from one interleaved run."""
    return round(pair["fast"][key] / pair["sync"][key], 3)


if __name__ == "__main__":
    main()
