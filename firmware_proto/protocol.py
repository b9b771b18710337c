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
    ``le_bytes(value, size) -> bytes``          little-endian, two's complement for < 0
    ``le_value(data, offset, size, signed=False) -> int``
    ``error_text(error) -> str``                e.g. "alert|data_range"

Classes
    ``Packet``  one decoded packet: ``id``, ``instruction``, ``params`` (unstuffed bytes),
                ``wire_length`` (bytes on the wire); for status packets ``error`` and
                ``data`` (params after the error byte); ``is_status``.
    ``Parser``  streaming decoder. ``feed(data) -> list[Packet]`` returns every complete
                packet; it resynchronizes on the header, discards packets with a bad CRC,
                bad reserved byte, invalid ID or implausible length, and never holds more
                than one partial packet. ``expire() -> list[Packet]`` is called by the
                transport when the line has been idle: it drops the stale partial packet
                (a truncated one) and rescans what followed it. Counters: ``packets``,
                ``crc_errors``, ``malformed``, ``discarded_bytes``, ``expired``.
"""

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
INST_STATUS = 0x55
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


def le_bytes(value: int, size: int) -> bytes:
    """``value`` as ``size`` little-endian bytes; negative values in two's complement."""
    value = value & ((1 << (8 * size)) - 1)
    out = bytearray(size)
    for i in range(size):
        out[i] = (value >> (8 * i)) & 0xFF
    return bytes(out)


def le_value(data: "bytes | bytearray", offset: int, size: int, signed: bool = False) -> int:
    """The little-endian integer of ``size`` bytes at ``offset``; sign handled by hand."""
    value = 0
    for i in range(size - 1, -1, -1):
        value = (value << 8) | data[offset + i]
    if signed and value & (1 << (8 * size - 1)):
        value -= 1 << (8 * size)
    return value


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


def error_text(error: int) -> str:
    """A readable form of a status error byte: ``"none"``, ``"alert|access"``..."""
    parts: list[str] = []
    if error & ERR_ALERT:
        parts.append("alert")
    number = error & 0x7F
    if number or not parts:
        parts.append(ERROR_NAMES.get(number, "unknown_%d" % number))
    return "|".join(parts)


class Packet:
    """One decoded Protocol 2.0 packet (instruction or status)."""

    def __init__(self, dxl_id: int, instruction: int, params: bytes, wire_length: int = 0) -> None:
        self.id = dxl_id
        self.instruction = instruction
        self.params = params
        self.wire_length = wire_length

    @property
    def is_status(self) -> bool:
        """True for a status (reply) packet."""
        return self.instruction == INST_STATUS

    @property
    def error(self) -> int:
        """The error byte of a status packet (0 for an instruction packet)."""
        if self.instruction == INST_STATUS and self.params:
            return self.params[0]
        return 0

    @property
    def data(self) -> bytes:
        """Status data after the error byte; the parameters for an instruction packet."""
        if self.instruction == INST_STATUS:
            return self.params[1:]
        return self.params

    def __repr__(self) -> str:
        return "Packet(id=%d, instruction=0x%02X, params=%r)" % (
            self.id,
            self.instruction,
            self.params,
        )


class Parser:
    """Streaming Protocol 2.0 decoder that never wedges on garbage or truncated packets."""

    def __init__(self, max_length: int = MAX_PACKET_LENGTH) -> None:
        self.max_length = max_length
        self._buf = bytearray()
        self.packets = 0
        self.crc_errors = 0
        self.malformed = 0
        self.discarded_bytes = 0
        self.expired = 0

    @property
    def pending(self) -> int:
        """Bytes buffered towards a packet not yet complete."""
        return len(self._buf)

    def reset(self) -> None:
        """Forget any buffered bytes (counted as discarded)."""
        self.discarded_bytes += len(self._buf)
        self._buf = bytearray()

    def feed(self, data: bytes) -> "list[Packet]":
        """Add received bytes; return the list of packets they completed, in order."""
        if data:
            self._buf.extend(data)
        return self._scan()

    def expire(self) -> "list[Packet]":
        """The line went idle with a partial packet buffered: drop it and rescan the rest."""
        out: list[Packet] = []
        while self._buf:
            self.expired += 1
            self._drop(1)
            out.extend(self._scan())
        return out

    def _drop(self, count: int) -> None:
        self.discarded_bytes += count
        self._buf = self._buf[count:]

    def _scan(self) -> "list[Packet]":
        out: list[Packet] = []
        while True:
            buf = self._buf
            start = buf.find(_PATTERN)
            if start < 0:
                # Keep a trailing FF or FF FF: it may be the start of the next header.
                keep = 0
                if buf[-2:] == b"\xff\xff":
                    keep = 2
                elif buf[-1:] == b"\xff":
                    keep = 1
                if len(buf) > keep:
                    self._drop(len(buf) - keep)
                return out
            if start:
                self._drop(start)
                buf = self._buf
            size = len(buf)
            # Reject as early as each byte allows: reserved must be 0 (FF FF FD FD is
            # stuffing inside a body), the ID must not be 0xFD or 0xFF.
            if (size > 3 and buf[3] != 0) or (size > 4 and (buf[4] == 0xFD or buf[4] == 0xFF)):
                self.malformed += 1
                self._drop(1)
                continue
            if size < 7:
                return out
            dxl_id = buf[4]
            length = buf[5] | (buf[6] << 8)
            if length < 3 or length > self.max_length:
                self.malformed += 1
                self._drop(1)
                continue
            total = 7 + length
            if len(buf) < total:
                return out
            crc = buf[total - 2] | (buf[total - 1] << 8)
            if crc16(buf[: total - 2]) != crc:
                # Rescan from the next byte so a good packet inside the bad span is found.
                self.crc_errors += 1
                self._drop(1)
                continue
            body = unstuff(buf[7 : total - 2])
            instruction = body[0]
            if instruction == INST_STATUS and len(body) < 2:
                self.malformed += 1
                self._drop(1)
                continue
            out.append(Packet(dxl_id, instruction, bytes(body[1:]), total))
            self.packets += 1
            self._buf = buf[total:]
