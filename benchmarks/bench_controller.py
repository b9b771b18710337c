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

Run: ``.venv/bin/python benchmarks/bench_controller.py``; the last line is JSON.
"""

from __future__ import annotations

import json
import time

import numpy as np

from controller import control_table as ct
from controller.config import load_head
from controller.dynamixel import DynamixelBus
from controller.mapping import ServoMap
from controller.player import Player
from controller.safety import SafetyLimiter
from controller.timeline import Timeline
from synthesis.types import Trajectory
from talkinghead.commands.sim_setup import server_for_head
from talkinghead.session import SIM_LATENCY_MS, SayOptions, say, split_sentences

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


def bench_bus(seconds: float = 3.0) -> dict[str, float]:
    head = load_head()
    server = server_for_head(None, wire_timing=True)
    port = server.start()
    try:
        bus = DynamixelBus(head.with_bus(port=port, latency_timer_ms=SIM_LATENCY_MS))
        bus.connect()
        bus.set_torque(True)
        rdt = bus.read_register(head.names[0], (9, 1)) * 2e-6  # Return Delay Time, 2 us units
        goals = {s.name: s.neutral for s in head.servos}
        n = 0
        start = time.perf_counter()
        while time.perf_counter() - start < seconds:
            bus.write_goals(goals)
            states = bus.read_states()
            n += 1
        elapsed = time.perf_counter() - start
        assert len(states) == len(head.servos)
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


def bench_loop(rate_hz: float, seconds: float = 3.0) -> dict[str, float]:
    head = load_head()
    head = head.with_bus(update_rate_hz=rate_hz)
    server = server_for_head(None, wire_timing=True)
    port = server.start()
    try:
        head = head.with_bus(port=port, latency_timer_ms=SIM_LATENCY_MS)
        bus = DynamixelBus(head)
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
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
