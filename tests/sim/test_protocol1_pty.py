"""Acceptance: Protocol 1.0 servos (AX-12A, AX-18A, MX-28) driven by the real dynamixel_sdk's
``PacketHandler(1.0)`` over a real pty.

Nothing here is faked: the SDK writes to /dev/pts/N, the simulator's thread serves it. The
SDK 4.1's ``GroupBulkRead`` cannot send a 1.0 bulk read (it calls the 1.0 handler's
``bulkReadTx`` with a 2.0-only argument), so the bulk read goes through the handler's
``bulkReadTx``/``readRx``, which is what ``GroupBulkRead`` would do.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import dynamixel_sdk as sdk
import pytest

from dynamixel import protocol1 as p1
from sim import PtyServer, ServoFaults, ServoSpec, SimSetup, parse_fault_specs

ADDR_CW, ADDR_CCW, ADDR_TORQUE, ADDR_GOAL, ADDR_SPEED = 6, 8, 24, 30, 32
ADDR_TORQUE_LIMIT, ADDR_POSITION, ADDR_PRESENT_SPEED, ADDR_MOVING = 34, 36, 38, 46
AX_TICKS_PER_S_AT_FULL = 59 * 1024 / 300 * 360 / 60  # 59 rev/min: 1208 ticks/s


def _setup(*specs: tuple[int, str], **faults: ServoFaults) -> SimSetup:
    from sim import FaultConfig

    servos = tuple(ServoSpec(i, model, f"s{i}") for i, model in specs)
    return SimSetup(servos, faults=FaultConfig(servos={int(k[1:]): v for k, v in faults.items()}))


@pytest.fixture
def bus1() -> Iterator[tuple[PtyServer, sdk.PortHandler, sdk.Protocol1PacketHandler]]:
    server = PtyServer.from_setup(_setup((1, "AX-12A"), (2, "AX-18A"), (3, "MX-28")))
    port = sdk.PortHandler(server.start())
    assert port.openPort() and port.setBaudRate(1_000_000)
    yield server, port, sdk.PacketHandler(1.0)
    port.closePort()
    server.stop()


def test_ping_answers_the_model_numbers(bus1: tuple) -> None:
    server, port, ph = bus1
    # the SDK's 1.0 ping is a PING, then a READ of Model Number(0)
    assert ph.ping(port, 1) == (12, sdk.COMM_SUCCESS, 0)
    assert ph.ping(port, 2)[:2] == (18, sdk.COMM_SUCCESS)
    assert ph.ping(port, 3)[:2] == (29, sdk.COMM_SUCCESS)
    assert ph.ping(port, 9)[1] == sdk.COMM_RX_TIMEOUT
    assert server.stop()["protocol"] == 1


def test_a_goal_at_30_converges_in_present_position_36(bus1: tuple) -> None:
    server, port, ph = bus1
    assert ph.read2ByteTxRx(port, 1, ADDR_POSITION) == (512, sdk.COMM_SUCCESS, 0)  # centre
    assert ph.write1ByteTxRx(port, 1, ADDR_TORQUE, 1) == (sdk.COMM_SUCCESS, 0)
    assert ph.write2ByteTxRx(port, 1, ADDR_GOAL, 800) == (sdk.COMM_SUCCESS, 0)
    samples: list[tuple[float, int]] = []
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        position, result, error = ph.read2ByteTxRx(port, 1, ADDR_POSITION)
        assert (result, error) == (sdk.COMM_SUCCESS, 0)
        samples.append((time.monotonic(), position))
        if position == 800 and ph.read1ByteTxRx(port, 1, ADDR_MOVING)[0] == 0:
            break
        time.sleep(0.01)
    assert samples[-1][1] == 800
    # Moving Speed 0 = as fast as it goes: the no-load 59 rev/min, 0.29 degrees a tick;
    # 288 ticks take at least 288 / 1208 = 0.24 s
    assert samples[-1][0] - samples[0][0] >= 288 / AX_TICKS_PER_S_AT_FULL * 0.9
    assert server.servos[1].position == pytest.approx(800, abs=0.5)


def test_moving_speed_sets_the_speed(bus1: tuple) -> None:
    _, port, ph = bus1
    speed = 300  # 0.111 rev/min a count: 33.3 rev/min, 682 ticks/s
    ph.write1ByteTxRx(port, 2, ADDR_TORQUE, 1)
    assert ph.write2ByteTxRx(port, 2, ADDR_SPEED, speed) == (sdk.COMM_SUCCESS, 0)
    assert ph.write2ByteTxRx(port, 2, ADDR_GOAL, 900) == (sdk.COMM_SUCCESS, 0)
    readings = []
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline and len(readings) < 30:
        value, result, _ = ph.read2ByteTxRx(port, 2, ADDR_PRESENT_SPEED)
        position = ph.read2ByteTxRx(port, 2, ADDR_POSITION)[0]
        if result == sdk.COMM_SUCCESS and 600 < position < 850:
            readings.append(value)
        time.sleep(0.01)
    assert readings and all(value == speed for value in readings)  # counter-clockwise: bit 10 0


def test_error_bits_of_protocol_one(bus1: tuple) -> None:
    _, port, ph = bus1
    # Goal beyond the angle limits: Angle Limit Error, nothing changes
    assert ph.write2ByteTxRx(port, 1, ADDR_CCW, 700) == (sdk.COMM_SUCCESS, 0)
    assert ph.write2ByteTxRx(port, 1, ADDR_GOAL, 900) == (sdk.COMM_SUCCESS, p1.ERR_ANGLE_LIMIT)
    assert ph.read2ByteTxRx(port, 1, ADDR_GOAL)[0] == 512
    # out of range, read-only: Range Error; an unknown instruction: Instruction Error
    assert ph.write2ByteTxRx(port, 1, ADDR_GOAL, 1024)[1] == p1.ERR_RANGE
    assert ph.write2ByteTxRx(port, 1, ADDR_POSITION, 5)[1] == p1.ERR_RANGE
    _, result, error = ph.txRxPacket(port, [0, 0, 1, 2, 0x77, 0])
    assert (result, error) == (sdk.COMM_SUCCESS, p1.ERR_INSTRUCTION)


def test_a_bad_checksum_gets_no_reply(bus1: tuple) -> None:
    server, port, ph = bus1
    bad = bytearray(p1.build_packet(1, p1.INST_PING))
    bad[-1] ^= 0xFF
    port.clearPort()
    port.writePort(bytes(bad))
    time.sleep(0.05)
    assert port.getBytesAvailable() == 0
    assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS  # and the bus still works
    stats = server.stop()
    assert stats["parser"]["crc_errors"] == 1
    assert stats["instructions"] == {"ping": 1, "read": 1}


def test_sync_write_moves_several(bus1: tuple) -> None:
    server, port, ph = bus1
    for i in (1, 2):
        ph.write1ByteTxRx(port, i, ADDR_TORQUE, 1)
    write = sdk.GroupSyncWrite(port, ph, ADDR_GOAL, 2)
    write.addParam(1, [0x00, 0x02])  # 512: already there
    write.addParam(2, [0x20, 0x03])  # 800
    assert write.txPacket() == sdk.COMM_SUCCESS
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and ph.read2ByteTxRx(port, 2, ADDR_POSITION)[0] != 800:
        time.sleep(0.02)
    assert ph.read2ByteTxRx(port, 2, ADDR_POSITION)[0] == 800
    assert server.bus.stats()["instructions"]["sync_write"] == 1


def test_bulk_read_on_mx_only(bus1: tuple) -> None:
    _, port, ph = bus1
    # 0x00, then (length, ID, address): the MX-28's position and its moving flag
    assert ph.bulkReadTx(port, [2, 3, ADDR_POSITION], 3) == sdk.COMM_SUCCESS
    data, result, error = ph.readRx(port, 3, 2)
    assert (result, error) == (sdk.COMM_SUCCESS, 0) and data[0] | data[1] << 8 == 2048
    # an AX does not implement BULK_READ: it stays silent (a broadcast gets no error reply)
    assert ph.bulkReadTx(port, [2, 1, ADDR_POSITION], 3) == sdk.COMM_SUCCESS
    assert ph.readRx(port, 1, 2)[1] == sdk.COMM_RX_TIMEOUT


def test_overload_drops_torque_limit_until_it_is_written_again() -> None:
    server = PtyServer.from_setup(_setup((1, "AX-12A"), s1=ServoFaults(stall_at=0.0)))
    port = sdk.PortHandler(server.start())
    try:
        assert port.openPort()
        ph = sdk.PacketHandler(1.0)
        ph.write1ByteTxRx(port, 1, ADDR_TORQUE, 1)
        assert ph.write2ByteTxRx(port, 1, ADDR_GOAL, 800) == (sdk.COMM_SUCCESS, 0)
        deadline = time.monotonic() + 5.0
        error = 0
        while time.monotonic() < deadline and not error:
            _, _, error = ph.read2ByteTxRx(port, 1, ADDR_POSITION)
            time.sleep(0.05)
        assert error == p1.ERR_OVERLOAD  # on every status packet from now on
        assert ph.read2ByteTxRx(port, 1, ADDR_TORQUE_LIMIT)[:2] == (0, sdk.COMM_SUCCESS)
        assert ph.ping(port, 1)[2] == p1.ERR_OVERLOAD
        # the recovery Protocol 1.0 has (no REBOOT): Torque Limit written back
        assert ph.write2ByteTxRx(port, 1, ADDR_TORQUE_LIMIT, 1023) == (sdk.COMM_SUCCESS, 0)
        assert ph.ping(port, 1)[2] == 0
        assert ph.reboot(port, 1)[0] == sdk.COMM_NOT_AVAILABLE  # the SDK has no 1.0 reboot
        port.closePort()
    finally:
        stats = server.stop()
    assert stats["hardware_errors"]["overload"] == 1 and stats["faults"]["stall"] == 1


def test_servos_answer_only_near_their_baud_rate() -> None:
    # an MX-28 at its factory Baud Rate 34 (57142 bps) hears a 57600 bps client (0.8 % off)
    server = PtyServer.from_setup(
        SimSetup((ServoSpec(1, "MX-28", "mx"),), baudrate=57600),
        faults=parse_fault_specs([]),
    )
    port = sdk.PortHandler(server.start())
    try:
        assert port.openPort() and port.setBaudRate(57600)
        ph = sdk.PacketHandler(1.0)
        assert ph.read1ByteTxRx(port, 1, 4) == (34, sdk.COMM_SUCCESS, 0)
        assert port.setBaudRate(115200)
        assert ph.ping(port, 1)[1] == sdk.COMM_RX_TIMEOUT
        port.closePort()
    finally:
        server.stop()
