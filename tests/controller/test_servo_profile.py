"""The servo's own controller enforces the head's limits (issue 19 item 5).

At setup each servo's ``velocity_limit`` and ``acceleration_limit`` go into its profile
registers (X series: Profile Velocity(112) and Profile Acceleration(108), velocity-based;
Protocol 1.0: Moving Speed(32)), so the horn cannot outrun them whatever goals it gets.
End to end over the real dynamixel-sdk on the simulator's pty: a square-wave trajectory on
the default head (X series) and the AX head (Protocol 1.0), every Present Velocity read
back within ``velocity_limit`` plus one count of the register. The register values are
derived here from the e-manual's units, not taken from the code under test.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from controller import control_table as ct
from controller.bus import ServoState
from controller.config import HeadConfig, default_head_path, load_head
from controller.dynamixel import DynamixelBus
from controller.mapping import ServoMap
from controller.player import Player
from controller.safety import SafetyLimiter
from controller.servo_setup import setup_servo
from controller.timeline import Timeline
from synthesis.types import Trajectory
from tests.controller.conftest import bus_on_sim
from tests.controller.fakes import FakeClock, RecordingBus

AX_HEAD = default_head_path().parent / "ax12-mouth.toml"

# e-manual units: X Profile/Present Velocity 0.229 rev/min over 4096 ticks; Profile
# Acceleration 214.577 rev/min^2; AX Moving/Present Speed 0.111 rev/min over 1228.8 ticks
# a turn (1024 ticks over 300 degrees).
X_VELOCITY = 0.229 * 4096 / 60
X_ACCELERATION = 214.577 * 4096 / 3600
AX_SPEED = 0.111 * (1024 * 360 / 300) / 60


def expected_registers(model: str, velocity: float, acceleration: float) -> dict[str, int]:
    """The profile a head's limits make, rounded down so the limit holds."""
    if model.startswith("AX"):
        return {"moving_speed": math.floor(velocity / AX_SPEED)}
    return {
        "profile_acceleration": math.floor(acceleration / X_ACCELERATION),
        "profile_velocity": math.floor(velocity / X_VELOCITY),
    }


def read_resolution(model: str) -> float:
    return AX_SPEED if model.startswith("AX") else X_VELOCITY


def test_profile_registers_round_down_within_each_register() -> None:
    # 1500 ticks/s on an AX: 659.8 counts of 2.273 ticks/s -> 659 (1498 ticks/s)
    assert ct.profile_registers("AX-18A", 1500.0, 40000.0) == {"moving_speed": 659}
    assert ct.profile_registers("XM430-W350-T", 3000.0, 100000.0) == {
        "profile_acceleration": 409,  # 409.6 counts of 244.1 ticks/s^2
        "profile_velocity": 191,  # 191.9 counts of 15.63 ticks/s
    }
    # the MX-28 (1.0) adds Goal Acceleration(73), 8.583 deg/s^2 = 97.65 ticks/s^2 a count,
    # at most 254; Moving Speed is 0.114 rev/min over 4096 ticks = 7.78 ticks/s a count
    assert ct.profile_registers("MX-28", 1000.0, 10000.0) == {
        "moving_speed": 128,
        "goal_acceleration": 102,
    }
    assert ct.profile_registers("MX-28", 1000.0, 1e6)["goal_acceleration"] == 254
    # below one count: 1 (0 would mean "no limit" in every one of these registers)
    assert ct.profile_registers("XL330-M288-T", 5.0, 100.0) == {
        "profile_acceleration": 1,
        "profile_velocity": 1,
    }
    assert ct.profile_registers("AX-12A", 1e5, 1.0) == {"moving_speed": 1023}
    with pytest.raises(ValueError, match="positive"):
        ct.profile_registers("AX-12A", 0.0, 1.0)


def test_setup_clears_a_time_based_drive_mode_with_torque_off_first() -> None:
    head = load_head()
    bus = RecordingBus(head.names, FakeClock())
    for name in head.names:
        bus.registers[name].update(operating_mode=3, velocity_limit=150, drive_mode=0x05)
    bus.torque["jaw"] = True
    _, failure, _ = setup_servo(bus, head.servo("jaw"), retries=1, deadline_s=0.5)
    assert failure is None
    jaw = bus.registers["jaw"]
    assert jaw["drive_mode"] == 0x01  # velocity-based; the reverse bit kept
    # Velocity Limit(44) = 150 caps Profile Velocity below the head's 191
    assert jaw["profile_velocity"] == 150 and jaw["profile_acceleration"] == 409
    assert bus.torque["jaw"] is False  # EEPROM: torque went off (the session turns it on)


def _square_wave(duration: float, half_period: float) -> Timeline:
    """Every parameter between 0 and 1, a step each ``half_period`` seconds."""
    t = np.arange(0.0, duration + 1e-9, 0.01)
    high = (np.floor(t / half_period) % 2 == 1).astype(np.float64)
    timeline = Timeline()
    timeline.append(Trajectory(t, np.repeat(high[:, None], 4, axis=1)))
    timeline.close()
    return timeline


class _Recorded(DynamixelBus):
    """The real driver, keeping every state it reads back."""

    reads: list[dict[str, ServoState]]

    def read_states(self, *args: Any, **kwargs: Any) -> dict[str, ServoState]:
        states = super().read_states(*args, **kwargs)
        self.reads.append(states)
        return states


@pytest.mark.slow
@pytest.mark.parametrize("path", [default_head_path(), AX_HEAD], ids=["default", "ax12"])
def test_square_wave_never_reads_a_velocity_above_the_limit(path: Path) -> None:
    head: HeadConfig = load_head(path)
    with bus_on_sim(head) as (plain, server):
        plain.close()  # the port is reopened by the recording driver
        bus = _Recorded(plain.head)
        bus.reads = []
        try:
            bus.connect()
            # On the wire: what each servo holds, read through the SDK and in the sim.
            for servo in head.servos:
                want = expected_registers(
                    servo.model, servo.velocity_limit, servo.acceleration_limit
                )
                sim = server.servos[servo.id]
                for reg, value in want.items():
                    assert bus.read_register(servo.name, reg) == value, (servo.name, reg)
                    assert sim.read_field(reg) == value, (servo.name, reg)
            states = bus.read_states()
            limiter = SafetyLimiter(head.servos)
            limiter.reset([states[n].position for n in head.names])
            bus.set_torque(True)
            bus.reads.clear()
            player = Player(head, bus, ServoMap(head.servos), limiter)
            player.play(_square_wave(4.0, 0.5), time.monotonic() + 0.05)
        finally:
            bus.close()
    assert len(bus.reads) >= 100  # frames may be skipped on a loaded machine; most are not
    for servo in head.servos:
        speeds = np.array([abs(r[servo.name].velocity) for r in bus.reads if servo.name in r])
        bound = servo.velocity_limit + read_resolution(servo.model)
        assert speeds.size >= 100, servo.name
        assert speeds.max() <= bound, (servo.name, speeds.max(), bound)
        # not vacuous: each servo ran near its limit on the square wave's edges
        assert speeds.max() >= 0.5 * servo.velocity_limit, (servo.name, speeds.max())
