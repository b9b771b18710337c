"""A reply budget inside the frame (issue 19 item 6): lost replies cost at most the rest of
their frame, goals go out every frame, and 10 % reply loss skips no more frames than a
clean bus does (plus 5 % of the frames), on the default head (X series, fast reads) and the
AX head (Protocol 1.0, a READ a servo).

Real pty, real dynamixel-sdk, the simulator in this process dropping a tenth of its status
packets; the head file's receive allowance (16 ms: a lost reply waits 34 ms without the
budget). The skip bound is taken against a clean run in the same test, so what a loaded
machine costs both runs cancels (a pair a load burst hit only on one side is run again, up to
3 pairs); the rest are counts (goal writes the simulator received,
replies it dropped against the ledger), whatever the machine's speed.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from controller.config import default_head_path, load_head
from controller.dxl import DynamixelBus
from controller.mapping import ServoMap
from controller.player import Player
from controller.safety import SafetyLimiter
from sim.faults import parse_fault_specs
from synthesis.timeline import Timeline
from synthesis.types import Trajectory
from tests.harness.sim import server_for_head

AX_HEAD = default_head_path().parent / "ax12-mouth.toml"
SECONDS = 4.0


def _timeline() -> Timeline:
    t = np.arange(0.0, SECONDS + 1e-9, 0.01)
    values = np.zeros((t.size, 4))
    values[:, 3] = 0.5 - 0.5 * np.cos(2 * np.pi * 1.5 * t)
    values[:, 0] = 0.6 * values[:, 3]
    timeline = Timeline()
    timeline.append(Trajectory(t, values))
    timeline.close()
    return timeline


def _play(path: Path, faults: list[str]) -> dict[str, Any]:
    head = load_head(path)
    server = server_for_head(head, faults=parse_fault_specs(faults), seed=11)
    port = server.start()
    try:
        bus = DynamixelBus.for_head(head.with_bus(port=port))  # the head's own 16 ms latency timer
        try:
            bus.connect()
            states = bus.read_states()
            limiter = SafetyLimiter(head.servos)
            limiter.reset([states[n].position for n in head.names])
            bus.set_torque(True)
            writes_before = server.bus.stats()["instructions"].get("sync_write", 0)
            rec = Player(head, bus, ServoMap(head.servos), limiter).play(
                _timeline(), time.monotonic() + 0.05
            )
            writes = server.bus.stats()["instructions"].get("sync_write", 0) - writes_before
            lost = bus.faults.counts.get("servo_lost", 0)
        finally:
            bus.close()
        # After close: closing writes too (the Bus Watchdog set back to 0), whose replies
        # the simulator may drop like any other.
        replies = bus.faults.replies.as_dict()
    finally:
        stats = server.stop()
    return {
        "sent": rec.frames_sent,
        "due": rec.frames_sent + rec.skipped,
        "skipped": rec.skipped,
        "goal_writes": writes,
        "lost": lost,
        "replies": replies,
        "drops": stats["faults"]["drop"],
    }


@pytest.mark.slow
@pytest.mark.parametrize("path", [default_head_path(), AX_HEAD], ids=["default", "ax12"])
def test_ten_percent_reply_loss_skips_at_most_five_percent_more_frames(path: Path) -> None:
    pairs = []
    # A clean run and a lossy one back to back. A load burst during only the lossy run
    # skips frames the budget cannot save, so a pair over the bound is run again (up to 3
    # pairs): a missing budget (about 40 % skipped) fails every pair; a burst, not all.
    for _ in range(3):
        clean = _play(path, [])
        lossy = _play(path, ["drop=0.1"])
        pairs.append((clean["skipped"], lossy["skipped"], lossy["due"]))
        assert lossy["drops"] > 50  # the case arose
        # Goals every frame, reads or no reads: one sync write of goals a frame sent.
        for run in (clean, lossy):
            assert run["goal_writes"] == run["sent"], run
        assert lossy["lost"] == 0  # no servo is taken for dead for a few lost replies
        # Every drop the simulator made is a reply the ledger counted as not come.
        totals, late = lossy["replies"]["totals"], lossy["replies"]["late_max"]
        assert totals["no_reply"] - late <= lossy["drops"] <= totals["no_reply"]
        # A lost reply costs at most the rest of its frame: beyond what the machine costs a
        # clean run, at most 5 % of the frames due are skipped.
        if lossy["skipped"] <= clean["skipped"] + 0.05 * lossy["due"]:
            return
    pytest.fail(f"over the bound in every pair (clean, lossy skipped, due): {pairs}")
