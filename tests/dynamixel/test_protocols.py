"""The device side's protocol objects (dynamixel/protocols.py): each difference between the
protocols, checked against bytes and numbers worked out by hand from the e-manual. Portable:
runs under MicroPython too."""

from __future__ import annotations

import pytest

from dynamixel import ax_mx
from dynamixel.dispatch import Dispatcher
from dynamixel.protocols import PROTOCOL_1, PROTOCOL_2, PROTOCOLS, device_protocol


def test_device_protocol_finds_each_and_refuses_other_numbers() -> None:
    assert device_protocol(1) is PROTOCOL_1 and device_protocol(2) is PROTOCOL_2
    assert PROTOCOL_1.number == 1 and PROTOCOL_2.number == 2
    for bad in (0, 3, "2"):
        with pytest.raises(ValueError, match="protocol must be 1 or 2"):
            device_protocol(bad)  # type: ignore[arg-type]


def test_ids_and_parameter_widths() -> None:
    # 2.0 keeps 0xFD for its header's stuffing byte, so its last unicast ID is 252.
    assert (PROTOCOL_2.max_id, PROTOCOL_1.max_id) == (252, 253)
    assert (PROTOCOL_2.address_size, PROTOCOL_1.address_size) == (2, 1)


def test_every_broadcast_instruction_names_a_dispatcher_method() -> None:
    for wire in PROTOCOLS.values():
        for code, name in wire.multi.items():
            assert callable(getattr(Dispatcher, name)), (wire.number, code, name)
            assert code not in wire.single
    # 1.0 has no REBOOT (0x08) nor CLEAR (0x10); 2.0 has both, one device at a time.
    assert 0x08 in PROTOCOL_2.single and 0x10 in PROTOCOL_2.single
    assert 0x08 not in PROTOCOL_1.single and 0x10 not in PROTOCOL_1.single


def test_error_byte() -> None:
    # 2.0: the code itself, plus the alert bit 0x80 while Hardware Error Status is set.
    assert PROTOCOL_2.wire_error(0x07, 0) == 0x07
    assert PROTOCOL_2.wire_error(0x07, 0x20) == 0x87
    # 1.0: data limit (0x06) is the Angle Limit bit 0x02, data length (0x05) the Range bit
    # 0x08; the alarm bits (overload 0x20, overheating 0x04, voltage 0x01) ride along and
    # the others (0x10 electrical shock, 0x08 encoder) do not.
    assert PROTOCOL_1.wire_error(0x06, 0) == 0x02
    assert PROTOCOL_1.wire_error(0x05, 0x25) == 0x08 | 0x25
    assert PROTOCOL_1.wire_error(0x00, 0x18) == 0x00


def test_status_packets() -> None:
    # 1.0: FF FF ID LEN ERR [data] CHK, LEN = 2 + data, CHK = ~(ID + LEN + ERR) & 0xFF.
    assert PROTOCOL_1.build_status(1, 0, b"") == bytes([0xFF, 0xFF, 1, 2, 0, 0xFC])
    # 2.0: FF FF FD 00 ID LEN_L LEN_H 0x55 ERR [data] CRC_L CRC_H, LEN = 4 + data.
    packet = PROTOCOL_2.build_status(1, 0, b"")
    assert packet[:9] == bytes([0xFF, 0xFF, 0xFD, 0x00, 1, 4, 0, 0x55, 0]) and len(packet) == 11
    assert PROTOCOL_2.is_status(0x55) and not PROTOCOL_1.is_status(0x55)


def test_ping_data() -> None:
    # Model Number 1020 = 0x03FC, little-endian, then Firmware Version 45 = 0x2D.
    assert PROTOCOL_2.ping_data(1020, 45) == bytes([0xFC, 0x03, 0x2D])
    assert PROTOCOL_1.ping_data(12, 24) == b""


def test_factory_reset_option() -> None:
    assert PROTOCOL_2.reset_option(bytes([0x01]), False) == 0x01
    assert PROTOCOL_2.reset_option(bytes([0x02]), True) == 0x02
    assert PROTOCOL_2.reset_option(b"", False) == 0xFF
    # A broadcast "reset everything" is not carried out in 2.0 (the ID would be lost).
    assert PROTOCOL_2.reset_option(bytes([0xFF]), True) is None
    assert PROTOCOL_1.reset_option(b"", True) == 0xFF  # 1.0 has no option


def test_bulk_read_layouts() -> None:
    # 2.0: ID, address (2), length (2): ID 1 reads 4 bytes at 132.
    assert PROTOCOL_2.bulk_entries(bytes([1, 0x84, 0x00, 0x04, 0x00])) == [(1, 132, 4)]
    assert PROTOCOL_2.bulk_entries(bytes([1, 0x84, 0x00, 0x04])) == []
    # 1.0: 0x00, then length, ID, address: ID 5 reads 2 bytes at 36.
    assert PROTOCOL_1.bulk_entries(bytes([0, 2, 5, 36, 2, 6, 36])) == [(5, 36, 2), (6, 36, 2)]
    assert PROTOCOL_1.bulk_entries(bytes([1, 2, 5, 36])) == []
    assert PROTOCOL_1.bulk_entries(bytes([0, 2, 5])) == []


def test_baud_rates() -> None:
    mx = PROTOCOL_1.baud_rates(ax_mx.MX_28)
    assert mx[1] == 1000000 and mx[34] == 2000000 // 35 and mx[250] == 2250000
    # 57600 bps is heard by a UART at 57142 (0.8 % off, within 3 %), 9600 is not.
    assert PROTOCOL_1.hears(57142, 57600) and not PROTOCOL_1.hears(57142, 9600)
    assert PROTOCOL_1.baud_value(57600, ax_mx.MX_28, mx) == 34
    with pytest.raises(ValueError):
        PROTOCOL_1.baud_value(50, ax_mx.MX_28, mx)
    x = PROTOCOL_2.baud_rates(1060)  # XL430-W250-T
    assert x[1] == 57600 and x[3] == 1000000
    assert PROTOCOL_2.hears(57600, 57600) and not PROTOCOL_2.hears(57600, 57142)
    assert PROTOCOL_2.baud_value(1000000, 1060, x) == 3
    with pytest.raises(ValueError, match="57142"):
        PROTOCOL_2.baud_value(57142, 1060, x)
    assert "57600" in PROTOCOL_2.baud_hint(x) and "2000000/(n+1)" in PROTOCOL_1.baud_hint(mx)
