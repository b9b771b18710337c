"""One controller per port (issue 14 item 6), bounded bus calls (item 7) and clear scan
ranges (item 11), against the simulator's real pty with the real dynamixel-sdk."""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from controller.bus import BusDisconnected, PortGone, PortInUse
from controller.config import load_head
from controller.dxl import DynamixelBus
from controller.dxl.serial_port import lock_holder
from sim import PtyServer
from tests.harness.sim import server_for_head

CLI = [sys.executable, "-m", "talkinghead"]
HEADER = "t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation"


@pytest.fixture
def pty() -> Iterator[tuple[PtyServer, str]]:
    server = server_for_head(None)
    path = server.start()
    yield server, path
    server.stop()


def test_a_second_bus_on_the_same_port_is_refused(pty: tuple[PtyServer, str]) -> None:
    server, path = pty
    head = load_head().with_bus(port=path, latency_timer_ms=8.0)
    first = DynamixelBus(head, torque_off_on_close=False)
    try:
        assert lock_holder(path) == os.getpid()
        packets = server.bus.packets_received
        with pytest.raises(PortInUse) as info:
            DynamixelBus(head, torque_off_on_close=False)
        assert path in str(info.value) and f"pid {os.getpid()}" in str(info.value)
        assert info.value.holder == os.getpid()
        assert server.bus.packets_received == packets  # the refused one sent nothing
        assert first.ping("jaw") == 1020  # the first one is undisturbed
    finally:
        first.close()
    second = DynamixelBus(head, torque_off_on_close=False)  # free again once closed
    second.close()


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


def test_a_closed_port_is_port_gone_not_silence(pty: tuple[PtyServer, str]) -> None:
    server, path = pty
    bus = DynamixelBus(load_head().with_bus(port=path, latency_timer_ms=8.0))
    try:
        assert bus.port_gone() is None
        server.stop()  # the pty closes: the OS now says EIO, and the device node goes
        with pytest.raises(PortGone):
            bus.ping("jaw")
        assert bus.port_gone() is not None
    finally:
        bus.close()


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


@pytest.mark.slow
def test_a_port_nobody_reads_cannot_hang_the_controller() -> None:
    # A pty whose other end is open but never read (a hung simulator or adapter): the
    # kernel buffer fills and a plain write would block for ever. The write timeout turns
    # that into BusDisconnected, not PortGone (the OS still has the port), and the exit
    # policy then gives up at once instead of blocking.
    import tty

    from controller.dxl.serial_port import WRITE_TIMEOUT_S
    from controller.exit_policy import apply_exit_policy

    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        head = load_head().with_bus(port=os.ttyname(slave), latency_timer_ms=1.0)
        bus = DynamixelBus(head)
        goals = {s.name: s.neutral for s in head.servos}
        with pytest.raises(BusDisconnected) as info:
            for _ in range(100_000):  # ~60 bytes each: the buffer is full long before
                bus.write_goals(goals)
        assert not isinstance(info.value, PortGone) and "took no bytes" in str(info.value)
        start = time.monotonic()
        out = apply_exit_policy(bus, "torque_off", player=None, port_gone=False, deadline_s=2.0)
        assert set(out.unconfirmed) == set(head.names)
        assert time.monotonic() - start < 2 * WRITE_TIMEOUT_S + 1.0  # a hang check
    finally:
        os.close(master)
        os.close(slave)
