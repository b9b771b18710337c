"""Fault counts that reconcile with the simulator (issue 14 item 10).

The simulator counts each injected fault once per status packet (drop, corrupt) and each
packet a dead servo receives (silenced). The controller's reply ledger counts each expected
status packet once, from the bytes that arrived, so the two agree; what can still differ
(a reply that came late on a loaded machine, a silent servo's sync writes) is bounded by
fields of the report. The reconciling ``say`` runs are the app layer's
(tests/talkinghead/test_fault_counts_e2e.py); here the ledger's arithmetic is checked by hand
on a made-up sync read, and replies are made late on purpose over a real pty.
"""

from __future__ import annotations

import contextlib

import pytest

from controller.bus import ReplyLedger
from sim.faults import parse_fault_specs
from tests.harness.sim import server_for_head


def test_sync_read_ledger_by_hand() -> None:
    # Four servos asked in the order a, b, c, d; every reply is 21 bytes. a's came damaged
    # (21 bytes that parsed to nothing), b's parsed and ended at byte 42, c sent nothing,
    # d's parsed and ended at byte 63, the last byte received.
    ledger = ReplyLedger()
    ledger.sync_read(["a", "b", "c", "d"], [(42, "b"), (63, "d")], received=63, size=21)
    assert ledger.outcomes["a"] == {"answered": 0, "no_reply": 0, "corrupt": 1}
    assert ledger.outcomes["b"]["answered"] == 1 and ledger.outcomes["d"]["answered"] == 1
    assert ledger.outcomes["c"] == {"answered": 0, "no_reply": 1, "corrupt": 0}
    assert ledger.packets == {"a": 1, "b": 1, "c": 1, "d": 1}


def test_trailing_gap_and_silence_bounds_by_hand() -> None:
    ledger = ReplyLedger()
    # a and b answered; then c's reply is damaged (21 bytes after b's end at 42).
    ledger.sync_read(["a", "b", "c"], [(21, "a"), (42, "b")], received=63, size=21)
    assert ledger.totals() == {"answered": 2, "no_reply": 0, "corrupt": 1}
    # Then c goes silent: a sync write reaches it, then two reads go unanswered.
    ledger.sent("c", expects_reply=False)
    for _ in range(2):
        ledger.sent("c", expects_reply=True)
        ledger.outcome("c", "no_reply")
    silent = ledger.as_dict()["silent"]["c"]
    # It owed two replies since its last answer, and was sent three packets.
    assert silent == {"expected_replies": 2, "packets": 3}
    ledger.stray_bytes, ledger.late_replies = 23, 1
    assert ledger.late_max == 1 + 3  # 23 stray bytes are at most 3 replies of >= 11 bytes


@pytest.mark.slow
def test_late_replies_are_never_taken_for_another_read() -> None:
    # Replies jittered by up to 6 ms against a 2 ms receive window: many come late and
    # land in the window of a later request to the same servo. Protocol 2.0 has no
    # sequence numbers; a reply whose data length does not fit the request is refused
    # (the SDK alone would hand back the wrong bytes, or index past a short reply).
    from controller.bus import ServoError
    from controller.config import load_head
    from controller.dxl import DynamixelBus

    server = server_for_head(None, faults=parse_fault_specs(["jitter=6ms"]), seed=3)
    path = server.start()
    try:
        head = load_head().with_bus(port=path, latency_timer_ms=0.0, retries=0)
        bus = DynamixelBus.for_head(head, torque_off_on_close=False)
        wrong = answered = 0
        for _ in range(150):
            for register, expected in (("model_number", 1020), ("torque_enable", 0)):
                try:
                    value = bus.read_register("jaw", register)
                except ServoError:
                    continue
                answered += 1
                wrong += value != expected
            with contextlib.suppress(ServoError):
                bus.ping("jaw")  # three bytes of data: a short reply here must not crash
        ledger = bus.faults.replies
        bus.close()
    finally:
        server.stop()
    assert wrong == 0 and answered > 0
    assert ledger.late_replies > 0  # the case did arise, and was counted
