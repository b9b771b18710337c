"""A mixed head on one bus: the controller drives a jaw that is a simulated XL430 and two lip
corners that are firmware PWM channels, all on one pty, with the real dynamixel_sdk.

The pty is a :class:`firmware_proto.pc.SharedWire`: every byte the controller writes reaches
both the simulator's bus (``sim.SimBus`` with a real XL430-W250-T model) and the firmware
node, and every reply reaches the controller and the other device, as on a real half-duplex
wire. So in each sync read (jaw, corner, corner) the node hears the XL430's reply and sends
its own after it, as it must on hardware. The controller runs its real ``say`` pipeline
(connect, limits, torque, the real-time player, sync write/read, mirroring, report).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import controller.control_table as ct
from firmware_proto import node_table
from firmware_proto.calibration import Calibration
from firmware_proto.config import ChannelSpec, NodeConfig
from firmware_proto.hal_sim import PulseLog
from firmware_proto.node import ServoNode
from firmware_proto.pc import MonotonicClock, NodeTap, SharedWire
from sim import RealClock, SimBus, SimServo
from talkinghead.stages.say import SayOptions, say
from tests.harness.sim import MACHINE_MADE_FAULTS

RATE_US = 3000.0
CALS = {
    4: Calibration(rate_us_per_s=RATE_US, slew_deg_per_s=600.0),
    5: Calibration(rate_us_per_s=RATE_US, slew_deg_per_s=600.0, direction=-1),
}
DURATION = 2.0


class SimBusTap:
    """The simulator's bus as a device on the shared wire (no wire timing: replies at once)."""

    def __init__(self, bus: SimBus) -> None:
        self.bus = bus
        self.queue: list[bytes] = []

    def hear(self, data: bytes) -> None:
        self.queue.extend(out.data for out in self.bus.receive(data))

    def speak(self) -> list[bytes]:
        self.queue.extend(out.data for out in self.bus.poll())
        out, self.queue = self.queue, []
        return out


HEAD = """
[head]
name = "mixed-bus"

[bus]
port = "{port}"
baudrate = 1000000
update_rate_hz = 50
on_exit = "neutral"
on_fault = "hold"
latency_timer_ms = 8.0

[[servos]]
name = "jaw"
id = 1
model = "XL430-W250-T"
neutral = 2048
min = 2048
max = 2560
direction = 1
velocity_limit = 2400.0
acceleration_limit = 40000.0
lead_time = 0.03
map = {{ jaw_rotation = 1.0 }}

[[servos]]
name = "corner_left"
id = 4
model = "{node}"
neutral = 2048
min = 1800
max = 2300
direction = 1
velocity_limit = 2500.0
acceleration_limit = 50000.0
lead_time = 0.02
map = {{ lip_protrusion = -1.0 }}

[[servos]]
name = "corner_right"
id = 5
model = "{node}"
neutral = 2048
min = 1796
max = 2296
direction = -1
velocity_limit = 2500.0
acceleration_limit = 50000.0
lead_time = 0.02
map = {{ lip_protrusion = -1.0 }}
"""


def test_the_controller_knows_the_node_model_as_the_firmware_defines_it() -> None:
    info = ct.MODELS[node_table.MODEL_NAME]
    assert info.model_number == node_table.MODEL_NUMBER
    assert info.effort_register == "load"  # register 126, which the node reads as 0
    assert ct.STATE_BLOCK == (126, 10)  # the sync read the node's table is laid out for


@pytest.fixture
def mixed_bus() -> Iterator[tuple[str, SimBus, ServoNode, dict[int, PulseLog]]]:
    bus = SimBus([SimServo(1, "XL430-W250-T", name="jaw", return_delay_time=0)], clock=RealClock())
    bus.start()
    clock = MonotonicClock()
    logs: dict[int, PulseLog] = {}

    def pwm(spec: ChannelSpec) -> PulseLog:
        logs[spec.id] = PulseLog(clock)
        return logs[spec.id]

    config = NodeConfig(
        [ChannelSpec(i, calibration=c) for i, c in CALS.items()],
        return_delay_us=0,
        watchdog_ms=500,
    )
    node = ServoNode(config, clock, pwm)
    wire = SharedWire([SimBusTap(bus), NodeTap(node)])
    path = wire.start()
    try:
        yield path, bus, node, logs
    finally:
        wire.stop()


def _trajectory(path: Path) -> None:
    rows = ["t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation"]
    for k in range(int(DURATION * 100) + 1):
        t = k / 100
        protrusion = math.sin(2 * math.pi * t)
        jaw = 0.5 - 0.5 * math.cos(2 * math.pi * t)
        rows.append(f"{t:.2f},0.0,{protrusion:.5f},0.0,{jaw:.5f}")
    path.write_text("\n".join(rows) + "\n")


def _best_correlation(times_s: np.ndarray, values: np.ndarray, sign: float) -> float:
    """Largest correlation of ``values`` with ``sign * -sin(2 pi t)`` over lags of up to 1 s.

    The node's clock and the controller's have different origins, so the lag is searched.
    """
    grid = np.arange(times_s[0], times_s[-1], 0.01)
    samples = np.interp(grid, times_s, values)
    best = -1.0
    for lag in np.arange(0.0, 1.0, 0.01):
        reference = sign * -np.sin(2 * np.pi * (grid - grid[0] - lag))
        best = max(best, float(np.corrcoef(samples, reference)[0, 1]))
    return best


# The head's receive allowance is the in-process simulator's (8 ms, an 18 ms timeout): the
# wire, the node, the simulated XL430 and the controller share one interpreter, and on a
# loaded machine a 2 ms allowance (6 ms) turned scheduling stalls into reply timeouts that
# nothing on the bus caused. The test checks the bus's behaviour, not its speed.
def test_controller_drives_a_jaw_servo_and_firmware_lip_corners_on_one_bus(
    tmp_path: Path,
    mixed_bus: tuple[str, SimBus, ServoNode, dict[int, PulseLog]],
) -> None:
    path, bus, node, logs = mixed_bus
    head = tmp_path / "mixed.toml"
    head.write_text(HEAD.format(port=path, node=node_table.MODEL_NAME))
    trajectory = tmp_path / "trajectory.csv"
    _trajectory(trajectory)

    result = say(SayOptions(trajectory=trajectory, head=head, report=tmp_path / "report.json"))

    assert result.error is None, result.error
    report = result.report
    # A healthy bus: no servo's own error; only what a loaded machine makes (late replies).
    assert set(report["faults"]["counts"]) <= MACHINE_MADE_FAULTS, report["faults"]
    assert not report["faults"]["counts"].get("servo_lost"), report["faults"]
    assert report["faults"]["lost_servos"] == []
    # The controller wrote its calibrated limits into the node's EEPROM registers.
    assert set(report["bus"]["limits_written"]) >= {"corner_left", "corner_right"}
    assert [c.table.get("min_position_limit") for c in node.channels] == [1800, 1796]
    # And the head's velocity and acceleration limits into each channel's profile (the node
    # has no Drive Mode: velocity-based only), Profile Velocity within its Velocity Limit:
    # 2500 ticks/s over 0.229 rev/min (15.63 ticks/s) counts, 50000 ticks/s^2 over 214.577
    # rev/min^2 (244.1 ticks/s^2), rounded down.
    for channel in node.channels:
        cap = channel.table.get("velocity_limit")
        assert channel.table.get("profile_velocity") == min(
            math.floor(2500 / (0.229 * 4096 / 60)), cap
        )
        assert channel.table.get("profile_acceleration") == math.floor(
            50000 / (214.577 * 4096 / 3600)
        )
    # Commanded and measured (the node's slew-model estimate, read back by sync read)
    # agree for every servo, the simulated XL430 and the two PWM channels alike.
    tracking = report["tracking"]["servos"]
    for name in ("jaw", "corner_left", "corner_right"):
        assert tracking[name]["rms"] < 60.0, (name, tracking[name])
    assert node.stats()["instructions"]["sync_read"] >= 0.8 * DURATION * 50
    assert bus.stats()["packets_received"] > 0

    for dxl_id, cal in CALS.items():
        entries = [(t, us) for t, us in logs[dxl_id].entries if us is not None]
        assert len(entries) > 50
        times = np.array([t for t, _ in entries], dtype=float)
        pulses = np.array([us for _, us in entries])
        # Within the calibrated range and the rate limit (ms timestamps: +1 ms a step).
        assert pulses.min() >= cal.min_us and pulses.max() <= cal.max_us
        steps = np.abs(np.diff(pulses))
        assert np.all(steps <= RATE_US * (np.diff(times) + 1.0) / 1000.0 + 1e-6)
        # The pulses follow the commanded lip corners: -lip_protrusion, through the head's
        # direction and the channel's own.
        head_direction = 1 if dxl_id == 4 else -1
        sign = head_direction * cal.direction
        moving = times <= times[0] + DURATION * 1000.0
        r = _best_correlation(times[moving] / 1000.0, pulses[moving], sign)
        assert r > 0.9, (dxl_id, r)
