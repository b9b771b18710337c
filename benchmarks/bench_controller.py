"""Controller benchmark: servo update rate and jitter on the simulated bus, text to motion.

Against the simulator on a pty with wire timing on (1 Mbps, the six servos of the default
head), through the real dynamixel-sdk:

1. *Sustained rate*: frames of (sync write goals + sync read state) back to back for a few
   seconds; compared with the wire limit, the time the bytes of one frame and the servos'
   return delays take at 1 Mbps (10 bits a byte).
2. *Deadline loop*: the player at 50, 100 and 200 Hz for a few seconds each: jitter
   (send time minus deadline) p50/p99/max, late, skipped and overrun frames.
3. *Text to first servo frame*: ``say`` of a three-sentence text, the first run in this
   process (cold: imports, espeak and model set-up included) and a second (warm); with
   the baseline of synthesizing the whole text before moving (what streaming avoids).
4. *Exit policy*: ``torque_off`` confirmed servo by servo (write, then read Torque Enable
   back) on a clean bus and on one losing half its replies, against the baseline of a
   plain unconfirmed ``set_torque(False)`` on the clean bus, in the same run.
5. *Fast reads*: the same frame loop reading the state by FAST_BULK_READ of Indirect Data
   (load, velocity, position, temperature: one status packet, one return delay) and by
   plain sync read (one status packet and one return delay a servo), interleaved a
   quarter second at a time in one run on one bus; each beside its wire limit; and the
   200 Hz deadline loop with plain sync reads beside the (fast-read) one of item 2.
6. *Protocol 1.0*: six AX-12A servos, frames of one sync write and one READ a servo (1.0
   has no sync read), beside the 1.0 wire limit and the 2.0 frame's.

The ``bus`` figures are the plain sync read frame (``fast_read`` off), as before fast reads.

Run: ``.venv/bin/python benchmarks/bench_controller.py``; the last line is JSON.
"""

from __future__ import annotations

import time

import numpy as np
from envelope import emit

from controller import control_table as ct
from controller.config import load_head
from controller.dxl import DynamixelBus
from controller.mapping import ServoMap
from controller.player import Player
from controller.safety import SafetyLimiter
from synthesis.timeline import Timeline
from synthesis.types import Trajectory
from talkinghead.stages.producer import split_sentences
from talkinghead.stages.say import SayOptions, say
from talkinghead.stages.simulator import SIM_LATENCY_MS, server_for_head

TEXTS = (
    "Dobrý den, jak se máte? Dnes je krásný den. Pojďme se projít do parku.",
    "Ahoj, co děláš? Venku prší už od rána. Vezmi si s sebou deštník.",
    "Kolik je hodin? Vlak odjíždí v osm večer. Musíme si pospíšit na nádraží.",
)
"""Three texts of like length, so no run reuses another's synthesis."""
BAUD = 1_000_000


def wire_limit_hz(n_servos: int, return_delay_s: float) -> tuple[float, float]:
    """Frames/s the wire allows for one sync write + one sync read of the state block."""
    goal_len = ct.GOAL_POSITION[1]
    state_len = ct.STATE_BLOCK[1]
    sync_write = 14 + n_servos * (1 + goal_len)  # header..CRC, per servo ID + data
    sync_read = 14 + n_servos  # the instruction, one ID a servo
    status = n_servos * (11 + state_len)  # one status packet a servo
    wire_s = (sync_write + sync_read + status) * 10 / BAUD
    return 1.0 / wire_s, 1.0 / (wire_s + n_servos * return_delay_s)


def wire_limit_fast_hz(n_servos: int, return_delay_s: float, bulk: bool) -> float:
    """Frames/s the wire allows for a sync write + one FAST_SYNC/BULK_READ of Indirect Data."""
    sync_write = 14 + n_servos * (1 + ct.GOAL_POSITION[1])
    request = 10 + 5 * n_servos if bulk else 14 + n_servos  # bulk: ID, address 2, length 2
    status = 8 + n_servos * (ct.FAST_STATE_LENGTH + 4)  # one header; a part: ERR ID data CRC
    wire_s = (sync_write + request + status) * 10 / BAUD
    return 1.0 / (wire_s + return_delay_s)  # only the first part waits its return delay


def wire_limit_1_hz(n_servos: int, return_delay_s: float) -> float:
    """Frames/s the wire allows in Protocol 1.0: a sync write + one READ of 6 bytes a servo."""
    size = ct.REGISTERS_1["goal_position"][1]
    sync_write = 8 + n_servos * (1 + size)  # FF FF FE LEN INST ADDR LEN (ID data)... CHK
    read = 8 + 6 + ct.STATE_BLOCK_1[1]  # READ instruction, status with 6 bytes of data
    wire_s = (sync_write + n_servos * read) * 10 / BAUD
    return 1.0 / (wire_s + n_servos * return_delay_s)


def _frames(bus: DynamixelBus, goals: dict[str, int], seconds: float) -> tuple[int, float]:
    n = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        bus.write_goals(goals)
        states = bus.read_states()
        n += 1
    assert len(states) == len(goals), states
    return n, time.perf_counter() - start


def bench_fast_read(seconds: float = 4.0) -> dict[str, object]:
    """FAST_BULK_READ of Indirect Data vs plain sync read, interleaved on one bus."""
    head = load_head()
    server = server_for_head(None, wire_timing=True)
    port = server.start()
    try:
        bus = DynamixelBus.for_head(head.with_bus(port=port, latency_timer_ms=SIM_LATENCY_MS))
        bus.connect()
        bus.set_torque(True)
        mode = bus.read_mode
        rdt = bus.read_register(head.names[0], "return_delay_time") * 2e-6
        goals = {s.name: s.neutral for s in head.servos}
        totals = {"fast": [0, 0.0], "sync": [0, 0.0]}
        chunk = 0.25
        for _ in range(int(seconds / (2 * chunk))):
            for label, enabled in (("fast", True), ("sync", False)):
                bus.fast_read_enabled = enabled
                n, took = _frames(bus, goals, chunk)
                totals[label][0] += n
                totals[label][1] += took
        faults = sum(bus.faults.counts.values())
        bus.close()
    finally:
        stats = server.stop()
    fast_hz = totals["fast"][0] / totals["fast"][1]
    sync_hz = totals["sync"][0] / totals["sync"][1]
    _, sync_wire = wire_limit_hz(len(head.servos), rdt)
    fast_wire = wire_limit_fast_hz(len(head.servos), rdt, bulk=mode == "fast_bulk_read")
    return {
        "mode": mode,
        "fast_hz": fast_hz,
        "sync_hz": sync_hz,
        "fast_vs_sync_ratio": fast_hz / sync_hz,
        "fast_wire_limit_hz": fast_wire,
        "sync_wire_limit_hz": sync_wire,
        "wire_limit_ratio": fast_wire / sync_wire,
        "fast_reads": stats["instructions"].get(mode, 0),
        "faults": faults,
    }


def bench_protocol1(seconds: float = 3.0) -> dict[str, float]:
    """Six AX-12A on a Protocol 1.0 bus: sync write + one READ a servo, against the wire."""
    from controller.config import head_from_dict

    servos = [
        {"name": f"ax{i}", "id": i, "model": "AX-12A", "neutral": 512, "min": 400, "max": 620}
        | {"map": {"jaw_rotation": 1.0}}
        for i in range(1, 7)
    ]
    head = head_from_dict({"bus": {"protocol": 1, "port": "sim"}, "servos": servos})
    server = server_for_head(head, wire_timing=True)
    port = server.start()
    try:
        bus = DynamixelBus.for_head(head.with_bus(port=port, latency_timer_ms=SIM_LATENCY_MS))
        bus.connect()
        bus.set_torque(True)
        rdt = bus.read_register("ax1", "return_delay_time") * 2e-6
        n, took = _frames(bus, {s.name: s.neutral for s in head.servos}, seconds)
        faults = sum(bus.faults.counts.values())
        bus.close()
    finally:
        server.stop()
    _, wire_2 = wire_limit_hz(len(servos), rdt)
    wire_1 = wire_limit_1_hz(len(servos), rdt)
    return {
        "read_mode": bus.read_mode,
        "sustained_hz": n / took,
        "wire_limit_hz": wire_1,
        "ratio_to_wire_limit": n / took / wire_1,
        "protocol2_wire_limit_hz": wire_2,
        "wire_limit_vs_protocol2": wire_1 / wire_2,
        "faults": faults,
    }


def bench_bus(seconds: float = 3.0) -> dict[str, float]:
    head = load_head().with_bus(fast_read=False)  # the plain sync read frame
    server = server_for_head(None, wire_timing=True)
    port = server.start()
    try:
        bus = DynamixelBus.for_head(head.with_bus(port=port, latency_timer_ms=SIM_LATENCY_MS))
        bus.connect()
        bus.set_torque(True)
        rdt = bus.read_register(head.names[0], "return_delay_time") * 2e-6  # 2 us units
        n, elapsed = _frames(bus, {s.name: s.neutral for s in head.servos}, seconds)
        faults = sum(bus.faults.counts.values())
        bus.close()
    finally:
        server.stop()
    bytes_hz, wire_hz = wire_limit_hz(len(head.servos), rdt)
    rate = n / elapsed
    return {
        "sustained_hz": rate,
        "frame_ms": 1e3 / rate,
        "wire_limit_hz": wire_hz,
        "wire_limit_bytes_only_hz": bytes_hz,
        "return_delay_us": rdt * 1e6,
        "ratio_to_wire_limit": rate / wire_hz,
        "faults": faults,
    }


def bench_loop(rate_hz: float, seconds: float = 3.0, fast_read: bool = True) -> dict[str, float]:
    head = load_head()
    head = head.with_bus(update_rate_hz=rate_hz, fast_read=fast_read)
    server = server_for_head(None, wire_timing=True)
    port = server.start()
    try:
        head = head.with_bus(port=port, latency_timer_ms=SIM_LATENCY_MS)
        bus = DynamixelBus.for_head(head)
        bus.connect()
        bus.set_torque(True)
        t = np.arange(0, seconds + 1e-9, 0.01)
        values = np.zeros((t.size, 4))
        values[:, 3] = 0.5 - 0.5 * np.cos(2 * np.pi * 2 * t)
        timeline = Timeline()
        timeline.append(Trajectory(t, values))
        timeline.close()
        limiter = SafetyLimiter(head.servos)
        limiter.reset()
        player = Player(head, bus, ServoMap(head.servos), limiter)
        rec = player.play(timeline, time.monotonic())
        bus.close()
    finally:
        server.stop()
    jitter = rec.jitter_ms()
    work = np.asarray(rec.work) * 1e3
    return {
        "rate_hz": rate_hz,
        "frames": rec.frames_sent,
        "late": rec.late,
        "skipped": rec.skipped,
        "overruns": rec.overruns,
        "jitter_p50_ms": jitter["p50"],
        "jitter_p99_ms": jitter["p99"],
        "jitter_max_ms": jitter["max"],
        "work_p50_ms": float(np.percentile(work, 50)),
    }


def bench_first_motion() -> dict[str, float]:
    out: dict[str, float] = {}
    for label, text in (("cold", TEXTS[0]), ("warm", TEXTS[1])):
        result = say(SayOptions(text=text))
        assert result.error is None, result.error
        out[f"first_motion_{label}_s"] = result.report["time_to_first_motion_s"]
        out["audio_s"] = result.report["audio_duration_s"]
    from synthesis.models import load_model
    from synthesis.pipeline import text_to_utterance

    model = load_model(None)
    sentences = split_sentences(TEXTS[2])
    start = time.perf_counter()
    model.trajectory(text_to_utterance(sentences[0], "cs"), fps=100.0)
    out["synthesize_first_sentence_s"] = time.perf_counter() - start
    for sentence in sentences[1:]:
        model.trajectory(text_to_utterance(sentence, "cs"), fps=100.0)
    out["synthesize_all_first_s"] = time.perf_counter() - start
    return out


def bench_exit_policy(repeats: int = 20) -> dict[str, float]:
    """Seconds to leave six servos torque-off: confirmed (clean, drop=0.5) vs unconfirmed."""
    from controller.exit_policy import apply_exit_policy
    from sim.faults import parse_fault_specs

    head = load_head()
    out: dict[str, float] = {}
    for label, faults in (("clean", []), ("drop50", ["drop=0.5"])):
        server = server_for_head(None, faults=parse_fault_specs(faults), seed=1)
        port = server.start()
        times, attempts, unconfirmed = [], 0, 0
        try:
            for _ in range(repeats):
                bus = DynamixelBus.for_head(
                    head.with_bus(port=port, latency_timer_ms=SIM_LATENCY_MS)
                )
                for name in head.names:  # torque on, retried until it takes
                    bus.write_register(name, "torque_enable", 1, retries=20)
                start = time.perf_counter()
                outcome = apply_exit_policy(
                    bus, "torque_off", player=None, port_gone=False, deadline_s=2.0
                )
                times.append(time.perf_counter() - start)
                attempts += sum(s.attempts for s in outcome.servos.values())
                unconfirmed += len(outcome.unconfirmed)
            if label == "clean":
                plain = []
                for _ in range(repeats):
                    bus = DynamixelBus.for_head(
                        head.with_bus(port=port, latency_timer_ms=SIM_LATENCY_MS)
                    )
                    bus.set_torque(True)
                    start = time.perf_counter()
                    bus.set_torque(False)
                    plain.append(time.perf_counter() - start)
                    bus.close(torque_off=False)
                out["unconfirmed_clean_s"] = float(np.median(plain))
        finally:
            server.stop()
        out[f"confirmed_{label}_s"] = float(np.median(times))
        out[f"attempts_per_servo_{label}"] = attempts / (repeats * len(head.names))
        out[f"unconfirmed_servos_{label}"] = unconfirmed
    out["confirm_cost_ratio"] = out["confirmed_clean_s"] / out["unconfirmed_clean_s"]
    return out


def main() -> None:
    figures: dict[str, object] = {}
    bus = bench_bus()
    print(
        f"sustained: {bus['sustained_hz']:.0f} frames/s ({bus['frame_ms']:.2f} ms a frame); "
        f"wire limit {bus['wire_limit_hz']:.0f} Hz with {bus['return_delay_us']:.0f} us return "
        f"delay ({bus['wire_limit_bytes_only_hz']:.0f} Hz bytes only); "
        f"ratio {bus['ratio_to_wire_limit']:.2f}"
    )
    figures["bus"] = bus
    loops = []
    for rate in (50.0, 100.0, 200.0):
        loop = bench_loop(rate)
        loops.append(loop)
        print(
            f"loop {rate:.0f} Hz: {loop['frames']} frames, jitter p50 {loop['jitter_p50_ms']:.2f}"
            f" p99 {loop['jitter_p99_ms']:.2f} max {loop['jitter_max_ms']:.2f} ms, late "
            f"{loop['late']}, skipped {loop['skipped']}, overruns {loop['overruns']}"
        )
    figures["loops"] = loops
    first = bench_first_motion()
    print(
        f"text to first servo frame: cold {first['first_motion_cold_s']:.2f} s, warm "
        f"{first['first_motion_warm_s']:.2f} s; synthesizing the whole text first would "
        f"take {first['synthesize_all_first_s']:.2f} s (first sentence alone "
        f"{first['synthesize_first_sentence_s']:.2f} s)"
    )
    figures["first_motion"] = first
    # What streaming saves: waiting for the first sentence instead of the whole text.
    figures["streaming_wait_ratio"] = (
        first["synthesize_first_sentence_s"] / first["synthesize_all_first_s"]
    )
    exits = bench_exit_policy()
    print(
        f"exit policy torque_off, 6 servos: confirmed {exits['confirmed_clean_s'] * 1e3:.1f} ms "
        f"(plain unconfirmed {exits['unconfirmed_clean_s'] * 1e3:.1f} ms, ratio "
        f"{exits['confirm_cost_ratio']:.2f}); with half the replies lost "
        f"{exits['confirmed_drop50_s'] * 1e3:.0f} ms, {exits['attempts_per_servo_drop50']:.1f} "
        f"attempts a servo, {exits['unconfirmed_servos_drop50']:.0f} unconfirmed"
    )
    figures["exit_policy"] = exits
    fast = bench_fast_read()
    print(
        f"state read, 6 servos at 1 Mbps: {fast['mode']} {fast['fast_hz']:.0f} frames/s vs "
        f"plain sync read {fast['sync_hz']:.0f} (ratio {fast['fast_vs_sync_ratio']:.2f}); "
        f"wire limits {fast['fast_wire_limit_hz']:.0f} vs {fast['sync_wire_limit_hz']:.0f} Hz"
    )
    # The deadline loop at 200 Hz (5 ms a frame) with plain sync reads, beside the fast one
    # above (the loops use fast reads, the default).
    sync_200 = bench_loop(200.0, fast_read=False)
    fast_200 = next(loop for loop in loops if loop["rate_hz"] == 200.0)
    fast["loop_200hz"] = {
        label: {k: loop[k] for k in ("frames", "late", "skipped", "overruns", "work_p50_ms")}
        for label, loop in (("fast", fast_200), ("sync", sync_200))
    }
    print(
        f"loop 200 Hz with plain sync read: late {sync_200['late']}, skipped "
        f"{sync_200['skipped']}, overruns {sync_200['overruns']}, work p50 "
        f"{sync_200['work_p50_ms']:.2f} ms (fast: late {fast_200['late']}, overruns "
        f"{fast_200['overruns']}, work p50 {fast_200['work_p50_ms']:.2f} ms)"
    )
    figures["fast_read"] = fast
    one = bench_protocol1()
    print(
        f"Protocol 1.0, 6 AX-12A: {one['sustained_hz']:.0f} frames/s ({one['read_mode']} a "
        f"servo); wire limit {one['wire_limit_hz']:.0f} Hz vs Protocol 2.0's "
        f"{one['protocol2_wire_limit_hz']:.0f} Hz (ratio {one['wire_limit_vs_protocol2']:.2f})"
    )
    figures["protocol1"] = one
    emit("controller", figures)


if __name__ == "__main__":
    main()
