"""Protocol 2.0 codec: CRC vectors from the e-manual, byte stuffing, the streaming parser.

The e-manual examples (emanual.robotis.com/docs/en/dxl/protocol2/, "Instruction Details")
are whole packets with their CRC; the real dynamixel_sdk serves as an independent oracle
for the CRC and for byte stuffing.
"""

from __future__ import annotations

import pytest
from dynamixel_sdk import Protocol2PacketHandler
from hypothesis import given, settings
from hypothesis import strategies as st

from dynamixel import protocol2 as p

# (id, instruction, params, the complete packet the e-manual prints)
EMANUAL_PACKETS = [
    (0x01, p.INST_PING, b"", "FF FF FD 00 01 03 00 01 19 4E"),
    (0xFE, p.INST_PING, b"", "FF FF FD 00 FE 03 00 01 31 42"),
    (0x01, p.INST_READ, bytes.fromhex("84000400"), "FF FF FD 00 01 07 00 02 84 00 04 00 1D 15"),
    (
        0x01,
        p.INST_WRITE,
        bytes.fromhex("740000020000"),
        "FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89",
    ),
    (
        0x01,
        p.INST_REG_WRITE,
        bytes.fromhex("6800C8000000"),
        "FF FF FD 00 01 09 00 04 68 00 C8 00 00 00 AE 8E",
    ),
    (0x01, p.INST_ACTION, b"", "FF FF FD 00 01 03 00 05 02 CE"),
    (0x01, p.INST_FACTORY_RESET, b"\x01", "FF FF FD 00 01 04 00 06 01 A1 E6"),
    (0x01, p.INST_REBOOT, b"", "FF FF FD 00 01 03 00 08 2F 4E"),
    (
        0x01,
        p.INST_CLEAR,
        bytes.fromhex("0144584C22"),
        "FF FF FD 00 01 08 00 10 01 44 58 4C 22 B1 DC",
    ),
    (
        0xFE,
        p.INST_SYNC_READ,
        bytes.fromhex("840004000102"),
        "FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA",
    ),
    (
        0xFE,
        p.INST_SYNC_WRITE,
        bytes.fromhex("7400040001960000000 2AA000000".replace(" ", "")),
        "FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87",
    ),
    (
        0xFE,
        p.INST_BULK_READ,
        bytes.fromhex("01900002000292000100"),
        "FF FF FD 00 FE 0D 00 92 01 90 00 02 00 02 92 00 01 00 1A 05",
    ),
    (
        0xFE,
        p.INST_BULK_WRITE,
        bytes.fromhex("01200002 00A000 021F00010050".replace(" ", "")),
        "FF FF FD 00 FE 10 00 93 01 20 00 02 00 A0 00 02 1F 00 01 00 50 B7 68",
    ),
]

# (id, error, data, the status packet the e-manual prints)
EMANUAL_STATUS = [
    (0x01, 0, bytes.fromhex("060426"), "FF FF FD 00 01 07 00 55 00 06 04 26 65 5D"),
    (0x02, 0, bytes.fromhex("060426"), "FF FF FD 00 02 07 00 55 00 06 04 26 6F 6D"),
    (0x01, 0, bytes.fromhex("A6000000"), "FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0"),
    (0x02, 0, bytes.fromhex("1F080000"), "FF FF FD 00 02 08 00 55 00 1F 08 00 00 BA BE"),
    (0x01, 0, b"", "FF FF FD 00 01 04 00 55 00 A1 0C"),
    (0x01, 0, bytes.fromhex("7700"), "FF FF FD 00 01 06 00 55 00 77 00 C3 69"),
    (0x02, 0, bytes.fromhex("24"), "FF FF FD 00 02 05 00 55 00 24 8B A9"),
]


def _hex(text: str) -> bytes:
    return bytes.fromhex(text.replace(" ", ""))


@pytest.mark.parametrize(("dxl_id", "inst", "params", "wire"), EMANUAL_PACKETS)
def test_instruction_packets_match_the_emanual(
    dxl_id: int, inst: int, params: bytes, wire: str
) -> None:
    expected = _hex(wire)
    assert p.build_packet(dxl_id, inst, params) == expected
    assert p.crc16(expected[:-2]) == expected[-2] | expected[-1] << 8


@pytest.mark.parametrize(("dxl_id", "error", "data", "wire"), EMANUAL_STATUS)
def test_status_packets_match_the_emanual(dxl_id: int, error: int, data: bytes, wire: str) -> None:
    assert p.build_status(dxl_id, error, data) == _hex(wire)


@given(st.binary(max_size=300))
def test_crc_agrees_with_the_sdk(data: bytes) -> None:
    sdk = Protocol2PacketHandler()
    assert p.crc16(data) == sdk.updateCRC(0, list(data), len(data))


def test_crc_can_be_chained() -> None:
    data = bytes(range(256)) * 3
    assert p.crc16(data[100:], p.crc16(data[:100])) == p.crc16(data)


def test_stuffing_by_hand() -> None:
    assert p.stuff(b"\x01\xff\xff\xfd\x02") == b"\x01\xff\xff\xfd\xfd\x02"
    assert p.stuff(b"\xff\xff\xff\xfd") == b"\xff\xff\xff\xfd\xfd"
    assert p.stuff(b"\xff\xff\xfd\xff\xff\xfd") == b"\xff\xff\xfd\xfd\xff\xff\xfd\xfd"
    assert p.stuff(b"\xff\xfd\xff") == b"\xff\xfd\xff"
    assert p.unstuff(b"\xff\xff\xfd\xfd\xfd") == b"\xff\xff\xfd\xfd"


@given(st.lists(st.sampled_from([b"\xff", b"\xfd", b"\x00", b"\xff\xff\xfd"]), max_size=40))
def test_stuffing_round_trips_and_hides_the_header(pieces: list[bytes]) -> None:
    body = b"".join(pieces)
    stuffed = p.stuff(body)
    assert p.unstuff(stuffed) == body
    # Every FF FF FD in a stuffed body is followed by the stuffing 0xFD, so no header
    # (FF FF FD 00) can appear inside a packet.
    index = stuffed.find(b"\xff\xff\xfd")
    while index >= 0:
        assert stuffed[index + 3 : index + 4] == b"\xfd"
        index = stuffed.find(b"\xff\xff\xfd", index + 4)


class _CapturePort:
    """The two PortHandler methods txPacket uses; captures the bytes the SDK would send."""

    def __init__(self) -> None:
        self.is_using = False
        self.sent = b""

    def clearPort(self) -> None:
        pass

    def writePort(self, packet: list[int]) -> int:
        self.sent = bytes(packet)
        return len(packet)


def _sdk_write_packet(dxl_id: int, params: bytes) -> list[int]:
    tx = [0] * (len(params) + 12)
    tx[4] = dxl_id
    tx[5] = (len(params) + 5) & 0xFF
    tx[6] = (len(params) + 5) >> 8
    tx[7] = p.INST_WRITE
    tx[8:10] = [0x74, 0x00]
    tx[10 : 10 + len(params)] = list(params)
    return tx


@given(st.integers(0, 252), st.lists(st.sampled_from([0xFF, 0xFD, 0x00, 0x12]), max_size=30))
def test_stuffing_matches_the_sdks_add_stuffing(dxl_id: int, values: list[int]) -> None:
    params = bytes(values)
    sdk = Protocol2PacketHandler()
    stuffed = sdk.addStuffing(_sdk_write_packet(dxl_id, params))
    stuffed[0:4] = [0xFF, 0xFF, 0xFD, 0x00]
    crc = sdk.updateCRC(0, stuffed, len(stuffed) - 2)
    stuffed[-2:] = [crc & 0xFF, crc >> 8]
    assert bytes(stuffed) == p.build_packet(dxl_id, p.INST_WRITE, b"\x74\x00" + params)


def test_parser_accepts_what_the_sdk_really_sends() -> None:
    # dynamixel_sdk 4.1's txPacket discards addStuffing's result when the packet grows, so
    # it sends FF FF FD unstuffed (CRC over the unstuffed bytes). A device must take it.
    params = b"\xff\xff\xfd\x10"
    port = _CapturePort()
    Protocol2PacketHandler().txPacket(port, _sdk_write_packet(5, params))
    assert b"\xff\xff\xfd\x10" in port.sent  # not stuffed
    (packet,) = p.Parser().feed(port.sent)
    assert packet.params == b"\x74\x00" + params


def test_stuffed_packet_parses_back() -> None:
    params = b"\x74\x00\xff\xff\xfd\x00"
    wire = p.build_packet(3, p.INST_WRITE, params)
    assert wire.count(b"\xff\xff\xfd\xfd") == 1
    (packet,) = p.Parser().feed(wire)
    assert (packet.id, packet.instruction, packet.params) == (3, p.INST_WRITE, params)
    assert packet.wire_length == len(wire)


def test_little_endian_helpers_handle_sign_by_hand() -> None:
    assert p.le_bytes(-1, 4) == b"\xff\xff\xff\xff"
    assert p.le_bytes(2048, 4) == b"\x00\x08\x00\x00"
    assert p.le_value(b"\xff\xff\xff\xff", 0, 4, signed=True) == -1
    assert p.le_value(b"\xff\xff\xff\xff", 0, 4) == 0xFFFFFFFF
    assert p.le_value(b"\x00\x18\xfc\xff", 0, 4, signed=True) == -256000
    assert p.le_value(b"\x00\x80", 0, 2, signed=True) == -32768


def test_error_text() -> None:
    assert p.error_text(0) == "none"
    assert p.error_text(p.ERR_ALERT | p.ERR_ACCESS) == "alert|access"
    assert p.error_text(p.ERR_ALERT) == "alert"


def test_build_packet_refuses_header_ids() -> None:
    with pytest.raises(ValueError, match="253"):
        p.build_packet(0xFD, p.INST_PING)


# -- the streaming parser --------------------------------------------------------------


def test_parser_finds_packets_across_arbitrary_chunks() -> None:
    wire = b"".join(p.build_packet(i, p.INST_PING) for i in range(1, 6))
    parser = p.Parser()
    found = []
    for i in range(len(wire)):
        found += parser.feed(wire[i : i + 1])
    assert [q.id for q in found] == [1, 2, 3, 4, 5]
    assert parser.pending == 0


def test_parser_discards_bad_crc_and_keeps_going() -> None:
    good = p.build_packet(1, p.INST_PING)
    bad = bytearray(p.build_packet(2, p.INST_PING))
    bad[-1] ^= 0x01
    parser = p.Parser()
    found = parser.feed(bytes(bad) + good)
    assert [q.id for q in found] == [1]
    assert parser.crc_errors == 1


def test_parser_skips_garbage_and_stuffing_lookalikes() -> None:
    good = p.build_packet(7, p.INST_READ, b"\x84\x00\x04\x00")
    noise = b"\x00\xff\xff\xfd\xfd\x13\xff\xff\xfd\x07\x01\xff"
    parser = p.Parser()
    found = parser.feed(noise + good + noise)
    assert [(q.id, q.params) for q in found] == [(7, b"\x84\x00\x04\x00")]
    assert parser.pending <= 2  # only a trailing FF FF may wait for a header


def test_truncated_packet_does_not_wedge_the_parser() -> None:
    # A header claiming 32 bytes that never come, then a complete ping.
    truncated = p.build_packet(1, p.INST_WRITE, bytes(30))[:12]
    ping = p.build_packet(2, p.INST_PING)
    parser = p.Parser()
    assert parser.feed(truncated + ping) == []  # still plausibly the write's body
    found = parser.expire()  # the line went idle: the write was truncated
    assert [q.id for q in found] == [2]
    assert parser.pending == 0
    # and once enough bytes follow, a truncated packet is dropped without any idle time
    parser.feed(truncated)
    later = parser.feed(ping * 4)
    assert [q.id for q in later] == [2, 2, 2, 2]


def test_implausible_length_is_rejected_at_once() -> None:
    huge = b"\xff\xff\xfd\x00\x01\xff\xff"  # length 65535
    parser = p.Parser(max_length=256)
    found = parser.feed(huge + p.build_packet(1, p.INST_PING))
    assert [q.id for q in found] == [1]
    assert parser.malformed >= 1


def test_status_packets_expose_error_and_data() -> None:
    (status,) = p.Parser().feed(p.build_status(4, p.ERR_ALERT | p.ERR_DATA_RANGE, b"\x01\x02"))
    assert status.is_status
    assert status.error == p.ERR_ALERT | p.ERR_DATA_RANGE
    assert status.data == b"\x01\x02"


@settings(max_examples=300, deadline=None)
@given(st.lists(st.binary(max_size=64), max_size=20))
def test_random_streams_never_crash_or_hang(chunks: list[bytes]) -> None:
    parser = p.Parser(max_length=128)
    for chunk in chunks:
        for packet in parser.feed(chunk):
            assert 0 <= packet.id <= 0xFE and packet.id != 0xFD
        # One partial packet at most: header (7) + max_length.
        assert parser.pending <= 7 + 128
    parser.expire()
    assert parser.pending == 0


_packets = st.builds(
    p.build_packet,
    st.integers(0, 252),
    st.sampled_from([p.INST_PING, p.INST_READ, p.INST_WRITE, p.INST_SYNC_WRITE]),
    st.binary(max_size=24),
)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.binary(max_size=24), _packets), max_size=8), st.integers(1, 16))
def test_every_packet_survives_interleaved_garbage(
    items: list[tuple[bytes, bytes]], chunk: int
) -> None:
    stream = b"".join(garbage + packet for garbage, packet in items)
    parser = p.Parser()
    found = []
    for i in range(0, len(stream), chunk):
        found += parser.feed(stream[i : i + chunk])
    found += parser.expire()
    wanted = [p.Parser().feed(packet)[0].params for _, packet in items]
    got = iter([q.params for q in found])
    # every sent packet is recovered, in order (garbage may add packets, never eat one)
    assert all(any(g == w for g in got) for w in wanted)


# Fast Sync Read / Fast Bulk Read (e-manual "Fast Sync Read (0x8A)" / "Fast Bulk Read
# (0x9A)"): ID3, ID7, ID4 (XC330-T288).
FAST_SYNC_READ = "FF FF FD 00 FE 0A 00 8A 84 00 04 00 03 07 04 20 F2"
FAST_SYNC_STATUS = (
    "FF FF FD 00 FE 19 00 55 00 03 A6 00 00 00 84 08",  # ID 3's part carries the header
    "00 07 1F 08 00 00 16 CA",  # ID 7
    "00 04 FF 03 00 00 D1 9E",  # ID 4: its CRC is the packet's
)
FAST_BULK_STATUS = (
    "FF FF FD 00 FE 14 00 55 00 03 A6 00 00 00 67 A4",  # present position of ID 3
    "00 07 A5 01 24 74",  # present PWM of ID 7
    "00 04 1F D9 C1",  # present temperature of ID 4
)


def test_fast_sync_read_matches_the_emanual_byte_for_byte() -> None:
    params = _hex("84 00 04 00 03 07 04")
    assert p.build_packet(p.BROADCAST_ID, p.INST_FAST_SYNC_READ, params) == _hex(FAST_SYNC_READ)
    parts = [(3, 0, _hex("A6 00 00 00")), (7, 0, _hex("1F 08 00 00")), (4, 0, _hex("FF 03 00 00"))]
    assert p.build_fast_status(parts) == [_hex(text) for text in FAST_SYNC_STATUS]
    # the parts together are one valid status packet, and split back into the three
    (status,) = p.Parser().feed(b"".join(_hex(text) for text in FAST_SYNC_STATUS))
    assert status.id == p.BROADCAST_ID and status.is_status
    assert p.split_fast_status(status.params, [4, 4, 4]) == [(e, i, d) for i, e, d in parts]


def test_fast_bulk_read_status_matches_the_emanual() -> None:
    parts = [(3, 0, _hex("A6 00 00 00")), (7, 0, _hex("A5 01")), (4, 0, _hex("1F"))]
    assert p.build_fast_status(parts) == [_hex(text) for text in FAST_BULK_STATUS]


def test_fast_bulk_read_instruction_crc_agrees_with_the_sdk() -> None:
    # The e-manual prints this packet's CRC as 20 F2, the fast sync read example's (a copy
    # slip: its own bytes do not give it); the SDK's CRC is the independent check.
    params = _hex("03 84 00 04 00 07 7C 00 02 00 04 92 00 01 00")
    packet = p.build_packet(p.BROADCAST_ID, p.INST_FAST_BULK_READ, params)
    assert packet[:-2] == _hex("FF FF FD 00 FE 12 00 9A") + params
    crc = Protocol2PacketHandler().updateCRC(0, list(packet[:-2]), len(packet) - 2)
    assert packet[-2:] == bytes([crc & 0xFF, crc >> 8])


def test_a_silent_device_leaves_the_fast_packet_short() -> None:
    parts = [(3, 0, _hex("A6 00 00 00")), (7, None, bytes(4)), (4, 0, _hex("FF 03 00 00"))]
    pieces = p.build_fast_status(parts)
    assert pieces[1] is None
    assert pieces[0][5] == 0x19  # the length still counts all three parts
    assert p.Parser().feed(pieces[0] + pieces[2]) == []  # incomplete: no packet
    silent_first = p.build_fast_status([(3, None, bytes(4)), (7, 0, _hex("1F 08 00 00"))])
    assert silent_first[0] is None and silent_first[1][:4] == p.HEADER  # the next has it


def test_split_fast_status_refuses_a_wrong_layout() -> None:
    (status,) = p.Parser().feed(b"".join(_hex(text) for text in FAST_SYNC_STATUS))
    with pytest.raises(ValueError, match="ends inside part 3"):
        p.split_fast_status(status.params, [4, 4, 8])
    with pytest.raises(ValueError, match="after its last part"):
        p.split_fast_status(status.params, [4, 4])
