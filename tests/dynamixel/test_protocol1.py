"""Protocol 1.0 codec: the e-manual's example packets, the checksum, the streaming parser.

The examples are whole packets from emanual.robotis.com/docs/en/dxl/protocol1/; the real
dynamixel_sdk's Protocol1PacketHandler serves as an independent oracle for the checksum.
Portable: runs under MicroPython too (tests/firmware_proto/test_micropython.py).
"""
# ruff: noqa: RUF005 - MicroPython runs this module too: no star-unpacking in displays

from __future__ import annotations

import pytest
from dynamixel_sdk import Protocol1PacketHandler
from hypothesis import given
from hypothesis import strategies as st

from dynamixel import protocol1 as p1


def _hex(text: str) -> bytes:
    return bytes.fromhex(text.replace(" ", ""))


# (id, instruction, params, the packet the e-manual prints)
EMANUAL_PACKETS = [
    (0x01, p1.INST_WRITE, _hex("0C 64 AA"), "FF FF 01 05 03 0C 64 AA DC"),  # checksum example
    (0x01, p1.INST_PING, b"", "FF FF 01 02 01 FB"),
    (0x01, p1.INST_READ, _hex("2B 01"), "FF FF 01 04 02 2B 01 CC"),
    (0xFE, p1.INST_WRITE, _hex("03 01"), "FF FF FE 04 03 03 01 F6"),
    (0x01, p1.INST_REG_WRITE, _hex("1E F4 01"), "FF FF 01 05 04 1E F4 01 E2"),
    (0xFE, p1.INST_ACTION, b"", "FF FF FE 02 05 FA"),
    (0x00, p1.INST_FACTORY_RESET, b"", "FF FF 00 02 06 F7"),
    (
        0xFE,
        p1.INST_SYNC_WRITE,
        _hex("1E 04 00 10 00 50 01 01 20 02 60 03"),
        "FF FF FE 0E 83 1E 04 00 10 00 50 01 01 20 02 60 03 67",
    ),
    (
        0xFE,
        p1.INST_BULK_READ,
        _hex("00 02 01 1E 02 02 24"),
        "FF FF FE 09 92 00 02 01 1E 02 02 24 1D",
    ),
]

# (id, error, data, the status packet the e-manual prints)
EMANUAL_STATUS = [
    (0x01, 0x00, b"", "FF FF 01 02 00 FC"),
    (0x01, 0x00, _hex("20"), "FF FF 01 03 00 20 DB"),
    (0x00, 0x00, b"", "FF FF 00 02 00 FD"),
    (0x01, 0x24, b"", "FF FF 01 02 24 D8"),  # overload + overheating
    (0x01, 0x00, _hex("00 80"), "FF FF 01 04 00 00 80 7A"),
    (0x02, 0x00, _hex("00 80"), "FF FF 02 04 00 00 80 79"),
]


@pytest.mark.parametrize(("dxl_id", "inst", "params", "wire"), EMANUAL_PACKETS)
def test_instruction_packets_match_the_emanual(
    dxl_id: int, inst: int, params: bytes, wire: str
) -> None:
    assert p1.build_packet(dxl_id, inst, params) == _hex(wire)
    (packet,) = p1.Parser().feed(_hex(wire))
    assert (packet.id, packet.instruction, packet.params) == (dxl_id, inst, params)


@pytest.mark.parametrize(("dxl_id", "error", "data", "wire"), EMANUAL_STATUS)
def test_status_packets_match_the_emanual(dxl_id: int, error: int, data: bytes, wire: str) -> None:
    assert p1.build_status(dxl_id, error, data) == _hex(wire)
    (status,) = p1.Parser(status=True).feed(_hex(wire))
    assert status.is_status and (status.id, status.error, status.data) == (dxl_id, error, data)


def test_checksum_by_hand() -> None:
    # the e-manual's worked example: ~(0x01 + 0x05 + 0x03 + 0x0C + 0x64 + 0xAA) = ~0x123
    assert p1.checksum(_hex("01 05 03 0C 64 AA")) == 0xDC
    assert p1.checksum(b"") == 0xFF


class _CapturePort:
    """The PortHandler methods txPacket uses; captures the bytes the SDK would send."""

    def __init__(self) -> None:
        self.is_using = False
        self.sent = b""

    def clearPort(self) -> None:
        pass

    def writePort(self, packet: list[int]) -> int:
        self.sent = bytes(packet)
        return len(packet)


@given(st.integers(0, 0xFE), st.integers(0, 0xFF), st.binary(max_size=40))
def test_packets_match_what_the_sdk_sends(dxl_id: int, inst: int, params: bytes) -> None:
    port = _CapturePort()
    packet = [0, 0, dxl_id, len(params) + 2, inst] + list(params) + [0]
    Protocol1PacketHandler().txPacket(port, packet)
    assert port.sent == p1.build_packet(dxl_id, inst, params)


def test_parser_skips_garbage_and_extra_header_bytes() -> None:
    ping = p1.build_packet(3, p1.INST_PING)
    parser = p1.Parser()
    got = parser.feed(b"\x00\x13\xff" + ping[:3])
    assert got == []
    (packet,) = parser.feed(ping[3:])
    assert packet.id == 3 and packet.instruction == p1.INST_PING
    # FF FF FF 05 ...: the packet starts one byte later
    (later,) = p1.Parser().feed(b"\xff" + p1.build_packet(5, p1.INST_PING))
    assert later.id == 5


def test_parser_drops_a_bad_checksum_and_keeps_going() -> None:
    bad = bytearray(p1.build_packet(1, p1.INST_READ, b"\x24\x02"))
    bad[-1] ^= 0x01
    parser = p1.Parser()
    got = parser.feed(bytes(bad) + p1.build_packet(2, p1.INST_PING))
    assert [q.id for q in got] == [2]
    assert parser.crc_errors == 1


def test_truncated_packet_expires_and_the_rest_is_found() -> None:
    parser = p1.Parser()
    assert parser.feed(p1.build_packet(1, p1.INST_WRITE, bytes(20))[:9]) == []
    assert parser.pending == 9
    got = parser.expire()
    assert got == [] and parser.pending == 0 and parser.expired >= 1
    assert [q.id for q in parser.feed(p1.build_packet(4, p1.INST_PING))] == [4]


def test_lengths_below_two_are_malformed() -> None:
    parser = p1.Parser()
    assert parser.feed(b"\xff\xff\x01\x01\x00\xfd" + p1.build_packet(6, p1.INST_PING))[0].id == 6
    assert parser.malformed == 1


def test_build_refuses_what_cannot_be_sent() -> None:
    with pytest.raises(ValueError, match="0..253"):
        p1.build_packet(0xFF, p1.INST_PING)
    with pytest.raises(ValueError, match="too long"):
        p1.build_packet(1, p1.INST_WRITE, bytes(254))


def test_error_text_names_every_bit() -> None:
    assert p1.error_text(0) == "none"
    assert p1.error_text(0x24) == "overheating|overload"
    assert p1.error_text(0x7F).count("|") == 6
