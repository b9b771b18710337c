"""One controller per port (issue 14 item 6), bounded bus calls (item 7) and clear scan
ranges (item 11), as the command line meets them: ``talkinghead say`` and ``scan`` in their
own processes, against the simulator's real pty with the real dynamixel-sdk."""

from __future__ import annotations

import json
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from controller.config import load_head
from sim import PtyServer

CLI = [sys.executable, "-m", "talkinghead"]
HEADER = "t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation"


@pytest.mark.slow
def test_a_second_controller_process_is_refused_naming_the_holder(
    pty: tuple[PtyServer, str], tmp_path: Path
) -> None:
    server, path = pty
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from controller.dxl.serial_port import open_exclusive; "
            f"p = open_exclusive({path!r}, 1000000); print('held', flush=True); "
            "sys.stdin.read()",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        csv = tmp_path / "t.csv"
        csv.write_text(f"{HEADER}\n0,0,0,0,0\n0.5,0,0,0,0.5\n", encoding="utf-8")
        report = tmp_path / "r.json"
        proc = subprocess.run(
            [*CLI, "say", "--trajectory", str(csv), "--bus", path, "--report", str(report)],
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        holder.communicate("", timeout=30)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert path in proc.stderr and f"pid {holder.pid}" in proc.stderr, proc.stderr
    data = json.loads(report.read_text(encoding="utf-8"))
    assert data["exit"]["action"] == "none (no bus)" and data["frames"]["sent"] == 0
    assert server.bus.packets_received == 0  # no goal, no torque: nothing reached the servos


def test_scan_ids_backwards_range_is_one_clear_line() -> None:
    proc = subprocess.run(
        [*CLI, "scan", "--port", "/dev/null", "--ids", "300-1"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()  # argparse's usage line, then the error
    assert "--ids" in lines[-1] and "300-1" in lines[-1] and "backwards" in lines[-1]
    assert "0..252" in lines[-1], proc.stderr


@pytest.mark.parametrize("ids", ["5-2", "0-253", "1,2,999", "-3", ""])
def test_scan_rejects_every_bad_id_list(ids: str) -> None:
    from talkinghead.commands.scan import _ids

    with pytest.raises(Exception, match="--ids"):
        _ids(ids)


def test_scan_accepts_ranges_and_lists() -> None:
    from talkinghead.commands.scan import _ids

    assert _ids("1-3") == [1, 2, 3] and _ids("7") == [7] and _ids("252,0") == [252, 0]


@pytest.mark.slow
def test_sigterm_ends_say_promptly_with_a_silent_servo(
    tmp_path: Path,
) -> None:
    # The jaw stops answering early; every bus call is bounded (latency <= 255 ms, retries
    # <= 10, the exit policy's deadline), so SIGTERM ends the run, exit policy and report
    # included, within the exit deadline plus a few transaction timeouts.
    head = tmp_path / "h.toml"
    from controller.config import default_head_path

    head.write_text(
        default_head_path().read_text(encoding="utf-8") + "\n[sim.servos.jaw]\nstop_after = 30\n",
        encoding="utf-8",
    )
    csv = tmp_path / "long.csv"
    csv.write_text(f"{HEADER}\n0,0,0,0,0\n30,0,0,0,0.5\n", encoding="utf-8")
    report = tmp_path / "r.json"
    proc = subprocess.Popen(
        [*CLI, "-v", "say", "--trajectory", str(csv), "--head", str(head), "--report", str(report)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stderr is not None
        deadline = time.monotonic() + 90
        seen = ""
        while "lost" not in seen and proc.poll() is None and time.monotonic() < deadline:
            if select.select([proc.stderr], [], [], 0.5)[0]:
                seen += proc.stderr.readline()
        assert "servo jaw lost" in seen, seen
        sent = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        _, rest = proc.communicate(timeout=60)
        took = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, seen + rest
    data = json.loads(report.read_text(encoding="utf-8"))
    assert data["exit"]["ended"] == "interrupted"
    assert data["torque"]["unconfirmed"] == ["jaw"], data["torque"]
    # A hang check, not a speed figure: the exit deadline plus generous slack for the
    # neutral move, the report and the interpreter's exit on a loaded machine.
    bound = load_head(head).bus.exit_deadline_s + 13.0
    assert took < bound, took
