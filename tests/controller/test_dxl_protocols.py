"""The protocol objects of the Dynamixel driver (controller.dxl.protocol1/protocol2) and the
choice of reader, checked without a bus.

Expectations come from the ROBOTIS e-Manual, written out here by hand:

- Protocol 1.0 "Status Packet", Error byte: bit 0 Input Voltage, 1 Angle Limit,
  2 Overheating, 3 Range, 4 Checksum, 5 Overload, 6 Instruction, 7 unused (0).
- Protocol 2.0 "Status Packet", Error field: bit 7 Alert (the device has a hardware
  problem: read Hardware Error Status), bits 0..6 an error number: 1 Result Fail,
  2 Instruction Error, 3 CRC Error, 4 Data Range Error, 5 Data Length Error, 6 Data Limit
  Error, 7 Access Error.

dynamixel-sdk's own ERRBIT_/ERRNUM_ constants are a second, independent oracle for the
same bit positions. Packets are built byte by byte here (a 1.0 checksum is the inverted
low byte of the sum; the 2.0 CRC-16 is dynamixel.protocol2.crc16, checked against the
SDK in tests/dynamixel/test_protocol2.py).
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest
from dynamixel_sdk import protocol1_packet_handler as sdk1
from dynamixel_sdk import protocol2_packet_handler as sdk2

from controller import control_table as ct
from controller.config import load_head
from controller.dxl.protocol import protocol
from controller.dxl.protocol1 import PROTOCOL_1
from controller.dxl.protocol2 import PROTOCOL_2
from controller.dxl.reads import BulkRead1, FastRead, PerServoRead, SyncRead, choose_reader
from dynamixel.protocol2 import crc16
from tests.harness.layers import imported_packages

DXL = Path(__file__).resolve().parents[2] / "controller" / "dxl"

# --- Protocol 1.0 error byte, bit by bit ---------------------------------------------------

# (bit, the e-manual's name, the SDK's constant, what the driver makes of it)
P1_BITS = [
    (0, "Input Voltage Error", sdk1.ERRBIT_VOLTAGE, "alarm:input_voltage"),
    (1, "Angle Limit Error", sdk1.ERRBIT_ANGLE, "data_limit_error"),
    (2, "Overheating Error", sdk1.ERRBIT_OVERHEAT, "alarm:overheating"),
    (3, "Range Error", sdk1.ERRBIT_RANGE, "data_range_error"),
    (4, "Checksum Error", sdk1.ERRBIT_CHECKSUM, "crc_error"),
    (5, "Overload Error", sdk1.ERRBIT_OVERLOAD, "alarm:overload"),
    (6, "Instruction Error", sdk1.ERRBIT_INSTRUCTION, "instruction_error"),
]


@pytest.mark.parametrize(("bit", "meaning", "sdk_bit", "expected"), P1_BITS)
def test_protocol1_error_byte_bit_by_bit(
    bit: int, meaning: str, sdk_bit: int, expected: str
) -> None:
    assert sdk_bit == 1 << bit, meaning  # the SDK agrees with the manual's bit position
    exc = PROTOCOL_1.status_error(1 << bit, "jaw", "read x")
    assert exc is not None, meaning
    assert exc.servo == "jaw"
    if expected.startswith("alarm:"):
        # An alarm is a hardware error: named with the X series' Hardware Error Status name
        # of the same bit, and taken as an answer where the caller reads the alarms.
        assert exc.kind == "hardware_alert"
        assert expected.removeprefix("alarm:") in str(exc)
        assert PROTOCOL_1.status_error(1 << bit, "jaw", "read x", alert_ok=True) is None
    else:
        assert exc.kind == expected
        assert str(exc) == f"servo jaw: read x: status packet error {expected}"
        # Not an alarm: alert_ok does not excuse it.
        again = PROTOCOL_1.status_error(1 << bit, "jaw", "read x", alert_ok=True)
        assert again is not None and again.kind == expected


def test_protocol1_clean_byte_and_unused_bit_are_no_error() -> None:
    assert PROTOCOL_1.status_error(0, "jaw", "ping") is None
    assert PROTOCOL_1.status_error(0x80, "jaw", "ping") is None  # bit 7 is unused in 1.0


def test_protocol1_alarms_are_exactly_the_hardware_error_bits() -> None:
    alarms = [bit for bit, _m, _s, e in P1_BITS if e.startswith("alarm:")]
    assert sum(1 << b for b in alarms) == ct.ALARM_BITS_1
    exc = PROTOCOL_1.status_error(0x01 | 0x20, "jaw", "read x")
    assert exc is not None and exc.kind == "hardware_alert"
    assert "input_voltage,overload" in str(exc)
    # With alarms excused, the other bits of the same byte still count.
    exc = PROTOCOL_1.status_error(0x20 | 0x08, "jaw", "read x", alert_ok=True)
    assert exc is not None and exc.kind == "data_range_error"


# --- Protocol 2.0 error field ----------------------------------------------------------------

P2_NUMBERS = [
    (1, "Result Fail", sdk2.ERRNUM_RESULT_FAIL, "result_fail"),
    (2, "Instruction Error", sdk2.ERRNUM_INSTRUCTION, "instruction_error"),
    (3, "CRC Error", sdk2.ERRNUM_CRC, "crc_error"),
    (4, "Data Range Error", sdk2.ERRNUM_DATA_RANGE, "data_range_error"),
    (5, "Data Length Error", sdk2.ERRNUM_DATA_LENGTH, "data_length_error"),
    (6, "Data Limit Error", sdk2.ERRNUM_DATA_LIMIT, "data_limit_error"),
    (7, "Access Error", sdk2.ERRNUM_ACCESS, "access_error"),
]


@pytest.mark.parametrize(("number", "meaning", "sdk_number", "expected"), P2_NUMBERS)
def test_protocol2_error_numbers(number: int, meaning: str, sdk_number: int, expected: str) -> None:
    assert sdk_number == number, meaning
    exc = PROTOCOL_2.status_error(number, "jaw", "write y")
    assert exc is not None and exc.kind == expected
    assert str(exc) == f"servo jaw: write y: status packet error {expected}"
    # The alert bit beside an error number: excused, the number still counts.
    exc = PROTOCOL_2.status_error(0x80 | number, "jaw", "write y", alert_ok=True)
    assert exc is not None and exc.kind == expected


def test_protocol2_alert_bit() -> None:
    assert sdk2.ERRBIT_ALERT == 0x80
    exc = PROTOCOL_2.status_error(0x80, "jaw", "read z")
    assert exc is not None and exc.kind == "hardware_alert"
    assert PROTOCOL_2.status_error(0x80, "jaw", "read z", alert_ok=True) is None
    assert PROTOCOL_2.status_error(0, "jaw", "read z") is None
    # An error number the manual does not define is reported, not dropped.
    exc = PROTOCOL_2.status_error(0x15, "jaw", "read z")
    assert exc is not None and exc.kind == "status_error_21"


# --- decode_state on hand-built status packets -----------------------------------------------


def _le(value: int, size: int) -> list[int]:
    return list((value & (2 ** (8 * size) - 1)).to_bytes(size, "little"))


def _status_2(sid: int, error: int, params: list[int]) -> bytes:
    body = [0xFF, 0xFF, 0xFD, 0x00, sid, *_le(len(params) + 4, 2), 0x55, error, *params]
    return bytes(body + _le(crc16(bytes(body)), 2))


def _status_1(sid: int, error: int, params: list[int]) -> bytes:
    body = [sid, len(params) + 2, error, *params]
    return bytes([0xFF, 0xFF, *body, ~sum(body) & 0xFF])


def test_decode_state_protocol2_from_a_packet() -> None:
    # STATE_BLOCK: Present Load(126) 2, Present Velocity(128) 4, Present Position(132) 4.
    assert PROTOCOL_2.state_block == (126, 10)
    params = [*_le(-250, 2), *_le(-7, 4), *_le(3000, 4)]
    packet = _status_2(3, 0, params)
    assert PROTOCOL_2.status_packets(b"\x00\x17" + packet) == [(2, len(packet), 3)]
    data = PROTOCOL_2.data(list(packet))
    assert data == params
    info = ct.MODELS["XL430-W250-T"]
    state = PROTOCOL_2.decode_state(data, info)
    assert state.position == 3000.0
    assert state.velocity == pytest.approx(-7 * 0.229 * 4096 / 60)  # 0.229 rev/min a count
    assert state.effort == pytest.approx(-0.25)  # 0.1 % a count
    assert state.temperature is None
    # A fast read's part has Present Temperature(146) as its 11th byte.
    hot = PROTOCOL_2.decode_state([*params, 41], info)
    assert hot.temperature == 41.0 and hot.position == 3000.0


def test_decode_state_protocol1_from_a_packet() -> None:
    # STATE_BLOCK_1: Present Position(36) 2, Present Speed(38) 2, Present Load(40) 2, the
    # direction of speed and load in bit 10 (set: clockwise, negative).
    assert PROTOCOL_1.state_block == (36, 6)
    params = [*_le(700, 2), *_le(0x400 | 100, 2), *_le(300, 2)]
    packet = _status_1(5, 0, params)
    assert PROTOCOL_1.status_packets(packet) == [(0, len(packet), 5)]
    state = PROTOCOL_1.decode_state(PROTOCOL_1.data(list(packet)), ct.MODELS["AX-12A"])
    assert state.position == 700.0
    # AX-12A: 0.111 rev/min a count, 1024 ticks over 300 degrees.
    assert state.velocity == pytest.approx(-100 * 0.111 * (1024 * 360 / 300) / 60)
    assert state.effort == pytest.approx(0.3)
    assert state.temperature is None


def test_status_packets_skip_damaged_ones() -> None:
    good = _status_1(1, 0, [1, 2])
    bad = bytearray(_status_1(2, 0, [3, 4]))
    bad[-1] ^= 0xFF  # a wrong checksum
    window = bytes(bad) + good
    assert PROTOCOL_1.status_packets(window) == [(len(bad), len(good), 1)]
    good2 = _status_2(7, 0, [9])
    bad2 = bytearray(good2)
    bad2[-2] ^= 0x01  # a wrong CRC
    assert PROTOCOL_2.status_packets(bytes(bad2) + good2) == [(len(bad2), len(good2), 7)]


# --- registers, limits, the rest of what differs ---------------------------------------------


def test_limit_registers() -> None:
    limits = PROTOCOL_2.limit_registers(1000, 3000)
    # X series: Operating Mode first (position control, 3), then Max and Min Position Limit.
    assert list(limits.items()) == [
        ("operating_mode", 3),
        ("max_position_limit", 3000),
        ("min_position_limit", 1000),
    ]
    # AX/MX joint mode: CW Angle Limit(6) low, CCW Angle Limit(8) high.
    assert PROTOCOL_1.limit_registers(100, 900) == {"cw_angle_limit": 100, "ccw_angle_limit": 900}
    assert PROTOCOL_1.register("cw_angle_limit") == (6, 2)
    assert PROTOCOL_1.register("ccw_angle_limit") == (8, 2)
    assert PROTOCOL_2.register("max_position_limit") == (48, 4)
    assert PROTOCOL_2.register("min_position_limit") == (52, 4)


def test_protocol_facts() -> None:
    assert protocol(1) is PROTOCOL_1 and protocol(2) is PROTOCOL_2
    with pytest.raises(ValueError, match="protocol 3"):
        protocol(3)
    with pytest.raises(ValueError, match="no register 'bogus' in Protocol 1.0 servos"):
        PROTOCOL_1.register("bogus")
    assert PROTOCOL_2.eeprom_needs_torque_off and not PROTOCOL_1.eeprom_needs_torque_off
    assert PROTOCOL_2.has_broadcast_ping and not PROTOCOL_1.has_broadcast_ping
    # Status packet offsets agree with the SDK's, and the shortest packets' lengths with
    # the manual (2.0: header 4, ID, length 2, instruction, error, CRC 2; 1.0: header 2,
    # ID, length, error, checksum).
    assert (PROTOCOL_2.pkt_id, PROTOCOL_2.pkt_error) == (sdk2.PKT_ID, sdk2.PKT_ERROR)
    assert (PROTOCOL_1.pkt_id, PROTOCOL_1.pkt_error) == (sdk1.PKT_ID, sdk1.PKT_ERROR)
    assert len(_status_2(1, 0, [])) == PROTOCOL_2.overhead == 11
    assert len(_status_1(1, 0, [])) == PROTOCOL_1.overhead == 6


# --- choose_reader ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("number", "families", "fast_read", "reader"),
    [
        (1, {"ax"}, True, PerServoRead),  # 1.0 has no sync read, the AX no bulk read
        (1, {"ax", "mx"}, True, PerServoRead),  # one AX on the bus: READ a servo
        (1, {"mx"}, True, BulkRead1),
        (1, {"mx"}, False, BulkRead1),  # fast_read is a 2.0 key
        (2, {"x"}, True, FastRead),
        (2, {"x"}, False, SyncRead),
        (2, {"node"}, True, SyncRead),  # the PWM node has no Indirect Data
        (2, {"x", "node"}, True, SyncRead),
    ],
)
def test_choose_reader(number: int, families: set[str], fast_read: bool, reader: type) -> None:
    assert choose_reader(protocol(number), families, fast_read) is reader


def test_the_default_head_reads_by_fast_read() -> None:
    head = load_head()
    families = {ct.MODELS[s.model].family for s in head.servos}
    assert choose_reader(protocol(head.bus.protocol_number), families, True) is FastRead
    assert not dataclasses.is_dataclass(PROTOCOL_2)  # stateless singletons, not configs


# --- the shape the split keeps ---------------------------------------------------------------


def test_the_driver_keeps_its_one_places() -> None:
    sources = {p.name: p.read_text() for p in sorted(DXL.glob("*.py"))}
    # One import of the SDK; no protocol number tested outside the protocol objects; the
    # SDK's is_using flag written in one place (DxlPort.unlock).
    importers = [n for n in sources if "dynamixel_sdk" in imported_packages(DXL / n)]
    assert importers == ["sdk.py"]
    branch = re.compile(r"protocol(_number)?\s*[!=]=\s*[12]\b")
    branches = [n for n, text in sources.items() if branch.search(text)]
    assert [n for n in branches if not n.startswith("protocol")] == []
    writes = [
        (n, m.start())
        for n, text in sources.items()
        for m in re.finditer(r"is_using\s*=[^=]", text)
    ]
    assert [n for n, _ in writes] == ["port.py"]
    assert all(text.count("\n") <= 500 for text in sources.values())
