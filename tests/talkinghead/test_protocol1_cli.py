"""A Protocol 1.0 head end to end, as a user runs it: ``talkinghead sim --pty --head`` with
the shipped AX head in one process, ``say --bus PTY`` and ``scan`` in others, the registers
read back afterwards through the real dynamixel-sdk ``PacketHandler(1.0)``."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import dynamixel_sdk as sdk
import pytest

from controller.config import load_head
from tests.harness.sim import MACHINE_MADE_FAULTS

pytestmark = pytest.mark.slow

CLI = [sys.executable, "-m", "talkinghead"]
AX_HEAD = Path(__file__).resolve().parents[2] / "controller" / "heads" / "ax12-mouth.toml"


def _angle_limits(port: str, ids: list[int]) -> dict[int, tuple[int, int]]:
    """CW/CCW Angle Limit (6/8) of each servo, read with the SDK alone."""
    handler = sdk.PortHandler(port)
    assert handler.openPort()
    ph = sdk.PacketHandler(1.0)
    out = {}

    def read(sid: int, address: int) -> int:
        # A reply the simulator's process sent late on a busy machine is asked for again.
        for _ in range(5):
            value, result, _ = ph.read2ByteTxRx(handler, sid, address)
            if result == sdk.COMM_SUCCESS:
                return int(value)
        raise AssertionError(f"servo {sid} did not answer a read of {address} five times")

    try:
        for sid in ids:
            out[sid] = (read(sid, 6), read(sid, 8))
    finally:
        handler.closePort()
    return out


def test_say_on_a_protocol_1_head_against_the_cli_simulator(tmp_path: Path) -> None:
    head = load_head(AX_HEAD)
    sim = subprocess.Popen(
        [*CLI, "sim", "--pty", "--head", str(AX_HEAD)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert sim.stdout is not None
        port = sim.stdout.readline().strip()
        assert port.startswith("/dev/"), port
        ids = [s.id for s in head.servos]
        factory = _angle_limits(port, ids)
        assert set(factory.values()) == {(0, 1023)}  # the AX's factory angle limits
        report = tmp_path / "r.json"
        said = subprocess.run(
            [
                *CLI,
                "say",
                "Dobrý den.",
                "--head",
                str(AX_HEAD),
                "--bus",
                port,
                "--report",
                str(report),
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert said.returncode == 0, said.stderr
        data = json.loads(report.read_text(encoding="utf-8"))
        assert data["frames"]["sent"] > 20
        assert data["bus"]["limits_written"] == list(head.names)
        assert data["torque"]["confirmed"] and not data["setup"]["failures"]
        # No fault injected: only what a loaded machine makes, never a servo's own error.
        assert set(data["faults"]["counts"]) <= MACHINE_MADE_FAULTS, data["faults"]["counts"]
        # The safety limits are the servos' CW/CCW Angle Limit registers now.
        assert _angle_limits(port, ids) == {s.id: (s.min, s.max) for s in head.servos}
        scanned = subprocess.run(
            [*CLI, "scan", "--port", port, "--ids", "1-5", "--baud", "1000000", "--json"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert scanned.returncode == 0, scanned.stderr
        found = json.loads(scanned.stdout)
        assert [(f["id"], f["model"], f["protocol"]) for f in found] == [
            (1, "AX-18A", 1),
            (2, "AX-12A", 1),
            (3, "AX-12A", 1),
            (4, "AX-12A", 1),
        ]
    finally:
        sim.send_signal(signal.SIGINT)
        out, _ = sim.communicate(timeout=30)
    stats = json.loads(out.strip().splitlines()[-1])
    assert stats["protocol"] == 1
    assert stats["instructions"]["sync_write"] > 20  # goals went out by GroupSyncWrite
    assert stats["status_errors"] == {} or not any(stats["status_errors"].values())
