"""Acceptance on the PC: the firmware served on a real pty, driven by the real dynamixel_sdk.

The node is the same code as on a board; only the HAL differs (a pty for the UART, the wall
clock, a recorded pulse log for the PWM pins). Nothing on the client side is faked: the SDK's
PortHandler opens the pty, PacketHandler pings, GroupSyncWrite sends goals and GroupSyncRead
reads present positions back. The recorded pulse widths are then checked against the goals
and the rate limit (timestamps are whole milliseconds, so each step may use 1 ms more).
"""

from __future__ import annotations

import itertools
import json
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import dynamixel_sdk as sdk
import pytest

from firmware_proto import node_table
from firmware_proto.calibration import Calibration
from firmware_proto.config import ChannelSpec, NodeConfig, load_config
from firmware_proto.pc import MonotonicClock, PtyNode

REPO = Path(__file__).resolve().parents[2]
CALIBRATIONS = {
    4: Calibration(rate_us_per_s=2000.0, slew_deg_per_s=600.0),
    5: Calibration(min_us=700, max_us=2300, range_deg=160.0, direction=-1, rate_us_per_s=1000.0),
}
GOALS = {4: 2900, 5: 1500}


@pytest.fixture
def served() -> Iterator[tuple[PtyNode, sdk.PortHandler, sdk.PacketHandler]]:
    config = NodeConfig(
        [ChannelSpec(i, calibration=c) for i, c in CALIBRATIONS.items()],
        return_delay_us=0,
        watchdog_ms=0,
    )
    with PtyNode(config) as node:
        port = sdk.PortHandler(node.path)
        assert port.openPort()
        assert port.setBaudRate(1_000_000)
        try:
            yield node, port, sdk.PacketHandler(2.0)
        finally:
            port.closePort()


def test_sdk_pings_each_channel_and_reads_the_node_model(
    served: tuple[PtyNode, sdk.PortHandler, sdk.PacketHandler],
) -> None:
    _, port, handler = served
    for dxl_id in CALIBRATIONS:
        model, result, error = handler.ping(port, dxl_id)
        assert result == sdk.COMM_SUCCESS, handler.getTxRxResult(result)
        assert (model, error) == (node_table.MODEL_NUMBER, 0)
    _, result, _ = handler.ping(port, 9)  # no such channel: the SDK times out
    assert result == sdk.COMM_RX_TIMEOUT


def test_sync_write_goals_and_sync_read_positions_follow_within_the_rate_limit(
    served: tuple[PtyNode, sdk.PortHandler, sdk.PacketHandler],
) -> None:
    node, port, handler = served
    for dxl_id in CALIBRATIONS:
        result, error = handler.write1ByteTxRx(port, dxl_id, 64, 1)
        assert (result, error) == (sdk.COMM_SUCCESS, 0)
    writer = sdk.GroupSyncWrite(port, handler, 116, 4)
    for dxl_id, goal in GOALS.items():
        assert writer.addParam(dxl_id, list(goal.to_bytes(4, "little")))
    reader = sdk.GroupSyncRead(port, handler, 126, 10)  # load, velocity, position
    for dxl_id in GOALS:
        assert reader.addParam(dxl_id)

    # Index and time of each channel's torque-on pulse: the motion starts there.
    first = {i: len(node.pulse_logs[i].entries) - 1 for i in GOALS}
    started = {i: node.pulse_logs[i].entries[first[i]][0] for i in GOALS}
    assert writer.txPacket() == sdk.COMM_SUCCESS
    seen: dict[int, list[int]] = {i: [] for i in GOALS}
    late = 0
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        result = reader.txRxPacket()
        if result == sdk.COMM_RX_TIMEOUT:
            # The node's thread starved past the SDK's packet timeout (a loaded machine, not
            # the firmware): that sample is lost, the motion under test goes on.
            late += 1
            continue
        assert result == sdk.COMM_SUCCESS, handler.getTxRxResult(result)
        for dxl_id in GOALS:
            assert reader.isAvailable(dxl_id, 132, 4)
            seen[dxl_id].append(
                sdk.DXL_MAKEDWORD(
                    sdk.DXL_MAKEWORD(*reader.data_dict[dxl_id][6:8]),
                    sdk.DXL_MAKEWORD(*reader.data_dict[dxl_id][8:10]),
                )
            )
        if all(seen[i][-1] == GOALS[i] for i in GOALS):
            break
        time.sleep(0.02)
    reads = len(seen[next(iter(GOALS))])
    assert reads >= 5 and late <= reads, (reads, late)  # the motion was watched, not guessed
    for dxl_id, goal in GOALS.items():
        positions = seen[dxl_id]
        assert positions[-1] == goal, positions
        # Present positions move monotonically from neutral towards the goal.
        steps = [b - a for a, b in itertools.pairwise(positions)]
        assert all(s * (goal - 2048) >= 0 for s in steps), positions

    for dxl_id, goal in GOALS.items():
        cal = CALIBRATIONS[dxl_id]
        entries = node.pulse_logs[dxl_id].entries[first[dxl_id] :]
        pulses = [us for _, us in entries]
        assert all(us is not None and cal.min_us <= us <= cal.max_us for us in pulses)
        assert pulses[-1] == pytest.approx(cal.us_from_ticks(goal))
        for (t0, u0), (t1, u1) in itertools.pairwise(entries):
            assert abs(u1 - u0) <= cal.rate_us_per_s * (t1 - t0 + 1) / 1000.0 + 1e-6
        # It cannot have got there faster than the rate limit allows.
        distance = abs(cal.us_from_ticks(goal) - cal.us_from_ticks(2048))
        arrived = next(t for t, us in entries if us == pytest.approx(pulses[-1]))
        assert arrived - started[dxl_id] >= 1000.0 * distance / cal.rate_us_per_s - 25


def test_out_of_range_goal_over_the_sdk_gets_the_range_error(
    served: tuple[PtyNode, sdk.PortHandler, sdk.PacketHandler],
) -> None:
    _, port, handler = served
    result, error = handler.write4ByteTxRx(port, 5, 116, 4000)
    assert result == sdk.COMM_SUCCESS
    assert error == 4  # the Data Range Error of the status packet
    value, result, error = handler.read4ByteTxRx(port, 5, 116)
    assert (value, result, error) == (2048, sdk.COMM_SUCCESS, 0)


def test_command_line_runner_prints_the_path_first_and_reports_at_sigterm(tmp_path: Path) -> None:
    log_path = tmp_path / "pulses.csv"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "firmware_proto.pc",
            "--pty",
            "--ids",
            "7",
            "--pulse-log",
            str(log_path),
        ],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        path = proc.stdout.readline().strip()
        assert path.startswith("/dev/pts/"), path
        port = sdk.PortHandler(path)
        assert port.openPort()
        handler = sdk.PacketHandler(2.0)
        model, result, _ = handler.ping(port, 7)
        assert (model, result) == (node_table.MODEL_NUMBER, sdk.COMM_SUCCESS)
        assert handler.write1ByteTxRx(port, 7, 64, 1) == (sdk.COMM_SUCCESS, 0)
        assert handler.write4ByteTxRx(port, 7, 116, 2200) == (sdk.COMM_SUCCESS, 0)
        time.sleep(0.3)
        port.closePort()
    finally:
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    stats = json.loads(out.strip().splitlines()[-1])
    assert stats["instructions"] == {"ping": 1, "write": 2}
    rows = log_path.read_text().splitlines()
    assert rows[0] == "t_ms,id,pulse_us"
    last = rows[-1].split(",")
    assert last[1] == "7" and float(last[2]) == pytest.approx(Calibration().us_from_ticks(2200))
    assert stats["pulse_log_rows"] == len(rows) - 1


def test_command_line_runner_refuses_bad_ids() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "firmware_proto.pc", "--pty", "--ids", "4,300"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
    )
    assert proc.returncode == 2
    assert "--ids" in proc.stderr and "'300'" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_the_shipped_example_config_loads_and_serves(tmp_path: Path) -> None:
    example = REPO / "firmware_proto" / "node_config.example.json"
    config = load_config(str(example))
    assert config.ids == [4, 5] and config.watchdog_units == 25
    assert [c.pin for c in config.channels] == [14, 15]
    with PtyNode(config) as node:
        port = sdk.PortHandler(node.path)
        assert port.openPort()
        handler = sdk.PacketHandler(2.0)
        assert handler.read1ByteTxRx(port, 5, 98) == (25, sdk.COMM_SUCCESS, 0)
        port.closePort()


class _FrozenClock(MonotonicClock):
    """Every pulse in the same millisecond, so the log's sort must break ties on ID alone."""

    def ticks_ms(self) -> int:
        return 7


def test_pulse_log_with_released_and_set_pulses_in_one_millisecond(tmp_path: Path) -> None:
    # A None pulse (output released) beside a float one for the same servo in the same
    # millisecond: sorting whole rows compared None with a float and raised TypeError.
    node = PtyNode(NodeConfig([ChannelSpec(4), ChannelSpec(5)]), clock=_FrozenClock())
    try:
        node.pulse_logs[5].set_pulse_us(1500.0)
        node.pulse_logs[5].release()
        node.pulse_logs[4].release()
        node.pulse_logs[4].set_pulse_us(1200.0)
        rows = node.write_pulse_log(str(tmp_path / "pulses.csv"))
    finally:
        node.stop()
    lines = (tmp_path / "pulses.csv").read_text().splitlines()
    assert rows == len(lines) - 1
    # by time, then ID; within one servo the order the pulses were set in (a stable sort),
    # after the release each channel logs when the node starts (torque off)
    assert lines[1:] == ["7,4,", "7,4,", "7,4,1200.000", "7,5,", "7,5,1500.000", "7,5,"]
