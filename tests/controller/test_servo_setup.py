"""Servos that cannot be set up (issue 14 item 2): never left limp silently.

The unit tests drive :func:`controller.servo_setup.setup_servo` on the recording fake bus
(standing in for the serial bus) to force a failure at an exact step; the end-to-end tests
run ``talkinghead say`` in a subprocess with the in-process simulator, whose ``stop_after``
fault silences a servo in the middle of its position-limit writes.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from controller.bus import ServoError
from controller.config import load_head
from controller.servo_setup import SetupProgress, setup_servo
from tests.controller.fakes import FakeClock, RecordingBus

HEAD = load_head()
CLI = [sys.executable, "-m", "talkinghead"]


class _FailsAt(RecordingBus):
    """The fake bus whose writes to one register of one servo time out."""

    def __init__(self, servo: str, register: str) -> None:
        super().__init__(HEAD.names, FakeClock(), work=0.01)
        self.fail = (servo, register)
        for name in HEAD.names:
            self.registers[name]["operating_mode"] = 3

    def write_register(self, name: str, register: str, value: int, **kw: object) -> None:
        if (name, register) == self.fail:
            raise ServoError(name, "timeout", "fake: no reply")
        super().write_register(name, register, value)


def test_a_powered_servo_lost_during_limit_writes_gets_its_torque_back() -> None:
    bus = _FailsAt("jaw", "min_position_limit")
    bus.torque["jaw"] = True  # powered when we came (e.g. a previous run held it)
    written, failure, kind = setup_servo(bus, HEAD.servo("jaw"), retries=3, deadline_s=0.5)
    assert not written and kind == "servo_lost" and failure is not None
    assert failure.stage == "limits"
    assert (failure.torque, failure.confirmed) == ("on", True)
    assert bus.torque["jaw"] is True  # torque went off for the EEPROM, and came back
    assert bus.faults.counts == {"timeout": 1}


def test_an_unpowered_servo_stays_off_and_says_so() -> None:
    bus = _FailsAt("jaw", "max_position_limit")
    _, failure, _ = setup_servo(bus, HEAD.servo("jaw"), retries=3, deadline_s=0.5)
    assert failure is not None and (failure.torque, failure.confirmed) == ("off", True)


def test_a_silent_servo_is_a_ping_failure_never_touched() -> None:
    bus = _FailsAt("jaw", "none")
    bus.silent = {"jaw"}

    def silent_ping(name: str, *, retries: int | None = None) -> int:
        raise ServoError(name, "timeout", "fake: no reply")

    bus.ping = silent_ping  # type: ignore[method-assign]
    _, failure, kind = setup_servo(bus, HEAD.servo("jaw"), retries=3, deadline_s=0.5)
    assert failure is not None and failure.stage == "ping" and failure.torque == "unknown"
    assert bus.transactions == 0 and kind == "servo_lost"


@pytest.mark.parametrize("register", ["torque_enable", "max_position_limit"])
def test_an_interrupt_inside_setup_leaves_what_to_restore_in_the_callers_progress(
    register: str,
) -> None:
    # Ctrl-C / SIGTERM land between any two statements, inside a transaction too: on the
    # torque-off write itself (sent, perhaps, its reply never read) or on a limit write
    # after it. Either way the caller's progress says the servo had torque and may be off.
    class Interrupted(_FailsAt):
        def write_register(self, name: str, reg: str, value: int, **kw: object) -> None:
            if (name, reg) == self.fail:
                raise KeyboardInterrupt
            super().write_register(name, reg, value)

    bus = Interrupted("jaw", register)
    bus.torque["jaw"] = True
    progress = SetupProgress()
    with pytest.raises(KeyboardInterrupt):
        setup_servo(bus, HEAD.servo("jaw"), retries=3, deadline_s=0.5, progress=progress)
    assert progress.before is True and progress.switched_off and progress.to_restore
    assert progress.acknowledged_off is (register != "torque_enable")


def test_a_servo_found_unpowered_has_nothing_to_restore() -> None:
    bus = _FailsAt("jaw", "none")  # every write works; jaw's torque was off before the run
    progress = SetupProgress()
    written, failure, _ = setup_servo(
        bus, HEAD.servo("jaw"), retries=3, deadline_s=0.5, progress=progress
    )
    assert written and failure is None and progress.switched_off
    assert progress.before is False and not progress.to_restore


def _say(head: Path, csv: Path, report: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*CLI, "say", "--trajectory", str(csv), "--head", str(head), "--report", str(report)],
        capture_output=True,
        text=True,
        timeout=120,
    )


# lower_lip (ID 2) at connect: ping, hardware error status, torque, operating mode, max and
# min limit (6 packets; the fresh sim's limits differ from the head's), then torque off
# (7, acknowledged), then the limit writes: silent from packet 8 on.
SILENT_IN_LIMIT_WRITES = "[sim.servos.lower_lip]\nstop_after = 7\n"


@pytest.mark.slow
@pytest.mark.parametrize("degraded", [False, True])
def test_setup_failure_warns_reports_and_fails_unless_degraded_is_allowed(
    degraded: bool,
    head_file: Callable[..., Path],
    jaw_csv: Callable[[float], Path],
    tmp_path: Path,
) -> None:
    replace = {"allow_degraded = false": "allow_degraded = true"} if degraded else {}
    head = head_file(SILENT_IN_LIMIT_WRITES, replace=replace)
    report = tmp_path / "r.json"
    proc = _say(head, jaw_csv(1.0), report)
    assert "Traceback" not in proc.stderr
    warnings = [line for line in proc.stderr.splitlines() if line.startswith("WARNING")]
    assert len(warnings) == 1 and "lower_lip" in warnings[0], proc.stderr
    assert "could not be set up" in warnings[0] and "torque off" in warnings[0]
    data = json.loads(report.read_text(encoding="utf-8"))
    (failure,) = data["setup"]["failures"]
    assert failure["servo"] == "lower_lip" and failure["stage"] == "limits"
    # Its torque-off was acknowledged before it went silent: off, as the sim confirms.
    assert failure["torque"] == "off"
    assert data["sim"]["servos"]["2"]["torque_enable"] == 0
    assert data["faults"]["lost_servos"] == ["lower_lip"]
    assert data["exit"]["ended"] == "finished"
    if degraded:
        assert proc.returncode == 0, proc.stderr
    else:
        assert proc.returncode == 1
        assert "allow_degraded" in proc.stderr and "lower_lip" in proc.stderr
