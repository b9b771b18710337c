"""Protocol 1.0 in the controller: AX-12A / AX-18A / MX-28 head files, through the real
dynamixel-sdk ``PacketHandler(1.0)`` over the simulator's pty (served from this process).

The numbers come from the e-manual: AX positions 0..1023 (0.29 degrees a tick), Goal
Position at 30 (2 bytes), Present Position at 36, CW/CCW Angle Limit at 6/8, Lock at 47.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from controller import control_table as ct
from controller.config import ConfigError, head_from_dict, load_head
from controller.dynamixel import DynamixelBus, scan
from talkinghead.commands.sim_setup import server_for_head
from talkinghead.session import SIM_LATENCY_MS
from tests.controller.conftest import bus_on_sim
from tests.sim_time import sim_time_port

AX_HEAD = Path(__file__).resolve().parents[2] / "controller" / "heads" / "ax12-mouth.toml"


def _servo(name: str, sid: int, model: str, lo: int, hi: int) -> dict[str, object]:
    return {
        "name": name,
        "id": sid,
        "model": model,
        "neutral": lo,
        "min": lo,
        "max": hi,
        "map": {"jaw_rotation": 1.0},
    }


def test_the_shipped_protocol_1_head_loads() -> None:
    head = load_head(AX_HEAD)
    assert head.bus.protocol == 1.0 and head.bus.protocol_number == 1
    assert {ct.MODELS[s.model].protocol for s in head.servos} == {1}
    assert head.bus.on_hardware_error == "reboot"


@pytest.mark.parametrize("value", [1, 1.0, 2, 2.0])
def test_protocol_accepts_1_and_2(value: float) -> None:
    model = "AX-12A" if int(value) == 1 else "XL430-W250-T"
    head = head_from_dict({"bus": {"protocol": value}, "servos": [_servo("a", 1, model, 0, 800)]})
    assert head.bus.protocol == float(value)


@pytest.mark.parametrize("value", [3, 1.5, 0, True, "1"])
def test_other_protocols_are_refused(value: object) -> None:
    with pytest.raises(ConfigError, match="protocol"):
        head_from_dict({"bus": {"protocol": value}, "servos": [_servo("a", 1, "AX-12A", 0, 9)]})


def test_a_model_of_the_other_protocol_is_refused_naming_the_servo() -> None:
    data = {
        "bus": {"protocol": 1},
        "servos": [_servo("a", 1, "AX-12A", 0, 900), _servo("b", 2, "XL430-W250-T", 0, 900)],
    }
    with pytest.raises(ConfigError, match=r"servos\[1\]\(b\).*XL430-W250-T speaks Protocol 2"):
        head_from_dict(data, "h.toml")


def test_ax_positions_stop_at_1023_and_mx_at_4095() -> None:
    # 1024 ticks over 300 degrees (AX), 4096 a turn (MX-28): the e-manual's ranges.
    with pytest.raises(ConfigError, match=r"AX-12A's position range 0\.\.1023"):
        head_from_dict({"bus": {"protocol": 1}, "servos": [_servo("a", 1, "AX-12A", 0, 1024)]})
    mx = head_from_dict({"bus": {"protocol": 1}, "servos": [_servo("a", 1, "MX-28", 0, 4095)]})
    assert mx.servos[0].max == 4095
    assert ct.MODELS["AX-18A"].position_range == (0, 1023)


def test_protocol_1_speed_and_load_carry_the_direction_in_bit_10() -> None:
    assert ct.from_direction_bit(100) == 100
    assert ct.from_direction_bit(0x400 | 100) == -100
    # AX: 0.111 rev/min a count, 1228.8 ticks a turn (1024 over 300 degrees).
    assert ct.MODELS["AX-12A"].velocity_unit == pytest.approx(0.111 * 1228.8 / 60)


@pytest.fixture
def ax_bus() -> Iterator[tuple[DynamixelBus, object]]:
    with bus_on_sim(load_head(AX_HEAD)) as served:
        yield served


def test_setup_writes_the_limits_to_cw_ccw_angle_limit_and_goals_converge(
    ax_bus: tuple[DynamixelBus, object],
) -> None:
    bus, server = ax_bus
    bus.connect()
    assert bus.read_mode == "read"  # AX: no sync read, no bulk read
    assert bus.limits_written == list(bus.head.names) and not bus.setup_failures
    for servo in bus.head.servos:
        sim_servo = server.servos[servo.id]  # type: ignore[attr-defined]
        assert sim_servo.read_field("cw_angle_limit") == servo.min  # register 6
        assert sim_servo.read_field("ccw_angle_limit") == servo.max  # register 8
    bus.set_torque(True)
    bus.write_goals({"jaw": 650})
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        state = bus.read_states()["jaw"]
        if abs(state.position - 650) <= 1:
            break
        time.sleep(0.02)
    assert abs(state.position - 650) <= 1
    assert server.servos[1].read_field("goal_position") == 650  # type: ignore[attr-defined]
    assert bus.read_hardware_error("jaw") == []
    # The ledger counts each reply as the sim does (a 1.0 ping is two: PING, READ model).
    stats = server.stop()  # type: ignore[attr-defined]
    for sid, servo in stats["servos"].items():
        mine = bus.faults.replies.outcomes[servo["name"]]
        assert sum(mine.values()) == servo["replies_expected"], (sid, mine)


def test_a_locked_eeprom_is_a_setup_failure_that_says_how_to_unlock(
    ax_bus: tuple[DynamixelBus, object],
) -> None:
    bus, server = ax_bus
    lip = server.servos[2]  # type: ignore[attr-defined]
    assert lip.write_field("lock", 1) == 0
    bus.connect()
    failure = {f.servo: f for f in bus.setup_failures}["lower_lip"]
    assert failure.stage == "limits" and "eeprom_locked" in failure.reason
    assert any("power the servo off and on" in str(e["message"]) for e in bus.faults.events)
    assert lip.read_field("ccw_angle_limit") == 1023  # untouched


def test_an_mx_head_reads_its_state_by_one_bulk_read() -> None:
    data = {
        "bus": {"protocol": 1, "port": "sim"},
        "servos": [_servo("a", 1, "MX-28", 1800, 2300), _servo("b", 2, "MX-28", 1900, 2200)],
    }
    head = head_from_dict(data)
    server = server_for_head(head)
    path = server.start()
    try:
        bus = DynamixelBus(head.with_bus(port=path, latency_timer_ms=SIM_LATENCY_MS))
        bus.connect()
        assert bus.read_mode == "bulk_read"
        states = bus.read_states()
        assert set(states) == {"a", "b"} and states["a"].position == 1800
        bus.close()
    finally:
        stats = server.stop()
    assert stats["instructions"]["bulk_read"] == 1  # both servos in one instruction
    assert stats["instructions"].get("read", 0) >= 1  # setup reads, not state reads


def test_scan_reports_each_servos_protocol() -> None:
    # On the simulator's clock (tests/sim_time.py): a ping's reply is there when it is
    # looked for, so a 2 ms receive window misses no servo on a busy machine.
    with sim_time_port(load_head(AX_HEAD)) as (url, _, _):
        found = scan(url, [1_000_000], ids=range(0, 6), latency_ms=2.0)
    assert [(f.id, f.model, f.protocol) for f in found] == [
        (1, "AX-18A", 1),
        (2, "AX-12A", 1),
        (3, "AX-12A", 1),
        (4, "AX-12A", 1),
    ]
    with sim_time_port(load_head()) as (url, _, _):  # the default head: Protocol 2.0
        found = scan(url, [1_000_000], ids=[1, 2, 3], latency_ms=2.0)
    assert [(f.id, f.protocol) for f in found] == [(1, 2), (2, 2), (3, 2)]


def test_a_full_scan_skips_the_1_0_sweep_at_a_rate_where_2_0_servos_answered() -> None:
    # One wire runs one protocol: after a 2.0 broadcast ping found the default head's six
    # servos, no 1.0 packet goes out at that rate (the sim's 2.0 parser would discard it).
    server = server_for_head(None)
    path = server.start()
    try:
        found = scan(path, [1_000_000], latency_ms=2.0)
    finally:
        stats = server.stop()
    assert [(f.id, f.protocol) for f in found] == [(i, 2) for i in range(1, 7)]
    assert stats["parser"]["discarded_bytes"] == 0
    assert stats["instructions"]["ping"] == 1  # the broadcast ping alone
