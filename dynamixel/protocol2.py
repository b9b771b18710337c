"""Dynamixel Protocol 2.0 packet codec: CRC, byte stuffing, packet build and a streaming parser.

MicroPython-compatible (no typing at runtime, no dataclasses, no numpy); the annotations
below use builtin names only, which MicroPython parses and ignores. Byte-exact with the
ROBOTIS e-manual, "DYNAMIXEL Protocol 2.0" (emanual.robotis.com/docs/en/dxl/protocol2/)
and "CRC calculation" (emanual.robotis.com/docs/en/dxl/crc/).

Wire format (both directions)::

    FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM ... | CRC_L CRC_H

``LEN`` counts INST, the (stuffed) parameters and the two CRC bytes. A status packet has
INST = 0x55 and its first parameter is the error byte. Byte stuffing: wherever FF FF FD
appears in INST..PARAM, a 0xFD is inserted after it; LEN and CRC cover the stuffed bytes.

Fast Sync Read / Fast Bulk Read (e-manual "Fast Sync Read (0x8A)"): every addressed device
answers with its part of ONE status packet, ID 0xFE: the first part carries the header and
the length of the whole packet; each part is ``ERR ID DATA CRC_L CRC_H``, its CRC taken over
every byte of the packet before it; the last part's CRC is the packet's CRC. These parts are
not byte-stuffed.

Public API (stable; the firmware node and the simulator import it):

Constants
    ``HEADER``, ``BROADCAST_ID`` (0xFE), ``MAX_ID`` (0xFC), ``MAX_PACKET_LENGTH``;
    instructions ``INST_PING`` ``INST_READ`` ``INST_WRITE`` ``INST_REG_WRITE``
    ``INST_ACTION`` ``INST_FACTORY_RESET`` ``INST_REBOOT`` ``INST_CLEAR`` ``INST_STATUS``
    ``INST_SYNC_READ`` ``INST_SYNC_WRITE`` ``INST_FAST_SYNC_READ`` ``INST_BULK_READ``
    ``INST_BULK_WRITE`` ``INST_FAST_BULK_READ``; status errors ``ERR_NONE``
    ``ERR_RESULT_FAIL`` ``ERR_INSTRUCTION`` ``ERR_CRC`` ``ERR_DATA_RANGE``
    ``ERR_DATA_LENGTH`` ``ERR_DATA_LIMIT`` ``ERR_ACCESS`` and the alert bit ``ERR_ALERT``;
    ``INSTRUCTION_NAMES`` and ``ERROR_NAMES`` (code -> short snake_case name).

Functions
    ``crc16(data, crc=0) -> int``               CRC-16, polynomial 0x8005, MSB first, init 0
    ``stuff(body) -> bytes``                    insert 0xFD after each FF FF FD
    ``unstuff(body) -> bytes``                  the inverse
    ``build_packet(dxl_id, instruction, params=b"") -> bytes``   a complete wire packet
    ``build_status(dxl_id, error, data=b"") -> bytes``           a status (0x55) packet
    ``build_fast_status(parts) -> list[bytes]`` the parts of one fast-read status packet,
                                                ``parts`` = ``[(dxl_id, error, data), ...]``
                                                (error None: a device that stays silent)
    ``split_fast_status(params, lengths) -> list[(error, dxl_id, data)]``  the inverse
    ``le_bytes(value, size)``, ``le_value(data, offset, size, signed=False)`` (from
    :mod:`dynamixel.packet`)
    ``error_text(error) -> str``                e.g. "alert|data_range"

Classes
    ``Packet``  one decoded packet (:class:`dynamixel.packet.Packet`).
    ``Parser``  streaming decoder (:class:`dynamixel.packet.StreamParser`): it
                resynchronizes on the header, discards packets with a bad CRC, bad
                reserved byte, invalid ID or implausible length, and never holds more
                than one partial packet; ``feed``, ``expire``, the counters ``packets``,
                ``crc_errors``, ``malformed``, ``discarded_bytes``, ``expired``.
"""

from dynamixel.packet import (  # noqa: F401 (le_bytes, le_value re-exported)
    BAD_CHECK,
    INST_STATUS,
    MALFORMED,
    NEED_MORE,
    Packet,
    StreamParser,
    le_bytes,
    le_value,
)

PROTOCOL = 2
HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
MAX_ID = 0xFC
# The SDK's receive buffer is 1 KiB; a length above this is garbage, not a packet.
MAX_PACKET_LENGTH = 1024

INST_PING = 0x01
INST_READ = 0x02
INST_WRITE = 0x03
INST_REG_WRITE = 0x04
INST_ACTION = 0x05
INST_FACTORY_RESET = 0x06
INST_REBOOT = 0x08
INST_CLEAR = 0x10
INST_SYNC_READ = 0x82
INST_SYNC_WRITE = 0x83
INST_FAST_SYNC_READ = 0x8A
INST_BULK_READ = 0x92
INST_BULK_WRITE = 0x93
INST_FAST_BULK_READ = 0x9A

ERR_NONE = 0x00
ERR_RESULT_FAIL = 0x01
ERR_INSTRUCTION = 0x02
ERR_CRC = 0x03
ERR_DATA_RANGE = 0x04
ERR_DATA_LENGTH = 0x05
ERR_DATA_LIMIT = 0x06
ERR_ACCESS = 0x07
ERR_ALERT = 0x80

INSTRUCTION_NAMES = {
    INST_PING: "ping",
    INST_READ: "read",
    INST_WRITE: "write",
    INST_REG_WRITE: "reg_write",
    INST_ACTION: "action",
    INST_FACTORY_RESET: "factory_reset",
    INST_REBOOT: "reboot",
    INST_CLEAR: "clear",
    INST_STATUS: "status",
    INST_SYNC_READ: "sync_read",
    INST_SYNC_WRITE: "sync_write",
    INST_FAST_SYNC_READ: "fast_sync_read",
    INST_BULK_READ: "bulk_read",
    INST_BULK_WRITE: "bulk_write",
    INST_FAST_BULK_READ: "fast_bulk_read",
}

ERROR_NAMES = {
    ERR_NONE: "none",
    ERR_RESULT_FAIL: "result_fail",
    ERR_INSTRUCTION: "instruction",
    ERR_CRC: "crc",
    ERR_DATA_RANGE: "data_range",
    ERR_DATA_LENGTH: "data_length",
    ERR_DATA_LIMIT: "data_limit",
    ERR_ACCESS: "access",
}

_PATTERN = b"\xff\xff\xfd"
_STUFFED = b"\xff\xff\xfd\xfd"


def _make_crc_table() -> list[int]:
    # MSB-first table for x^16 + x^15 + x^2 + 1; entry 1 is 0x8005 as in the e-manual's table.
    table: list[int] = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            if crc & 0x8000:
                crc = ((crc << 1) ^ 0x8005) & 0xFFFF
            else:
                crc = (crc << 1) & 0xFFFF
        table.append(crc)
    return table


_CRC_TABLE = _make_crc_table()


def crc16(data: "bytes | bytearray", crc: int = 0) -> int:
    """CRC-16 of ``data`` as Protocol 2.0 computes it (header through last parameter)."""
    table = _CRC_TABLE
    for byte in data:
        crc = ((crc << 8) ^ table[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: "bytes | bytearray") -> bytes:
    """Byte-stuff INST..PARAM: append 0xFD after every FF FF FD (occurrences cannot overlap)."""
    return bytes(body).replace(_PATTERN, _STUFFED)


def unstuff(body: "bytes | bytearray") -> bytes:
    """Undo :func:`stuff`: every FF FF FD FD becomes FF FF FD."""
    return bytes(body).replace(_STUFFED, _PATTERN)


def build_packet(dxl_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A complete wire packet: header, ID, stuffed length, INST + params, CRC."""
    if dxl_id < 0 or dxl_id > 0xFF or dxl_id == 0xFD or dxl_id == 0xFF:
        raise ValueError("packet id must be 0..252 or 254, got %r" % (dxl_id,))
    body = stuff(bytes([instruction]) + bytes(params))
    length = len(body) + 2
    if length > 0xFFFF:
        raise ValueError("packet too long: %d bytes of parameters" % len(params))
    head = HEADER + bytes([dxl_id, length & 0xFF, length >> 8])
    crc = crc16(body, crc16(head))
    return head + body + bytes([crc & 0xFF, crc >> 8])


def build_status(dxl_id: int, error: int, data: bytes = b"") -> bytes:
    """A status packet (INST 0x55) from device ``dxl_id`` with its error byte and data."""
    return build_packet(dxl_id, INST_STATUS, bytes([error & 0xFF]) + bytes(data))


def build_fast_status(parts: "list | tuple") -> "list":
    """The parts of one Fast Sync/Bulk Read status packet, one a device, in bus order.

    ``parts`` is ``[(dxl_id, error, data), ...]`` for every device the instruction lists;
    the packet's length counts all of them. Concatenated, the returned parts are one valid
    status packet with ID 0xFE (e-manual "Fast Sync Read (0x8A)"); the first holds the
    header. A part whose ``error`` is None stands for a device that does not answer: it
    still counts in the length (the first device announces every listed part), and its
    place in the result is None, so the packet the client gets falls short.
    """
    length = 1
    for _dxl_id, _error, data in parts:
        length += 4 + len(data)
    # LEN counts INST, every part and the final CRC: 1 + sum(ERR ID DATA CRC).
    if length > 0xFFFF:
        raise ValueError("fast status packet too long: %d bytes" % length)
    out: list = []
    head = HEADER + bytes([BROADCAST_ID, length & 0xFF, length >> 8, INST_STATUS])
    crc = crc16(head)
    header_sent = False
    for dxl_id, error, data in parts:
        body = bytes([(error or 0) & 0xFF, dxl_id]) + bytes(data)
        crc = crc16(body, crc)
        part = body + bytes([crc & 0xFF, crc >> 8])
        # The running CRC goes on over this part's own CRC bytes, as the next device hears it.
        crc = crc16(part[-2:], crc)
        if error is None:
            out.append(None)
        elif header_sent:
            out.append(part)
        else:
            out.append(head + part)
            header_sent = True
    return out


def split_fast_status(params: "bytes | bytearray", lengths: "list | tuple") -> "list[tuple]":
    """``[(error, dxl_id, data), ...]`` from a fast status packet's parameters.

    ``params`` are the bytes after INST up to (not including) the packet CRC, as
    :class:`Parser` gives them; ``lengths`` the data length of each part, in order.
    ValueError if the parameters do not hold exactly those parts.
    """
    out: list[tuple] = []
    offset = 0
    for index, size in enumerate(lengths):
        last = index == len(lengths) - 1
        need = 2 + size + (0 if last else 2)
        if offset + need > len(params):
            raise ValueError("fast status ends inside part %d" % (index + 1))
        data = bytes(params[offset + 2 : offset + 2 + size])
        out.append((params[offset], params[offset + 1], data))
        offset += need
    if offset != len(params):
        raise ValueError("fast status has %d bytes after its last part" % (len(params) - offset))
    return out


def error_text(error: int) -> str:
    """A readable form of a status error byte: ``"none"``, ``"alert|access"``..."""
    parts: list[str] = []
    if error & ERR_ALERT:
        parts.append("alert")
    number = error & 0x7F
    if number or not parts:
        parts.append(ERROR_NAMES.get(number, "unknown_%d" % number))
    return "|".join(parts)


class Parser(StreamParser):
    """Streaming Protocol 2.0 decoder (:class:`dynamixel.packet.StreamParser`)."""

    pattern = _PATTERN

    def __init__(self, max_length: int = MAX_PACKET_LENGTH) -> None:
        StreamParser.__init__(self)
        self.max_length = max_length

    def _frame(self, buf: bytearray) -> "tuple":
        size = len(buf)
        # Reject as early as each byte allows: reserved must be 0 (FF FF FD FD is
        # stuffing inside a body), the ID must not be 0xFD or 0xFF.
        if (size > 3 and buf[3] != 0) or (size > 4 and (buf[4] == 0xFD or buf[4] == 0xFF)):
            return MALFORMED, 0
        if size < 7:
            return NEED_MORE, 0
        length = buf[5] | (buf[6] << 8)
        if length < 3 or length > self.max_length:
            return MALFORMED, 0
        total = 7 + length
        if size < total:
            return NEED_MORE, 0
        crc = buf[total - 2] | (buf[total - 1] << 8)
        if crc16(buf[: total - 2]) != crc:
            return BAD_CHECK, 0
        body = unstuff(buf[7 : total - 2])
        instruction = body[0]
        if instruction == INST_STATUS and len(body) < 2:
            return MALFORMED, 0
        return Packet(buf[4], instruction, bytes(body[1:]), total), total
