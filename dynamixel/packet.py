"""What both Dynamixel protocols share: the decoded packet and little-endian integers.

MicroPython-compatible (no typing at runtime, no dataclasses); the annotations use builtin
names in strings, which MicroPython parses and ignores.

``Packet(dxl_id, instruction, params, wire_length=0)``
    one decoded packet: ``id``, ``instruction``, ``params`` (the parameter bytes, unstuffed),
    ``wire_length`` (bytes on the wire); for a status packet (``instruction`` is
    :data:`INST_STATUS`, the Protocol 2.0 value, whatever the protocol) ``error`` is the
    error byte and ``data`` the parameters after it.
``le_bytes(value, size) -> bytes``          little-endian, two's complement for < 0
``le_value(data, offset, size, signed=False) -> int``
"""

INST_STATUS = 0x55
"""Instruction byte of a Protocol 2.0 status packet; a parsed 1.0 status packet gets it too."""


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


class Packet:
    """One decoded packet (instruction or status), of either protocol."""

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


# What a framing step says about the bytes at the start of the buffer (see StreamParser).
NEED_MORE = "need_more"
MALFORMED = "malformed"
BAD_CHECK = "bad_check"


class StreamParser:
    """Streaming decoder that never wedges on garbage or truncated packets.

    A protocol's parser sets ``pattern`` (the header bytes it resynchronizes on) and
    implements ``_frame(buf)`` for a buffer that starts with that pattern: it returns
    ``(packet, total_bytes)``, or ``(NEED_MORE, 0)``, ``(MALFORMED, 0)`` or
    ``(BAD_CHECK, 0)``. A malformed or badly checked start is dropped one byte at a time,
    so a good packet inside the bad span is still found.

    ``feed(data) -> list[Packet]`` returns every packet the bytes completed;
    ``expire() -> list[Packet]`` is called by the transport when the line has been idle:
    it drops the stale partial packet (a truncated one) and rescans what followed it.
    Counters: ``packets``, ``crc_errors`` (bad CRC or checksum), ``malformed``,
    ``discarded_bytes``, ``expired``; ``pending`` bytes are buffered.
    """

    pattern = b""

    def __init__(self) -> None:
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

    def _frame(self, buf: bytearray) -> "tuple":
        raise NotImplementedError

    def _scan(self) -> "list[Packet]":
        out: list[Packet] = []
        pattern = self.pattern
        while True:
            buf = self._buf
            start = buf.find(pattern)
            if start < 0:
                # Keep a trailing part of the header: the next bytes may complete it.
                keep = len(pattern) - 1
                while keep and buf[-keep:] != pattern[:keep]:
                    keep -= 1
                if len(buf) > keep:
                    self._drop(len(buf) - keep)
                return out
            if start:
                self._drop(start)
                buf = self._buf
            packet, total = self._frame(buf)
            if packet is NEED_MORE:
                return out
            if packet is MALFORMED or packet is BAD_CHECK:
                if packet is MALFORMED:
                    self.malformed += 1
                else:
                    self.crc_errors += 1
                self._drop(1)
                continue
            out.append(packet)
            self.packets += 1
            self._buf = buf[total:]
