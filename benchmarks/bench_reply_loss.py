"""Reply loss against the 50 Hz loop: frames skipped, reads made, servos lost (issue 19 item 6).

Each head (the default X-series head, the Protocol 1.0 AX head) plays 5 s of a jaw-and-lips
trajectory through the player and the real dynamixel-sdk against ``talkinghead sim --head
HEAD --pty --fault drop=P`` in its own process (P = 0, 5, 10, 30 % of status packets never
sent; and ``jitter=30ms``), with the head file's receive allowance (``latency_timer_ms =
16``: a lost reply costs an attempt 34 ms, as with a USB adapter at its default latency).

Two loops in the same run, on the same simulator and seed:

- ``budget``: the player as it is: every frame's reads end within the frame
  (``Bus.frame_budget``), so a lost reply costs at most the rest of its frame;
- ``baseline``: the same player and bus with the budget switched off (every wait its full
  allowance, every retry made), as before.

Per run: frames sent and skipped (``skipped_pct`` of the frames due), frames late, the share
of servo states read back (``read_pct``), reads deferred for lack of the frame's time, servos
lost (``servo_lost`` events) and the drops the simulator injected.

Run: ``.venv/bin/python benchmarks/bench_reply_loss.py``; the last line is JSON.
"""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from envelope import emit

from controller.config import default_head_path, load_head
from controller.dxl import DynamixelBus
from controller.mapping import ServoMap
from controller.player import Player
from controller.safety import SafetyLimiter
from synthesis.timeline import Timeline
from synthesis.types import Trajectory

HEADS = {"default": default_head_path(), "ax12": default_head_path().parent / "ax12-mouth.toml"}
FAULTS = ("drop=0", "drop=0.05", "drop=0.1", "drop=0.3", "jitter=30ms")
SECONDS = 5.0


class _Unbudgeted(DynamixelBus):
    """The baseline: the frame's budget switched off (each wait its full allowance)."""

    def frame_budget(self, seconds: float | None) -> contextlib.AbstractContextManager[None]:
        return contextlib.nullcontext()


def _timeline(seconds: float) -> Timeline:
    t = np.arange(0.0, seconds + 1e-9, 0.01)
    values = np.zeros((t.size, 4))
    values[:, 3] = 0.5 - 0.5 * np.cos(2 * np.pi * 1.5 * t)  # jaw, 1.5 Hz
    values[:, 0] = 0.6 * values[:, 3]  # lips with it
    values[:, 1] = 0.3 * np.sin(2 * np.pi * 0.7 * t)
    timeline = Timeline()
    timeline.append(Trajectory(t, values))
    timeline.close()
    return timeline


def _run(path: Path, fault: str, budget: bool) -> dict[str, Any]:
    head = load_head(path)
    cmd = [sys.executable, "-m", "talkinghead", "sim", "--head", str(path), "--pty"]
    sim = subprocess.Popen(
        [*cmd, "--fault", fault, "--seed", "1"], stdout=subprocess.PIPE, text=True
    )
    try:
        assert sim.stdout is not None
        port = sim.stdout.readline().strip()
        kind = DynamixelBus if budget else _Unbudgeted
        bus = kind.for_head(head.with_bus(port=port))
        try:
            bus.connect()
            states = bus.read_states()
            limiter = SafetyLimiter(head.servos)
            limiter.reset([states[n].position if n in states else np.nan for n in head.names])
            bus.set_torque(True)
            player = Player(head, bus, ServoMap(head.servos), limiter)
            rec = player.play(_timeline(SECONDS), time.monotonic() + 0.1)
            measured = rec.array("measured")
            lost = bus.faults.counts.get("servo_lost", 0)
            deferred = bus.reads_deferred
        finally:
            bus.close()
    finally:
        sim.terminate()
        out, _ = sim.communicate(timeout=30)
    stats = json.loads(out.strip().splitlines()[-1])
    due = rec.frames_sent + rec.skipped
    return {
        "frames_sent": rec.frames_sent,
        "skipped": rec.skipped,
        "skipped_pct": round(100.0 * rec.skipped / max(due, 1), 1),
        "late": rec.late,
        "read_pct": round(100.0 * float(np.isfinite(measured).mean()), 1) if measured.size else 0,
        "reads_deferred": deferred,
        "servos_lost": lost,
        "injected": {k: v for k, v in stats["faults"].items() if v},
    }


def main() -> None:
    """Every head x fault, with and without the frame's budget; the JSON line last."""
    figures: dict[str, Any] = {}
    for name, path in HEADS.items():
        for fault in FAULTS:
            row = {}
            for label, budget in (("budget", True), ("baseline", False)):
                row[label] = _run(path, fault, budget)
                print(name, fault, label, json.dumps(row[label]), flush=True)
            row["skipped_ratio"] = round(
                (row["budget"]["skipped"] + 1) / (row["baseline"]["skipped"] + 1), 3
            )
            figures[f"{name}:{fault}"] = row
    emit("reply_loss", {"seconds": SECONDS, "rate_hz": 50, **figures})


if __name__ == "__main__":
    main()
