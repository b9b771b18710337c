"""Dynamixel Protocol 1.0 packet codec: checksum, packet build and a streaming parser.

MicroPython-compatible. Byte-exact with the ROBOTIS e-manual, "Protocol 1.0"
(emanual.robotis.com/docs/en/dxl/protocol1/), which AX-12A, AX-18A and MX-28 (firmware
before v39, or recovered to 1.0) speak.

Wire format (both directions)::

    FF FF | ID | LEN | INST or ERROR | PARAM ... | CHECKSUM

``LEN`` counts INST (or ERROR), the parameters and the checksum: parameters + 2.
``CHECKSUM = ~(ID + LEN + INST + PARAM...) & 0xFF``. There is no byte stuffing and no
instruction byte in a status packet: its place holds the error bits, so a bare packet
does not say which kind it is; a device parses what it hears as instructions, a client
as status (``Parser(status=True)``).

Status error bits (one byte, several may be set): ``ERR_INPUT_VOLTAGE`` (0x01),
``ERR_ANGLE_LIMIT`` (0x02, a Goal Position outside CW..CCW Angle Limit),
``ERR_OVERHEATING`` (0x04), ``ERR_RANGE`` (0x08, an instruction out of the range for use),
``ERR_CHECKSUM`` (0x10), ``ERR_OVERLOAD`` (0x20), ``ERR_INSTRUCTION`` (0x40, an undefined
instruction, or ACTION with no REG_WRITE); ``ERROR_BITS`` names them.

Instructions: PING 0x01, READ 0x02 (address, length: one byte each), WRITE 0x03, REG_WRITE
0x04, ACTION 0x05, FACTORY_RESET 0x06 (no option: everything, ID included), SYNC_WRITE 0x83
(address, length, then ID + data per device) and BULK_READ 0x92 (0x00, then length, ID,
address per device; the MX series only). There is no sync read.

Functions: ``checksum(data)``, ``build_packet(dxl_id, instruction, params=b"")``,
``build_status(dxl_id, error, data=b"")``, ``error_text(error)``.
Classes: ``Packet`` (:mod:`dynamixel.packet`; a status parsed with ``status=True`` has
``instruction == INST_STATUS``, ``error`` and ``data``), ``Parser(status=False)``.
"""

from dynamixel.packet import BAD_CHECK, INST_STATUS, MALFORMED, NEED_MORE, Packet, StreamParser

PROTOCOL = 1
HEADER = b"\xff\xff"
BROADCAST_ID = 0xFE
MAX_ID = 0xFD

INST_PING = 0x01
INST_READ = 0x02
INST_WRITE = 0x03
INST_REG_WRITE = 0x04
INST_ACTION = 0x05
INST_FACTORY_RESET = 0x06
INST_SYNC_WRITE = 0x83
INST_BULK_READ = 0x92

INSTRUCTION_NAMES = {
    INST_PING: "ping",
    INST_READ: "read",
    INST_WRITE: "write",
    INST_REG_WRITE: "reg_write",
    INST_ACTION: "action",
    INST_FACTORY_RESET: "factory_reset",
    INST_SYNC_WRITE: "sync_write",
    INST_BULK_READ: "bulk_read",
}

ERR_NONE = 0x00
ERR_INPUT_VOLTAGE = 0x01
ERR_ANGLE_LIMIT = 0x02
ERR_OVERHEATING = 0x04
ERR_RANGE = 0x08
ERR_CHECKSUM = 0x10
ERR_OVERLOAD = 0x20
ERR_INSTRUCTION = 0x40

ERROR_BITS = (
    (ERR_INPUT_VOLTAGE, "input_voltage"),
    (ERR_ANGLE_LIMIT, "angle_limit"),
    (ERR_OVERHEATING, "overheating"),
    (ERR_RANGE, "range"),
    (ERR_CHECKSUM, "checksum"),
    (ERR_OVERLOAD, "overload"),
    (ERR_INSTRUCTION, "instruction"),
)


def checksum(data: "bytes | bytearray") -> int:
    """``~sum(data) & 0xFF`` over ID, LEN, INST/ERROR and the parameters."""
    total = 0
    for byte in data:
        total += byte
    return ~total & 0xFF


def build_packet(dxl_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A complete wire packet: header, ID, length, instruction (or error), params, checksum."""
    if dxl_id < 0 or dxl_id > BROADCAST_ID:
        raise ValueError("packet id must be 0..253 or 254, got %r" % (dxl_id,))
    length = len(params) + 2
    if length > 0xFF:
        raise ValueError("packet too long: %d bytes of parameters" % len(params))
    body = bytes([dxl_id, length, instruction & 0xFF]) + bytes(params)
    return HEADER + body + bytes([checksum(body)])


def build_status(dxl_id: int, error: int, data: bytes = b"") -> bytes:
    """A status packet from device ``dxl_id``: the error bits in the instruction's place."""
    return build_packet(dxl_id, error & 0x7F, data)


def error_text(error: int) -> str:
    """A readable form of a status error byte: ``"none"``, ``"overload|overheating"``..."""
    names = [name for bit, name in ERROR_BITS if error & bit]
    return "|".join(names) if names else "none"


class Parser(StreamParser):
    """Streaming Protocol 1.0 decoder (:class:`dynamixel.packet.StreamParser`).

    ``status=False`` (a device's view): every packet is an instruction. ``status=True``
    (a client's view): every packet is a status, decoded with ``instruction`` set to
    :data:`INST_STATUS` and the error byte as the first parameter, as in Protocol 2.0.
    """

    pattern = HEADER

    def __init__(self, status: bool = False) -> None:
        StreamParser.__init__(self)
        self.status = status

    def _frame(self, buf: bytearray) -> "tuple":
        size = len(buf)
        if size < 3:
            return NEED_MORE, 0
        if buf[2] == 0xFF:
            return MALFORMED, 0  # FF FF FF: the packet may start one byte later
        if size < 4:
            return NEED_MORE, 0
        length = buf[3]
        if length < 2:
            return MALFORMED, 0
        total = 4 + length
        if size < total:
            return NEED_MORE, 0
        if checksum(buf[2 : total - 1]) != buf[total - 1]:
            return BAD_CHECK, 0
        if self.status:
            packet = Packet(buf[2], INST_STATUS, bytes(buf[4 : total - 1]), total)
        else:
            packet = Packet(buf[2], buf[4], bytes(buf[5 : total - 1]), total)
        return packet, total
