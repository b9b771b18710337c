"""The commands as a user runs them, each in a real subprocess against the simulator's pty
(served from this test process) through the real dynamixel-sdk."""

from __future__ import annotations

import contextlib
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

from controller.config import HeadConfig, load_head
from controller.dxl import DynamixelBus
from sim import PtyServer
from talkinghead.stages.simulator import server_for_head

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
    """Read the child's stderr until a line holds ``needle``; the lines read so far.

    Reads the raw file descriptor: a buffered ``readline`` can hold a line that ``select``
    no longer sees, and the signal meant for that moment would come too late.
    """
    assert proc.stderr is not None
    fd = proc.stderr.fileno()
    text = ""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([fd], [], [], 0.5)
        if ready:
            chunk = os.read(fd, 65536)
            if not chunk:
                break
            text += chunk.decode("utf-8", "replace")
            if needle in text:
                return text.splitlines()
    raise AssertionError(f"never saw {needle!r}; stderr so far: {text}")


def _open_jaw_csv(folder: Path) -> Path:
    """A trajectory CSV: the jaw opens to 0.8 within 0.2 s and stays open for 8 s."""
    csv = folder / "open.csv"
    csv.write_text(
        "t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation\n"
        "0,0,0,0,0\n0.2,0.5,0,0,0.8\n8,0.5,0,0,0.8\n",
        encoding="utf-8",
    )
    return csv


def _say_with_the_jaw_open(
    head_path: Path, port: str, folder: Path
) -> tuple[subprocess.Popen[str], Path]:
    """``say`` of the open-jaw trajectory on ``port`` in a subprocess; it and its report."""
    report = folder / "r.json"
    csv = _open_jaw_csv(folder)
    args = ("--trajectory", str(csv), "--head", str(head_path), "--bus", port)
    return _start_say(*args, "--report", str(report)), report


def _read_back(head_path: Path, port: str) -> tuple[HeadConfig, dict[str, bool], float]:
    """The head, every servo's torque and the jaw's position, read from the sim afterwards."""
    head = load_head(head_path).with_bus(port=port, latency_timer_ms=8.0)
    bus = DynamixelBus.for_head(head, torque_off_on_close=False)
    try:
        return head, bus.read_torque(), bus.read_states()["jaw"].position
    finally:
        bus.close()


@contextlib.contextmanager
def _killed_on_exit(proc: subprocess.Popen[str]) -> Iterator[subprocess.Popen[str]]:
    """Kill ``proc`` if the block fails (a wait that timed out) while it still runs."""
    try:
        yield proc
    except BaseException:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        raise


def _interrupted(proc: subprocess.Popen[str], timeout: float) -> str:
    """Wait for a signalled ``say`` to end as interrupted (130, no traceback); its stderr."""
    with _killed_on_exit(proc):
        _out, err = proc.communicate(timeout=timeout)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    return err


def _start_say(*args: str, env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    """``talkinghead -v say ARGS`` in a subprocess, its stderr (the log) piped."""
    return subprocess.Popen(
        [*CLI, "-v", "say", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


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
    proc, report = _say_with_the_jaw_open(head_path, port, tmp_path)
    with _killed_on_exit(proc):
        _wait_for(proc, "playback started")
        time.sleep(1.0)  # the jaw is open by now
        proc.send_signal(signal.SIGINT)
    err = _interrupted(proc, timeout=60)
    assert "interrupted" in err
    data = json.loads(report.read_text(encoding="utf-8"))
    assert data["exit"]["ended"] == "interrupted"
    assert data["exit"]["action"] == on_exit
    head, torques, jaw = _read_back(head_path, port)
    assert torques == {n: torque for n in head.names}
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
    head = load_head().with_bus(port=port, latency_timer_ms=8.0)
    bus = DynamixelBus.for_head(head, torque_off_on_close=False)
    try:
        jaw = head.servo("jaw")
        assert bus.read_register("jaw", "min_position_limit") == jaw.min  # not the window
        assert bus.read_register("jaw", "max_position_limit") == jaw.max
        assert bus.read_torque(["jaw"]) == {"jaw": False}
    finally:
        bus.close()


@pytest.mark.parametrize("second", [signal.SIGINT, signal.SIGTERM])
def test_second_signal_during_the_exit_policy_cannot_lose_the_report(
    second: signal.Signals,
    served: Callable[[Path | None], str],
    head_file: Callable[..., Path],
    tmp_path: Path,
) -> None:
    # A slow jaw (200 ticks/s) takes about 2 s back to neutral: the second signal lands
    # while the exit policy is still moving it.
    head_path = head_file(replace={"velocity_limit = 3000.0": "velocity_limit = 200.0"})
    port = served(head_path)
    proc, report = _say_with_the_jaw_open(head_path, port, tmp_path)
    with _killed_on_exit(proc):
        _wait_for(proc, "playback started")
        time.sleep(2.0)  # the jaw has opened, slowly
        proc.send_signal(signal.SIGINT)
        _wait_for(proc, "exit policy: neutral")
        proc.send_signal(second)
    _interrupted(proc, timeout=60)
    data = json.loads(report.read_text(encoding="utf-8"))
    assert data["exit"] == {"ended": "interrupted", "action": "neutral"}  # reached, not cut
    assert data["signals_deferred"] == [second.name]
    head, _torques, jaw = _read_back(head_path, port)
    assert abs(jaw - head.servo("jaw").neutral) <= 3  # the move to neutral was completed


def test_sigterm_during_the_video_keeps_the_report_and_leaves_no_file(
    jaw_csv: Callable[[float], Path], tmp_path: Path
) -> None:
    scratch, out = tmp_path / "tmp", tmp_path / "out"
    scratch.mkdir()
    out.mkdir()
    video, report = out / "v.mp4", out / "r.json"
    proc = _start_say(
        "--trajectory",
        str(jaw_csv(6.0)),
        "--video",
        str(video),
        "--report",
        str(report),
        env={**os.environ, "TMPDIR": str(scratch), "PYOPENGL_PLATFORM": "egl"},
    )
    with _killed_on_exit(proc):
        _wait_for(proc, "rendering video", timeout=120.0)
        time.sleep(0.5)
        proc.send_signal(signal.SIGTERM)
    _interrupted(proc, timeout=120)
    data = json.loads(report.read_text(encoding="utf-8"))
    assert data["exit"]["ended"] == "interrupted"
    assert data["outputs"]["errors"] == [f"video {video} not written: interrupted"]
    assert sorted(p.name for p in out.iterdir()) == ["r.json"]  # no MP4, no temporary file
    assert list(scratch.iterdir()) == []  # nothing left in the temp folder either
