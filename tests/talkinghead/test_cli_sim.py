"""The commands as a user runs them, each in a real subprocess against the simulator's pty
(served from this test process) through the real dynamixel-sdk."""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from controller.config import load_head
from controller.dynamixel import DynamixelBus
from sim import PtyServer
from talkinghead.commands.sim_setup import server_for_head

pytestmark = pytest.mark.slow

CLI = [sys.executable, "-m", "talkinghead"]


@pytest.fixture
def served() -> Iterator[Callable[[Path | None], str]]:
    servers: list[PtyServer] = []

    def start(head: Path | None) -> str:
        server = server_for_head(head)
        servers.append(server)
        return server.start()

    yield start
    for s in servers:
        s.stop()


def _wait_for(proc: subprocess.Popen[str], needle: str, timeout: float = 90.0) -> list[str]:
    assert proc.stderr is not None
    lines: list[str] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stderr], [], [], 0.5)
        if ready:
            line = proc.stderr.readline()
            if not line:
                break
            lines.append(line)
            if needle in line:
                return lines
    raise AssertionError(f"never saw {needle!r}; stderr so far: {''.join(lines)}")


@pytest.mark.parametrize(
    ("on_exit", "torque"), [("torque_off", False), ("hold", True), ("neutral", True)]
)
def test_ctrl_c_leaves_torque_as_configured(
    on_exit: str,
    torque: bool,
    served: Callable[[Path | None], str],
    head_file: Callable[..., Path],
    tmp_path: Path,
) -> None:
    head_path = head_file(replace={'on_exit = "neutral"': f'on_exit = "{on_exit}"'})
    port = served(head_path)
    report = tmp_path / "r.json"
    # The jaw opens to 0.8 within 0.2 s and stays open for 8 s.
    csv = tmp_path / "open.csv"
    csv.write_text(
        "t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation\n"
        "0,0,0,0,0\n0.2,0.5,0,0,0.8\n8,0.5,0,0,0.8\n",
        encoding="utf-8",
    )
    proc = subprocess.Popen(
        [
            *CLI,
            "-v",
            "say",
            "--trajectory",
            str(csv),
            "--head",
            str(head_path),
            "--bus",
            port,
            "--report",
            str(report),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        _wait_for(proc, "playback started")
        time.sleep(1.0)  # the jaw is open by now
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    data = json.loads(report.read_text(encoding="utf-8"))
    assert data["exit"]["ended"] == "interrupted"
    assert data["exit"]["action"] == on_exit
    head = load_head(head_path).with_bus(port=port, latency_timer_ms=8.0)
    bus = DynamixelBus(head, torque_off_on_close=False)
    try:
        assert bus.read_torque() == {n: torque for n in head.names}
        jaw = bus.read_states()["jaw"].position
    finally:
        bus.close()
    if on_exit == "neutral":
        assert abs(jaw - head.servo("jaw").neutral) <= 3
    if on_exit == "hold":
        assert abs(jaw - (2048 + 0.8 * 512)) <= 5  # stayed where it was, open


def test_unplugged_bus_cli_exits_cleanly_with_report(
    head_file: Callable[..., Path], jaw_csv: Callable[[float], Path], tmp_path: Path
) -> None:
    head = head_file("[sim.faults]\nunplug_at = 1.5\n")
    report = tmp_path / "r.json"
    proc = subprocess.run(
        [
            *CLI,
            "say",
            "--trajectory",
            str(jaw_csv(5.0)),
            "--head",
            str(head),
            "--report",
            str(report),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    errors = [ln for ln in proc.stderr.splitlines() if "error:" in ln]
    assert len(errors) == 1 and "went away" in errors[0] and str(report) in errors[0]
    data = json.loads(report.read_text(encoding="utf-8"))
    assert data["exit"]["ended"] == "bus_fault" and data["frames"]["sent"] > 0


def test_scan_lists_the_heads_servos_across_baud_rates(
    served: Callable[[Path | None], str], head_file: Callable[..., Path]
) -> None:
    # The simulated servos answer only at their own line rate, as real ones do.
    port = served(head_file(replace={"baudrate = 1000000": "baudrate = 57600"}))
    proc = subprocess.run(
        [*CLI, "scan", "--port", port, "--json"], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    found = json.loads(proc.stdout)
    head = load_head()
    assert [(f["id"], f["model"]) for f in found] == [(s.id, s.model) for s in head.servos]
    assert {f["baudrate"] for f in found} == {57600}
    assert all(f["firmware"] >= 0 for f in found)
    text = subprocess.run(
        [*CLI, "scan", "--port", port, "--baud", "1000000"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert text.returncode == 1 and "0 servo(s) found" in text.stdout


def test_torque_on_then_off(served: Callable[[Path | None], str]) -> None:
    port = served(None)
    for state, expected in (("on", True), ("off", False)):
        proc = subprocess.run(
            [*CLI, "torque", state, "--port", port], capture_output=True, text=True, timeout=60
        )
        assert proc.returncode == 0, proc.stderr
        out = json.loads(proc.stdout)
        assert set(out["torque"].values()) == {expected} and len(out["torque"]) == 6


def test_calibrate_scripted_answers(served: Callable[[Path | None], str], tmp_path: Path) -> None:
    port = served(None)
    out = tmp_path / "cal.toml"
    # min side: three steps of 32, then mark; max side: two steps, back one and mark;
    # neutral: keep the head file's.
    answers = "\n\n\nm\n" + "\n\nb\n" + "\n"
    proc = subprocess.run(
        [
            *CLI,
            "calibrate",
            "--port",
            port,
            "--servo",
            "jaw",
            "--step",
            "32",
            "--span",
            "300",
            "--out",
            str(out),
        ],
        input=answers,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ},
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    from controller.calibration import Calibration

    cal = Calibration.load(out)
    jaw = cal.servos["jaw"]
    # starts at 2048 (the sim's neutral): min = 2048 - 3 * 32, max = 2048 + 2 * 32 - 32
    assert abs(jaw.min - (2048 - 96)) <= 2
    assert abs(jaw.max - (2048 + 32)) <= 2
    assert jaw.neutral == 2048


def test_say_drives_the_firmware_pwm_node(head_file: Callable[..., Path], tmp_path: Path) -> None:
    """The project's PWM servo node (firmware_proto, on its PC pty runner) as two servos."""
    text = head_file().read_text(encoding="utf-8")
    head_part, *blocks = text.split("[[servos]]")
    corners = [
        b.replace('model = "XL330-M288-T"', 'model = "TH-PWM-NODE"')
        for b in blocks
        if 'name = "corner_' in b
    ]
    head = tmp_path / "node-head.toml"
    head.write_text(head_part + "".join("[[servos]]" + b for b in corners), encoding="utf-8")
    csv = tmp_path / "prot.csv"
    csv.write_text(
        "t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation\n"
        "0,0,0,0,0\n0.5,0,-0.8,0,0\n1.0,0,0.8,0,0\n1.5,0,0,0,0\n",
        encoding="utf-8",
    )
    node = subprocess.Popen(
        [sys.executable, "-m", "firmware_proto.pc", "--pty", "--ids", "4,5"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert node.stdout is not None
        port = node.stdout.readline().strip()
        assert port.startswith("/dev/"), port
        report = tmp_path / "r.json"
        proc = subprocess.run(
            [
                *CLI,
                "say",
                "--trajectory",
                str(csv),
                "--head",
                str(head),
                "--bus",
                port,
                "--report",
                str(report),
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 0, proc.stderr
    finally:
        node.send_signal(signal.SIGINT)
        node.communicate(timeout=30)
    data = json.loads(report.read_text(encoding="utf-8"))
    assert data["faults"]["lost_servos"] == [] and data["exit"]["ended"] == "finished"
    assert data["bus"]["limits_written"] == ["corner_left", "corner_right"]
    # the node's present position is its slew-model estimate: it follows within ~1/10 range
    assert data["tracking"]["parameters"]["lip_protrusion"]["max"] < 0.2


@pytest.mark.parametrize(("on_fault", "torque"), [("torque_off", False), ("hold", True)])
def test_exception_leaves_torque_as_on_fault_says(
    on_fault: str,
    torque: bool,
    served: Callable[[Path | None], str],
    head_file: Callable[..., Path],
    tmp_path: Path,
) -> None:
    # Synthesis fails (an unknown language) after the servos were connected and torqued.
    head_path = head_file(replace={'on_fault = "hold"': f'on_fault = "{on_fault}"'})
    port = served(head_path)
    report = tmp_path / "r.json"
    proc = subprocess.run(
        [
            *CLI,
            "say",
            "Ahoj.",
            "--lang",
            "xx-nope",
            "--head",
            str(head_path),
            "--bus",
            port,
            "--report",
            str(report),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert "xx-nope" in proc.stderr and "Traceback" not in proc.stderr
    data = json.loads(report.read_text(encoding="utf-8"))
    assert data["exit"] == {"ended": "error", "action": on_fault}
    head = load_head(head_path).with_bus(port=port, latency_timer_ms=8.0)
    bus = DynamixelBus(head, torque_off_on_close=False)
    try:
        assert bus.read_torque() == {n: torque for n in head.names}
    finally:
        bus.close()


def test_calibrate_quit_restores_the_servo(
    served: Callable[[Path | None], str], tmp_path: Path
) -> None:
    port = served(None)
    out = tmp_path / "cal.toml"
    proc = subprocess.run(
        [*CLI, "calibrate", "--port", port, "--servo", "jaw", "--span", "300", "--out", str(out)],
        input="\n\nq\n",
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 1 and "aborted" in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()
    from controller import control_table as ct

    head = load_head().with_bus(port=port, latency_timer_ms=8.0)
    bus = DynamixelBus(head, torque_off_on_close=False)
    try:
        jaw = head.servo("jaw")
        assert bus.read_register("jaw", ct.MIN_POSITION_LIMIT) == jaw.min  # not the window
        assert bus.read_register("jaw", ct.MAX_POSITION_LIMIT) == jaw.max
        assert bus.read_torque(["jaw"]) == {"jaw": False}
    finally:
        bus.close()
