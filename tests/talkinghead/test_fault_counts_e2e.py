"""Fault counts of ``say``'s report that reconcile with the simulator (issue 14 item 10), and
the fault that ended a run counted (issue 20 item 14).

The simulator counts each injected fault once per status packet (drop, corrupt) and each
packet a dead servo receives (silenced). The controller's reply ledger counts each expected
status packet once, from the bytes that arrived, so the two agree. The reconciling runs use
the real dynamixel-sdk on the simulator's own clock (``tests/harness/sim_time.py``: no reply is
ever late there, however busy the machine, so the counts must match exactly, ``late_max`` 0);
the unplug runs the AX head (``controller/heads/ax12-mouth.toml``) on a real pty.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from sim.faults import parse_fault_specs
from talkinghead.stages.say import SayOptions, say
from tests.harness.sim_time import say_on_sim_time

AX_HEAD = Path(__file__).resolve().parents[2] / "controller" / "heads" / "ax12-mouth.toml"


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
def test_an_unplug_is_counted_in_the_reports_faults(tmp_path: Path) -> None:
    head = tmp_path / "ax-unplug.toml"
    text = AX_HEAD.read_text(encoding="utf-8")
    head.write_text(text + "\n[sim.faults]\nunplug_at = 1.0\n", encoding="utf-8")
    long_text = "Dobrý den, jak se máte? " * 4
    result = say(SayOptions(text=long_text, head=head))
    report = result.report
    assert report["exit"]["ended"] == "bus_fault" and report["sim"]["faults"]["unplug"] == 1
    assert report["faults"]["counts"] == {"port_gone": 1}, report["faults"]
    assert report["faults"]["total"] == 1
    last = report["faults"]["events"][-1]
    assert last["kind"] == "port_gone" and "went away" in last["message"]
