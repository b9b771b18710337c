"""Servos that cannot be set up (issue 14 item 2), end to end: ``talkinghead say`` in a
subprocess with the in-process simulator, whose ``stop_after`` fault silences a servo in the
middle of its position-limit writes."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

CLI = [sys.executable, "-m", "talkinghead"]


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
