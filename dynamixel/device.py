"""The device side of one bus member: :class:`Device` (the hooks a simulated servo or a
firmware channel overrides), :class:`Reply` (what it puts on the wire) and the Status
Return Level rule (:func:`reply_expected`).

MicroPython-compatible. See :mod:`dynamixel.dispatch`, which executes instructions against
devices, for the hooks' contract.
"""

from dynamixel import protocol1 as _p1
from dynamixel import protocol2 as _p
from dynamixel.control_table import ControlTable, Field

# Status Return Level values (e-manual, Status Return Level(68) / (16)).
SRL_PING_ONLY = 0
SRL_READ = 1
SRL_ALL = 2

# Hardware Error Status bits that Protocol 1.0 reports in every status packet (the same
# bit positions as 1.0's Input Voltage, Overheating and Overload error bits).
ALARM_BITS = _p1.ERR_INPUT_VOLTAGE | _p1.ERR_OVERHEATING | _p1.ERR_OVERLOAD

_READS = (
    _p.INST_READ,
    _p.INST_SYNC_READ,
    _p.INST_BULK_READ,
    _p.INST_FAST_SYNC_READ,
    _p.INST_FAST_BULK_READ,
)


def reply_expected(packet: _p.Packet, status_return_level: int) -> bool:
    """Whether a device that heard ``packet`` owes a reply (it is addressed or listed)."""
    instruction = packet.instruction
    if instruction == _p.INST_PING:
        return True
    if instruction in _READS:
        return status_return_level >= SRL_READ and (
            packet.id != _p.BROADCAST_ID or instruction != _p.INST_READ
        )
    if packet.id == _p.BROADCAST_ID:
        return False
    return status_return_level >= SRL_ALL


class Device:
    """One addressable device: a control table plus the hooks a subclass overrides."""

    protocol = 2

    def __init__(self, table: ControlTable) -> None:
        self.table = table
        self.registered: "tuple[int, bytes] | None" = None

    @property
    def id(self) -> int:
        """The device's current ID (Control Table ID)."""
        return self.table.get("id")

    @property
    def model_number(self) -> int:
        """Model Number(0)."""
        return self.table.get("model_number")

    @property
    def firmware_version(self) -> int:
        """Firmware Version, or 0 for a table without it."""
        if self.table.has("firmware_version"):
            return self.table.get("firmware_version")
        return 0

    @property
    def status_return_level(self) -> int:
        """Status Return Level; 2 (reply to everything) if the table lacks it."""
        if self.table.has("status_return_level"):
            return self.table.get("status_return_level")
        return SRL_ALL

    @property
    def return_delay_us(self) -> int:
        """Return Delay Time in microseconds (the register counts 2 us units)."""
        if self.table.has("return_delay_time"):
            return 2 * self.table.get("return_delay_time")
        return 0

    @property
    def hardware_error(self) -> int:
        """Hardware Error Status(70) bits, 0 if none or absent."""
        if self.table.has("hardware_error_status"):
            return self.table.get("hardware_error_status")
        return 0

    # -- hooks --------------------------------------------------------------------------

    def supports(self, instruction: int) -> bool:
        """Whether the device implements ``instruction`` (default: all of its protocol)."""
        return True

    def refresh(self) -> None:
        """Update present values before they are read (dynamics, sensors)."""

    def receive(self, packet: _p.Packet) -> bool:
        """Whether the device processes ``packet`` (it is addressed to it)."""
        return True

    def validate_write(self, writes: "list") -> int:
        """Device rules beyond the table's; default: no torque after a shutdown."""
        if self.hardware_error:
            for f, value in writes:
                if f.name == "torque_enable" and value:
                    return _p.ERR_RESULT_FAIL
        return _p.ERR_NONE

    def on_write(self, fields: "list[Field]") -> None:
        """Called after a write committed."""

    def on_reboot(self) -> None:
        """Called after REBOOT reset the RAM area."""

    def on_factory_reset(self) -> None:
        """Called after FACTORY_RESET reset the table."""

    def clear_multi_turn(self) -> int:
        """The CLEAR instruction; the default device does not support it."""
        return _p.ERR_INSTRUCTION


class Reply:
    """What one device puts on the bus in answer to one instruction."""

    def __init__(
        self,
        device: Device,
        dxl_id: int,
        error: int,
        data: bytes,
        packet: bytes,
        delay_us: "int | None" = None,
    ) -> None:
        self.device = device
        self.id = dxl_id
        self.error = error
        self.data = data
        self.packet = packet
        self.delay_us = device.return_delay_us if delay_us is None else delay_us

    def __repr__(self) -> str:
        return "Reply(id=%d, error=0x%02X, data=%r)" % (self.id, self.error, self.data)
