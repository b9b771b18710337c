"""Report accounting on the Protocol 1.0 head (issue 20 item 14): the ``late_max`` bound of
``faults.replies`` in the unit of the bus's protocol (the fault that ended a ``say`` run,
counted in its report, is tests/talkinghead/test_fault_counts_e2e.py).

A Protocol 1.0 status packet can be 6 bytes (a ping's answer, a write's acknowledgement), so
stray bytes from late replies are counted in 6-byte replies there, not in Protocol 2.0's 11.
Real pty, real dynamixel-sdk, the AX head (``controller/heads/ax12-mouth.toml``) served by the
simulator in this process; the ledger's arithmetic is also checked by hand.
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

import pytest

from controller.bus import ReplyLedger, ServoError
from controller.config import load_head
from controller.dxl import DynamixelBus
from sim.faults import parse_fault_specs
from tests.harness.sim import server_for_head

AX_HEAD = Path(__file__).resolve().parents[2] / "controller" / "heads" / "ax12-mouth.toml"


def test_late_max_counts_stray_bytes_in_the_protocols_shortest_reply() -> None:
    ledger = ReplyLedger(min_reply_bytes=6)  # Protocol 1.0: FF FF ID LEN ERR CHK
    ledger.stray_bytes, ledger.late_replies = 18, 1
    assert ledger.late_max == 1 + 3  # three late 6-byte acknowledgements, not two
    ledger.stray_bytes = 19
    assert ledger.late_max == 1 + 4  # a partial one rounds up
    assert ReplyLedger(stray_bytes=22).late_max == 2  # Protocol 2.0 default: 11 bytes
    assert ledger.as_dict()["min_reply_bytes"] == 6


@pytest.mark.slow
def test_the_bound_holds_on_the_ax_head_with_late_replies() -> None:
    # Replies jittered by up to 6 ms against a 2 ms receive window: many come late. With
    # no drop injected, every reply counted no_reply was a late one, so no_reply must not
    # exceed late_max (the report's bound: sim drop + silenced >= no_reply - late_max).
    head = load_head(AX_HEAD)
    server = server_for_head(head, faults=parse_fault_specs(["jitter=6ms"]), seed=1)
    path = server.start()
    try:
        bus = DynamixelBus.for_head(
            head.with_bus(port=path, latency_timer_ms=0.0, retries=0), torque_off_on_close=False
        )
        assert bus.faults.replies.min_reply_bytes == 6
        for _ in range(150):
            for call in (
                lambda: bus.ping("jaw"),  # 6-byte answer, then a model number read
                lambda: bus.write_register("jaw", "torque_enable", 0),  # 6-byte ack
                lambda: bus.read_register("jaw", "present_position"),  # 8 bytes
            ):
                with contextlib.suppress(ServoError):
                    call()
        time.sleep(0.05)  # the last late replies land; closing counts them as stray
        bus.close()
        ledger = bus.faults.replies
    finally:
        stats = server.stop()
    totals = ledger.totals()
    assert stats["faults"]["drop"] == 0 and stats["faults"]["silenced"] == 0
    assert sum(totals.values()) == stats["replies_expected"]  # one entry per owed reply
    assert totals["no_reply"] > 20  # the case did arise
    assert totals["no_reply"] <= ledger.late_max, (totals, ledger.as_dict())
