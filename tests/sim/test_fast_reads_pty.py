"""Acceptance: FAST_SYNC_READ, FAST_BULK_READ and indirect addresses, driven over a real pty
by the installed dynamixel_sdk's ``GroupSyncRead.fastSyncRead()`` and
``GroupBulkRead.fastBulkRead()``. Byte-level checks against the e-manual's example packets
are in tests/dynamixel (test_protocol2.py, test_dispatch.py)."""

from __future__ import annotations

import time

import dynamixel_sdk as sdk

from sim import BusFaults, FaultConfig, SimServo

ADDR_TORQUE, ADDR_GOAL, ADDR_LOAD, ADDR_POSITION, ADDR_TEMPERATURE = 64, 116, 126, 132, 146
ADDR_INDIRECT_1, ADDR_INDIRECT_DATA_1 = 168, 224  # X430; the XL330's data starts at 208


def test_fast_sync_read_agrees_with_sync_read(open_bus) -> None:
    server, port, ph = open_bus()
    goals = {1: 2300, 2: 1800, 3: 2100}
    for i, goal in goals.items():
        ph.write1ByteTxRx(port, i, ADDR_TORQUE, 1)
        ph.write4ByteTxRx(port, i, ADDR_GOAL, goal)
    fast = sdk.GroupSyncRead(port, ph, ADDR_POSITION, 4)
    plain = sdk.GroupSyncRead(port, ph, ADDR_POSITION, 4)
    for i in goals:
        fast.addParam(i)
        plain.addParam(i)
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        assert fast.fastSyncRead() == sdk.COMM_SUCCESS
        positions = {i: fast.getData(i, ADDR_POSITION, 4) for i in goals}
        if positions == goals:
            break
        time.sleep(0.01)
    assert positions == goals
    assert plain.txRxPacket() == sdk.COMM_SUCCESS
    assert {i: plain.getData(i, ADDR_POSITION, 4) for i in goals} == goals
    stats = server.stop()
    assert stats["instructions"]["fast_sync_read"] >= 1
    # one status packet for the three servos, yet each servo counts one reply
    assert all(s["replies"] == s["replies_expected"] for s in stats["servos"].values())


def test_fast_bulk_read_different_addresses(open_bus) -> None:
    _, port, ph = open_bus()
    bulk = sdk.GroupBulkRead(port, ph)
    assert bulk.addParam(1, ADDR_POSITION, 4)
    assert bulk.addParam(2, ADDR_TEMPERATURE, 1)
    assert bulk.addParam(3, 144, 2)  # present input voltage
    assert bulk.fastBulkRead() == sdk.COMM_SUCCESS
    assert bulk.getData(1, ADDR_POSITION, 4) == 2048
    assert bulk.getData(2, ADDR_TEMPERATURE, 1) == 25
    assert bulk.getData(3, 144, 2) == 50  # 5.0 V, the XL330's recommended supply


def test_a_missing_servo_fails_the_whole_fast_read(open_bus) -> None:
    server, port, ph = open_bus()
    read = sdk.GroupSyncRead(port, ph, ADDR_POSITION, 4)
    for i in (1, 9, 2):
        read.addParam(i)
    # Servo 1 announces three parts and servo 2 sends its own, but the packet never
    # completes: the SDK reports it corrupt (or, if the machine is slow enough that even
    # the first part comes late, a timeout). Either way no data is taken.
    assert read.fastSyncRead() in (sdk.COMM_RX_CORRUPT, sdk.COMM_RX_TIMEOUT)
    assert not read.isAvailable(1, ADDR_POSITION, 4)
    assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS  # and the bus is fine afterwards
    stats = server.stop()
    assert [stats["servos"][str(i)]["replies"] for i in (1, 2)] == [2, 1]  # part + ping, part


def test_indirect_addresses_gather_telemetry_for_one_fast_read(open_bus) -> None:
    servos = [SimServo(1, "XM430"), SimServo(2, "XL430")]
    _, port, ph = open_bus(servos)
    # Indirect Data 1..11 = goal (4), load/current (2), position (4), temperature (1)
    sources = [*range(116, 120), 126, 127, *range(132, 136), 146]
    for i in (1, 2):
        for n, address in enumerate(sources):
            result = ph.write2ByteTxRx(port, i, ADDR_INDIRECT_1 + 2 * n, address)
            assert result == (sdk.COMM_SUCCESS, 0)
        ph.write1ByteTxRx(port, i, ADDR_TORQUE, 1)
    # a goal written through Indirect Data 1..4 moves the servo like one at 116
    assert ph.write4ByteTxRx(port, 2, ADDR_INDIRECT_DATA_1, 2400) == (sdk.COMM_SUCCESS, 0)
    read = sdk.GroupSyncRead(port, ph, ADDR_INDIRECT_DATA_1, len(sources))
    read.addParam(1)
    read.addParam(2)
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        assert read.fastSyncRead() == sdk.COMM_SUCCESS
        if read.getData(2, ADDR_INDIRECT_DATA_1 + 6, 4) == 2400:
            break
        time.sleep(0.02)
    for i in (1, 2):
        goal = read.getData(i, ADDR_INDIRECT_DATA_1, 4)
        position = read.getData(i, ADDR_INDIRECT_DATA_1 + 6, 4)
        temperature = read.getData(i, ADDR_INDIRECT_DATA_1 + 10, 1)
        assert goal == position == (2048 if i == 1 else 2400)
        assert temperature == ph.read1ByteTxRx(port, i, ADDR_TEMPERATURE)[0]
    assert ph.read4ByteTxRx(port, 2, ADDR_GOAL)[0] == 2400
    # reading the indirect block gives the same bytes as the registers it stands for
    assert (
        ph.readTxRx(port, 1, ADDR_INDIRECT_DATA_1 + 6, 4)[0]
        == ph.readTxRx(port, 1, ADDR_POSITION, 4)[0]
    )


def test_injected_faults_are_counted_per_fast_read_part(open_bus) -> None:
    server, port, ph = open_bus(faults=FaultConfig(BusFaults(drop=0.2, corrupt=0.1)), seed=3)
    read = sdk.GroupSyncRead(port, ph, ADDR_POSITION, 4)
    for i in (1, 2, 3):
        read.addParam(i)
    attempts = 150
    failures = sum(read.fastSyncRead() != sdk.COMM_SUCCESS for _ in range(attempts))
    stats = server.stop()
    faults = stats["faults"]
    # a fast read fails if any of its three parts was dropped or damaged
    assert 0 < failures < attempts
    assert faults["drop"] + faults["corrupt"] >= failures
    for servo in stats["servos"].values():
        f = servo["faults"]
        assert servo["replies_expected"] == attempts
        assert servo["replies_expected"] == servo["replies"] + f["drop"] + f["silenced"]
    total = sum(s["faults"]["drop"] for s in stats["servos"].values())
    assert total == faults["drop"]
