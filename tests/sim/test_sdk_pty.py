"""Acceptance: the real dynamixel_sdk (PortHandler, PacketHandler 2.0, GroupSyncWrite,
GroupSyncRead, GroupBulkRead) drives the simulator over a real pty.

Nothing here is faked: the SDK writes to /dev/pts/N, the simulator's thread reads the
master side. The SDK keeps its default LATENCY_TIMER (a 34 ms receive timeout): on a
loaded machine an in-process reply can take over 10 ms, and a lowered timeout would turn
scheduling noise into lost replies that were never injected.
"""

from __future__ import annotations

import termios
import time

import dynamixel_sdk as sdk
import pytest
import serial

from dynamixel import protocol2 as p
from sim import (
    BusFaults,
    FaultConfig,
    PtyServer,
    ServoFaults,
    ServoSpec,
    SimServo,
    SimSetup,
    parse_fault_specs,
)
from sim.servo import OVERLOAD_BIT
from tests.harness.sim import server_for_head

VELOCITY_UNIT = 0.229 * 4096 / 60
ADDR_TORQUE, ADDR_PROFILE_VELOCITY, ADDR_GOAL, ADDR_MOVING = 64, 112, 116, 122
ADDR_VELOCITY, ADDR_POSITION = 128, 132


def u32(value: int) -> list[int]:
    return list(p.le_bytes(value, 4))


def signed32(value: int) -> int:
    return value - (1 << 32) if value & 0x80000000 else value


def test_ping_and_broadcast_ping_return_the_real_model_numbers(open_bus) -> None:
    _, port, ph = open_bus()
    assert ph.ping(port, 1) == (1020, sdk.COMM_SUCCESS, 0)
    assert ph.ping(port, 2)[0] == 1060
    assert ph.ping(port, 3)[0] == 1200
    assert ph.ping(port, 9)[1] == sdk.COMM_RX_TIMEOUT
    found, result = ph.broadcastPing(port)
    assert result == sdk.COMM_SUCCESS
    assert {i: model for i, (model, _fw) in found.items()} == {1: 1020, 2: 1060, 3: 1200}


def test_sync_write_then_sync_read_converges_at_profile_velocity(open_bus) -> None:
    server, port, ph = open_bus()
    profile = 60  # 0.229 rev/min units
    setup = sdk.GroupSyncWrite(port, ph, ADDR_PROFILE_VELOCITY, 4)
    for i in (1, 2, 3):
        assert ph.write1ByteTxRx(port, i, ADDR_TORQUE, 1) == (sdk.COMM_SUCCESS, 0)
        setup.addParam(i, u32(profile))
    assert setup.txPacket() == sdk.COMM_SUCCESS
    goals = {1: 2848, 2: 1548, 3: 2648}
    write = sdk.GroupSyncWrite(port, ph, ADDR_GOAL, 4)
    for i, goal in goals.items():
        write.addParam(i, u32(goal))
    assert write.txPacket() == sdk.COMM_SUCCESS

    read = sdk.GroupSyncRead(port, ph, ADDR_VELOCITY, 8)  # present velocity + position
    for i in goals:
        read.addParam(i)
    samples: dict[int, list[tuple[float, int]]] = {i: [] for i in goals}
    cruise_velocities: list[int] = []
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        assert read.txRxPacket() == sdk.COMM_SUCCESS
        now = time.monotonic()
        for i in goals:
            position = signed32(read.getData(i, ADDR_POSITION, 4))
            velocity = signed32(read.getData(i, ADDR_VELOCITY, 4))
            samples[i].append((now, position))
            if 200 < abs(position - 2048) < 400:  # well inside the cruise of every move
                cruise_velocities.append(abs(velocity))
        if all(abs(samples[i][-1][1] - g) == 0 for i, g in goals.items()):
            break
        time.sleep(0.005)
    # converged exactly on the goals
    assert {i: s[-1][1] for i, s in samples.items()} == goals
    # while cruising, Present Velocity is the profile velocity
    assert cruise_velocities and all(v == profile for v in cruise_velocities)
    # and the positions moved at that speed (least-squares slope over the cruise)
    for i, goal in goals.items():
        cruise = [(t, x) for t, x in samples[i] if 100 < abs(x - 2048) < abs(goal - 2048) - 100]
        assert len(cruise) >= 10
        t_mean = sum(t for t, _ in cruise) / len(cruise)
        x_mean = sum(x for _, x in cruise) / len(cruise)
        slope = sum((t - t_mean) * (x - x_mean) for t, x in cruise) / sum(
            (t - t_mean) ** 2 for t, _ in cruise
        )
        assert abs(slope) == pytest.approx(profile * VELOCITY_UNIT, rel=0.05)
    assert server.bus.stats()["instructions"]["sync_read"] >= 10


def test_bulk_read_different_addresses(open_bus) -> None:
    _, port, ph = open_bus()
    bulk = sdk.GroupBulkRead(port, ph)
    assert bulk.addParam(1, ADDR_POSITION, 4)
    assert bulk.addParam(2, 146, 1)  # present temperature
    assert bulk.addParam(3, 144, 2)  # present input voltage
    assert bulk.txRxPacket() == sdk.COMM_SUCCESS
    assert bulk.getData(1, ADDR_POSITION, 4) == 2048
    assert bulk.getData(2, 146, 1) == 25
    assert bulk.getData(3, 144, 2) == 50  # 5.0 V, the XL330's recommended supply


def test_corrupted_crc_sent_by_hand_gets_no_reply(open_bus) -> None:
    server, port, ph = open_bus()
    bad = bytearray(p.build_packet(1, p.INST_PING))
    bad[-1] ^= 0xFF
    port.clearPort()
    port.writePort(bytes(bad))
    time.sleep(0.05)
    assert port.getBytesAvailable() == 0
    assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS  # and the bus still works
    stats = server.stop()
    assert stats["parser"]["crc_errors"] == 1
    assert stats["instructions"] == {"ping": 1}


def test_truncated_packet_is_discarded_without_wedging(open_bus) -> None:
    server, port, ph = open_bus()
    port.writePort(p.build_packet(1, p.INST_WRITE, bytes(40))[:15])
    assert ph.ping(port, 2)[1] == sdk.COMM_SUCCESS  # right behind it
    port.writePort(p.build_packet(1, p.INST_WRITE, bytes(40))[:15])
    time.sleep(0.05)
    assert ph.ping(port, 3)[1] == sdk.COMM_SUCCESS  # after an idle gap
    assert server.stop()["parser"]["expired"] >= 2


def test_every_error_case_returns_its_error_bit(open_bus) -> None:
    _, port, ph = open_bus()
    # unknown instruction -> instruction error
    _, result, error = ph.txRxPacket(port, [0, 0, 0, 0, 1, 3, 0, 0x77, 0, 0])
    assert (result, error) == (sdk.COMM_SUCCESS, p.ERR_INSTRUCTION)
    # ACTION without REG_WRITE -> instruction error (the SDK does not read ACTION's reply)
    _, _, error = ph.txRxPacket(port, [0, 0, 0, 0, 1, 3, 0, p.INST_CLEAR + 0x67, 0, 0])
    assert error == p.ERR_INSTRUCTION
    # out of range -> data range error
    assert ph.write1ByteTxRx(port, 1, 9, 255) == (sdk.COMM_SUCCESS, p.ERR_DATA_RANGE)
    assert ph.write4ByteTxRx(port, 1, ADDR_GOAL, 4096)[1] == p.ERR_DATA_RANGE
    # read-only -> access error
    assert ph.write4ByteTxRx(port, 1, ADDR_POSITION, 5)[1] == p.ERR_ACCESS
    assert ph.write1ByteTxRx(port, 1, ADDR_MOVING, 1)[1] == p.ERR_ACCESS
    # past the end of the table -> access error
    assert ph.read4ByteTxRx(port, 1, 660) == (0, sdk.COMM_SUCCESS, p.ERR_ACCESS)
    # part of a 4-byte register -> data length error
    assert ph.write2ByteTxRx(port, 1, ADDR_GOAL, 100)[1] == p.ERR_DATA_LENGTH
    # EEPROM while torque is on -> access error; fine once torque is off
    assert ph.write1ByteTxRx(port, 1, ADDR_TORQUE, 1) == (sdk.COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, 9, 0)[1] == p.ERR_ACCESS
    assert ph.write1ByteTxRx(port, 1, ADDR_TORQUE, 0)[1] == 0
    assert ph.write1ByteTxRx(port, 1, 9, 0) == (sdk.COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 1, 9) == (0, sdk.COMM_SUCCESS, 0)


def test_reg_write_and_action(open_bus) -> None:
    _, port, ph = open_bus()
    for i in (1, 2):
        assert ph.regWriteTxRx(port, i, 65, 1, [1]) == (sdk.COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 1, 65)[0] == 0
    assert ph.read1ByteTxRx(port, 1, 69)[0] == 1  # Registered Instruction
    assert ph.action(port, sdk.BROADCAST_ID) == sdk.COMM_SUCCESS
    time.sleep(0.01)
    assert ph.read1ByteTxRx(port, 1, 65)[0] == 1
    assert ph.read1ByteTxRx(port, 2, 65)[0] == 1


def test_status_return_level(open_bus) -> None:
    _, port, ph = open_bus()
    # the write that sets level 1 is already answered (or not) by the new level
    assert ph.write1ByteTxRx(port, 2, 68, 1)[0] == sdk.COMM_RX_TIMEOUT
    assert ph.read1ByteTxRx(port, 2, 68) == (1, sdk.COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 2, 65, 1)[0] == sdk.COMM_RX_TIMEOUT  # writes not answered
    assert ph.read1ByteTxRx(port, 2, 65) == (1, sdk.COMM_SUCCESS, 0)  # reads still are


def test_reply_loss_seen_by_the_sdk_matches_what_was_injected(
    open_bus, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A generous receive allowance (2 x 50 ms): a reply that was sent must never look lost
    # to the SDK because the shared machine stalled this process for a few tens of ms.
    monkeypatch.setattr(sdk.port_handler, "LATENCY_TIMER", 50)
    faults = FaultConfig(BusFaults(drop=0.1))
    server, port, ph = open_bus(faults=faults, seed=42)
    attempts = 200
    failures = sum(
        ph.read4ByteTxRx(port, 1, ADDR_POSITION)[1] != sdk.COMM_SUCCESS for _ in range(attempts)
    )
    stats = server.stop()
    assert failures == stats["faults"]["drop"]
    assert 0.05 < failures / attempts < 0.15
    assert stats["replies_sent"] == attempts - failures
    servo = stats["servos"]["1"]
    assert servo["replies_expected"] == attempts == servo["replies"] + servo["faults"]["drop"]


def test_stalled_servo_sets_overload_and_drops_torque(open_bus) -> None:
    servos = [SimServo(1, "XM430", faults=ServoFaults(stall_at=0.0)), SimServo(2, "XL430")]
    server, port, ph = open_bus(servos)
    assert ph.write1ByteTxRx(port, 1, ADDR_TORQUE, 1) == (sdk.COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 1, ADDR_GOAL, 2600) == (sdk.COMM_SUCCESS, 0)
    deadline = time.monotonic() + 5.0
    status = 0
    while time.monotonic() < deadline:
        status, result, _ = ph.read1ByteTxRx(port, 1, 70)
        if result == sdk.COMM_SUCCESS and status:
            break
        time.sleep(0.05)
    assert status == OVERLOAD_BIT
    torque, _, error = ph.read1ByteTxRx(port, 1, ADDR_TORQUE)
    assert torque == 0
    assert error & p.ERR_ALERT  # the alert bit rides on every status packet now
    assert ph.read4ByteTxRx(port, 1, ADDR_POSITION)[0] == 2048  # it never moved
    assert ph.write1ByteTxRx(port, 1, ADDR_TORQUE, 1)[1] == p.ERR_ALERT | p.ERR_RESULT_FAIL
    assert ph.ping(port, 2) == (1060, sdk.COMM_SUCCESS, 0)  # the rest of the bus is fine
    assert ph.reboot(port, 1) == (sdk.COMM_SUCCESS, p.ERR_ALERT)  # replies, then restarts
    assert ph.read1ByteTxRx(port, 1, 70) == (0, sdk.COMM_SUCCESS, 0)
    stats = server.stop()
    assert stats["faults"]["stall"] == 1
    assert stats["hardware_errors"]["overload"] == 1


def test_unplugging_the_bus_closes_the_pty(open_bus) -> None:
    server, port, ph = open_bus(faults=FaultConfig(BusFaults(unplug_at=0.3)))
    assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS
    assert server.wait_unplugged(timeout=5.0)
    with pytest.raises((serial.SerialException, OSError, termios.error)):
        for _ in range(3):  # the first read after the hang-up may still see an empty buffer
            ph.ping(port, 1)
    assert server.stop()["faults"]["unplug"] == 1


def test_wire_timing_on_at_one_megabit(open_bus) -> None:
    server, port, ph = open_bus(wire_timing=True)
    read = sdk.GroupSyncRead(port, ph, ADDR_POSITION, 4)
    for i in (1, 2, 3):
        read.addParam(i)
    assert all(read.txRxPacket() == sdk.COMM_SUCCESS for _ in range(20))
    assert server.stop()["wire_timing"] is True


def test_servos_answer_only_at_their_baud_rate(open_bus) -> None:
    _, port, ph = open_bus()
    assert port.setBaudRate(57600)
    assert ph.ping(port, 1)[1] == sdk.COMM_RX_TIMEOUT
    assert port.setBaudRate(1_000_000)
    assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS


def test_default_head_served_from_its_file() -> None:
    server = server_for_head(None)
    path = server.start()
    try:
        port = sdk.PortHandler(path)
        assert port.openPort()
        ph = sdk.PacketHandler(2.0)
        found, result = ph.broadcastPing(port)
        assert result == sdk.COMM_SUCCESS
        assert {i: m for i, (m, _) in found.items()} == {
            1: 1020,
            2: 1060,
            3: 1200,
            4: 1200,
            5: 1200,
            6: 1200,
        }
        port.closePort()
    finally:
        server.stop()


def test_a_setup_with_overrides() -> None:
    setup = SimSetup(
        (ServoSpec(7, "XL330-M288-T", "jaw", 1900.0),),
        faults=FaultConfig(BusFaults(drop=0.5)),
    )
    server = PtyServer.from_setup(setup, faults=parse_fault_specs(["drop=0"]), seed=1)
    path = server.start()
    try:
        port = sdk.PortHandler(path)
        assert port.openPort()
        ph = sdk.PacketHandler(2.0)
        assert ph.read4ByteTxRx(port, 7, ADDR_POSITION)[:2] == (1900, sdk.COMM_SUCCESS)
        assert server.servos[7].position == 1900  # inspection while serving is locked
        port.closePort()
    finally:
        stats = server.stop()
    assert server.bus.faults.bus.drop == 0.0  # an explicit --fault drop=0 wins
    assert stats["faults"]["drop"] == 0
    assert stats["servos"]["7"]["name"] == "jaw"
