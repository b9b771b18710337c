"""Fault counts that reconcile with the simulator (issue 14 item 10).

The simulator counts each injected fault once per status packet (drop, corrupt) and each
packet a dead servo receives (silenced). The controller's reply ledger counts each expected
status packet once, from the bytes that arrived, so the two agree; what can still differ
(a reply that came late on a loaded machine, a silent servo's sync writes) is bounded by
fields of the report, which these tests check. The reconciling runs use the real
dynamixel-sdk on the simulator's own clock (``tests/sim_time.py``: no reply is ever late
there, however busy the machine, so the counts must match exactly, ``late_max`` 0); the
last test makes replies late on purpose, over a real pty. The ledger's arithmetic is
checked by hand on a made-up sync read.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from controller.bus import ReplyLedger
from sim.faults import parse_fault_specs
from talkinghead.commands.sim_setup import server_for_head
from talkinghead.session import SayOptions
from tests.sim_time import say_on_sim_time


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


def _run(
    head_file: Callable[..., Path],
    jaw_csv: Callable[[float], Path],
    faults: list[str],
    extra: str = "",
) -> tuple[dict[str, Any], dict[str, Any]]:
    head = head_file(extra)
    options = SayOptions(trajectory=jaw_csv(2.0), head=head)
    result, stats = say_on_sim_time(options, faults=parse_fault_specs(faults), seed=7)
    replies = result.report["faults"]["replies"]
    assert replies["reconcile"]  # the report says how its counts map onto the sim's
    assert replies["late_max"] == 0  # nothing is late on the simulator's clock
    return replies, stats


@pytest.mark.slow
def test_dropped_replies_reconcile(
    head_file: Callable[..., Path], jaw_csv: Callable[[float], Path]
) -> None:
    replies, stats = _run(head_file, jaw_csv, ["drop=0.1"])
    totals, late = replies["totals"], replies["late_max"]
    injected = stats["faults"]["drop"]
    assert injected > 20
    assert totals["no_reply"] - late <= injected <= totals["no_reply"], (totals, late, injected)
    assert totals["corrupt"] == 0
    ours, sims = _expected(replies, stats)
    assert ours == sims, (ours, sims)  # the same unit: one per reply the servo owed
    for sid, servo in stats["servos"].items():
        own = servo["faults"].get("drop", 0)
        counted = replies["by_servo"].get(servo["name"], {}).get("no_reply", 0)
        assert counted - late <= own <= counted, (sid, own, counted)


@pytest.mark.slow
def test_corrupt_replies_reconcile(
    head_file: Callable[..., Path], jaw_csv: Callable[[float], Path]
) -> None:
    replies, stats = _run(head_file, jaw_csv, ["corrupt=0.1"])
    totals, late = replies["totals"], replies["late_max"]
    injected = stats["faults"]["corrupt"]
    assert injected > 20
    # One damaged packet is one failure, even when its damaged length field made the
    # SDK read into the next replies (those bytes are parsed again).
    assert totals["corrupt"] <= injected <= totals["corrupt"] + late, (totals, late, injected)
    assert totals["no_reply"] <= late
    ours, sims = _expected(replies, stats)
    assert ours == sims, (ours, sims)


@pytest.mark.slow
def test_silenced_packets_reconcile(
    head_file: Callable[..., Path], jaw_csv: Callable[[float], Path]
) -> None:
    replies, stats = _run(head_file, jaw_csv, [], "[sim.servos.upper_lip]\nstop_after = 60\n")
    silenced = stats["servos"]["3"]["faults"]["silenced"]
    silent = replies["silent"]["upper_lip"]
    late = replies["late_max"]
    # The sim counts the replies a dead servo owed; so does the report, from its last answer.
    assert silent["expected_replies"] - late <= silenced <= silent["expected_replies"]
    # Its replies that did not come: those it owed once silent, and any that came too
    # late for their read before (a loaded machine), which late_max bounds.
    no_reply = replies["by_servo"]["upper_lip"]["no_reply"]
    assert silent["expected_replies"] <= no_reply <= silent["expected_replies"] + late
    assert set(replies["silent"]) == {"upper_lip"}


def _expected(replies: dict[str, Any], stats: dict[str, Any]) -> tuple[int, int]:
    ours = sum(sum(v.values()) for v in replies["by_servo"].values())
    return ours, sum(int(s["replies_expected"]) for s in stats["servos"].values())


@pytest.mark.slow
def test_late_replies_are_never_taken_for_another_read() -> None:
    # Replies jittered by up to 6 ms against a 2 ms receive window: many come late and
    # land in the window of a later request to the same servo. Protocol 2.0 has no
    # sequence numbers; a reply whose data length does not fit the request is refused
    # (the SDK alone would hand back the wrong bytes, or index past a short reply).
    from controller.bus import ServoError
    from controller.config import load_head
    from controller.dynamixel import DynamixelBus

    server = server_for_head(None, faults=parse_fault_specs(["jitter=6ms"]), seed=3)
    path = server.start()
    try:
        head = load_head().with_bus(port=path, latency_timer_ms=0.0, retries=0)
        bus = DynamixelBus(head, torque_off_on_close=False)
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
