"""The device side's protocol objects: what a device on a Protocol 2.0 or 1.0 wire does
its own way.

MicroPython-compatible. One wire runs one protocol, so the dispatcher (``dispatch.py``), the
simulator's bus, its setup and its model specs choose one object once, with
:func:`device_protocol`, and call it; no other module of the device side branches on the
protocol number. The controller's counterparts are ``controller/dxl/protocol*.py``.

What differs, after the ROBOTIS e-manual ("DYNAMIXEL Protocol 2.0", "Protocol 1.0", the
X-series and AX/MX control tables):

- the packet codec and its stream parser (``protocol2.py``, ``protocol1.py``), the highest
  unicast ID (252, 253) and the width of an address or length parameter (2 bytes, 1 byte);
- the instructions a device answers one at a time and those only a broadcast carries
  (1.0 has no REBOOT, CLEAR, SYNC_READ, BULK_WRITE nor fast reads; only the MX series,
  per :meth:`Device.supports`, has BULK_READ);
- the error byte: 2.0's error code plus the alert bit (0x80) while Hardware Error Status is
  set; 1.0's error bits, with the device's alarm bits on every status packet;
- PING's data (2.0: Model Number and Firmware Version; 1.0: none);
- FACTORY_RESET's option (2.0: 0xFF, 0x01, 0x02, and a broadcast "reset all" is not carried
  out; 1.0: no option, everything);
- the BULK_READ parameter layout (2.0: ID, address, length per device; 1.0: 0x00, then
  length, ID, address);
- the Baud Rate register: 1.0's rates are 2 Mbps / (value + 1), heard within 3 %; the X
  series' are a table and exact.
"""

from dynamixel import ax_mx, x_series
from dynamixel import protocol1 as _p1
from dynamixel import protocol2 as _p
from dynamixel.device import ALARM_BITS
from dynamixel.packet import StreamParser

# Protocol 2.0 error (the dispatcher's inner code) -> Protocol 1.0 error bit.
_ERRORS_1 = {
    _p.ERR_NONE: _p1.ERR_NONE,
    _p.ERR_RESULT_FAIL: _p1.ERR_RANGE,
    _p.ERR_INSTRUCTION: _p1.ERR_INSTRUCTION,
    _p.ERR_CRC: _p1.ERR_CHECKSUM,
    _p.ERR_DATA_RANGE: _p1.ERR_RANGE,
    _p.ERR_DATA_LENGTH: _p1.ERR_RANGE,
    _p.ERR_DATA_LIMIT: _p1.ERR_ANGLE_LIMIT,
    _p.ERR_ACCESS: _p1.ERR_RANGE,
}


class DeviceProtocol:
    """One protocol as a device speaks it; subclasses fill in every attribute and method.

    ``number`` (2 or 1), ``max_id`` (the highest unicast ID), ``address_size`` (bytes of an
    address or length parameter), ``names`` (instruction code -> name), ``single`` (the
    instructions addressed to one device or broadcast to each), ``multi`` (instruction code
    -> the name of the :class:`Dispatcher` method that runs it; broadcast only).
    """

    number = 0
    max_id = 0
    address_size = 0
    names: "dict[int, str]" = {}
    single: "tuple[int, ...]" = ()
    multi: "dict[int, str]" = {}

    def parser(self) -> StreamParser:
        """A fresh stream parser of this protocol's instruction packets."""
        raise NotImplementedError

    def is_status(self, instruction: int) -> bool:
        """Whether ``instruction`` is another device's status packet seen on the line."""
        return False

    def wire_error(self, error: int, hardware_error: int) -> int:
        """The error byte for inner (2.0) error ``error`` of a device whose Hardware Error
        Status is ``hardware_error``."""
        raise NotImplementedError

    def build_status(self, dxl_id: int, error: int, data: bytes) -> bytes:
        """A status packet's bytes."""
        raise NotImplementedError

    def ping_data(self, model_number: int, firmware_version: int) -> bytes:
        """The data of a PING's status packet."""
        return b""

    def reset_option(self, params: bytes, broadcast: bool) -> "int | None":
        """FACTORY_RESET's option (0xFF: everything); None: the packet is not carried out."""
        return 0xFF

    def bulk_entries(self, params: bytes) -> "list":
        """A BULK_READ's ``[(id, address, length), ...]``; empty when malformed."""
        raise NotImplementedError

    def baud_rates(self, model_number: int) -> "dict[int, int]":
        """Baud Rate register value -> bits per second (0: the model has no such rate)."""
        raise NotImplementedError

    def hears(self, rate: int, line_bps: int) -> bool:
        """Whether a UART set to ``rate`` hears a line at ``line_bps``."""
        return rate == line_bps

    def baud_value(self, bps: int, model_number: int, rates: "dict[int, int]") -> int:
        """The Baud Rate register value for ``bps``; ValueError if the model has none."""
        for value, rate in rates.items():
            if rate == bps:
                return int(value)
        raise ValueError("no Baud Rate value runs at %r bps" % (bps,))

    def baud_hint(self, rates: "dict[int, int]") -> str:
        """What to write instead of an unsupported rate, for an error message."""
        return "it supports " + ", ".join(str(r) for r in sorted(rates.values()))


class DeviceProtocol2(DeviceProtocol):
    """Protocol 2.0 (the X series, the firmware node)."""

    number = 2
    max_id = _p.MAX_ID
    address_size = 2
    names = _p.INSTRUCTION_NAMES
    single = (
        _p.INST_PING,
        _p.INST_READ,
        _p.INST_WRITE,
        _p.INST_REG_WRITE,
        _p.INST_ACTION,
        _p.INST_FACTORY_RESET,
        _p.INST_REBOOT,
        _p.INST_CLEAR,
    )
    multi = {
        _p.INST_SYNC_READ: "_sync_read",
        _p.INST_SYNC_WRITE: "_sync_write",
        _p.INST_BULK_READ: "_bulk_read",
        _p.INST_BULK_WRITE: "_bulk_write",
        _p.INST_FAST_SYNC_READ: "_fast_sync_read",
        _p.INST_FAST_BULK_READ: "_fast_bulk_read",
    }

    def parser(self) -> StreamParser:
        """A fresh Protocol 2.0 :class:`dynamixel.protocol2.Parser`."""
        return _p.Parser()

    def is_status(self, instruction: int) -> bool:
        """2.0 has a status instruction (0x55); a device ignores it."""
        return instruction == _p.INST_STATUS

    def wire_error(self, error: int, hardware_error: int) -> int:
        """The error code, with the alert bit while Hardware Error Status is non-zero."""
        return error | _p.ERR_ALERT if hardware_error else error

    def build_status(self, dxl_id: int, error: int, data: bytes) -> bytes:
        """A Protocol 2.0 status packet."""
        return _p.build_status(dxl_id, error, data)

    def ping_data(self, model_number: int, firmware_version: int) -> bytes:
        """Model Number (2 bytes, little-endian) and Firmware Version."""
        return _p.le_bytes(model_number, 2) + bytes([firmware_version])

    def reset_option(self, params: bytes, broadcast: bool) -> "int | None":
        """The first parameter (0xFF without one); a broadcast 0xFF is not carried out."""
        option = params[0] if params else 0xFF
        if broadcast and option == 0xFF:
            return None  # the e-manual (2.0): a broadcast "reset all" is ignored
        return option

    def bulk_entries(self, params: bytes) -> "list":
        """ID, address (2), length (2) per device."""
        if len(params) % 5:
            return []
        return [
            (params[i], _p.le_value(params, i + 1, 2), _p.le_value(params, i + 3, 2))
            for i in range(0, len(params), 5)
        ]

    def baud_rates(self, model_number: int) -> "dict[int, int]":
        """The X series' Baud Rate(8) table for the model."""
        return dict(x_series.baud_rates(model_number))


class DeviceProtocol1(DeviceProtocol):
    """Protocol 1.0 (AX-12A, AX-18A, MX-28)."""

    number = 1
    max_id = _p1.MAX_ID
    address_size = 1
    names = _p1.INSTRUCTION_NAMES
    single = (
        _p1.INST_PING,
        _p1.INST_READ,
        _p1.INST_WRITE,
        _p1.INST_REG_WRITE,
        _p1.INST_ACTION,
        _p1.INST_FACTORY_RESET,
    )
    multi = {
        _p1.INST_SYNC_WRITE: "_sync_write",
        _p1.INST_BULK_READ: "_bulk_read",
    }

    def parser(self) -> StreamParser:
        """A fresh Protocol 1.0 :class:`dynamixel.protocol1.Parser`."""
        return _p1.Parser()

    def wire_error(self, error: int, hardware_error: int) -> int:
        """1.0's error bit for the inner error, with the device's alarm bits."""
        return _ERRORS_1.get(error, _p1.ERR_RANGE) | (hardware_error & ALARM_BITS)

    def build_status(self, dxl_id: int, error: int, data: bytes) -> bytes:
        """A Protocol 1.0 status packet."""
        return _p1.build_status(dxl_id, error, data)

    def bulk_entries(self, params: bytes) -> "list":
        """0x00, then length, ID, address (1 byte each) per device."""
        if not params or params[0] != 0 or (len(params) - 1) % 3:
            return []
        return [(params[i + 1], params[i + 2], params[i]) for i in range(1, len(params), 3)]

    def baud_rates(self, model_number: int) -> "dict[int, int]":
        """Baud Rate(4): 2 Mbps / (value + 1), and the MX's three high rates."""
        return {v: ax_mx.baud_rate(v, model_number) for v in range(255)}

    def hears(self, rate: int, line_bps: int) -> bool:
        """Within 3 % (57600 bps reaches an MX at 57142)."""
        return abs(rate - line_bps) <= ax_mx.BAUD_TOLERANCE * rate

    def baud_value(self, bps: int, model_number: int, rates: "dict[int, int]") -> int:
        """The value whose rate is nearest ``bps``, within 3 %."""
        return int(ax_mx.baud_value(bps, model_number))

    def baud_hint(self, rates: "dict[int, int]") -> str:
        """1.0's rate rule, with the rates heads use."""
        return "it runs at 2000000/(n+1) bps, e.g. 1000000, 500000, 115200, 57600"


PROTOCOL_2 = DeviceProtocol2()
PROTOCOL_1 = DeviceProtocol1()
PROTOCOLS = {2: PROTOCOL_2, 1: PROTOCOL_1}


def device_protocol(number: int) -> DeviceProtocol:
    """The protocol object of Protocol ``number``.0; ValueError for any other number."""
    found = PROTOCOLS.get(number) if isinstance(number, int) else None
    if found is None:
        raise ValueError("protocol must be 1 or 2, got %r" % (number,))
    return found
