"""What differs between Dynamixel Protocol 1.0 and 2.0, as one object per protocol.

The driver (:mod:`controller.dxl.bus`, :mod:`controller.dxl.reads`,
:mod:`controller.dxl.scan`) asks the bus's :class:`Protocol` rather than testing the
protocol's number: where a status packet's fields are, the register names' addresses,
the block of present state and how to decode it, what the status packet's error field
says, how to ping and how to clear a hardware error, which registers hold the position
limits, and which reads the protocol has. :data:`PROTOCOLS` maps the ``[bus] protocol``
number to its object (:mod:`controller.dxl.protocol1`, :mod:`controller.dxl.protocol2`).
"""

from __future__ import annotations

import abc
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from controller import control_table as ct
from controller.bus import ServoError, ServoState
from controller.dxl import sdk

if TYPE_CHECKING:
    from controller.dxl.bus import DynamixelBus
    from controller.dxl.port import DxlPort


def decode(data: Sequence[int], offset: int, size: int, signed: bool = True) -> int:
    """The little-endian value of ``data[offset:offset + size]`` (two's complement if
    ``signed``)."""
    value = 0
    for i in range(size):
        value |= int(data[offset + i]) << (8 * i)
    return ct.to_signed(value, size) if signed else value


class Protocol(abc.ABC):
    """One Dynamixel protocol as the driver needs it (instances are stateless)."""

    number: int
    """1 or 2 (``BusConfig.protocol_number``)."""
    registers: Mapping[str, tuple[int, int]]
    """Register name → (address, size) in this protocol's servos."""
    pkt_id: int
    pkt_error: int
    pkt_data: int
    """Where a status packet's ID, error field and first parameter byte are."""
    overhead: int
    """Bytes of a status packet besides its parameters (its shortest length)."""
    tail: int
    """Checksum / CRC bytes at a status packet's end."""
    header: bytes
    """The bytes a status packet starts with; its ID follows them."""
    state_block: tuple[int, int]
    """(address, length) of the present state one read brings back."""
    has_sync_read: bool
    """Whether SYNC_READ exists (2.0); 1.0 reads the state by BULK_READ or READ."""
    has_fast_read: bool
    """Whether FAST_SYNC_READ / FAST_BULK_READ exist (2.0)."""
    has_broadcast_ping: bool
    """Whether a ping to 0xFE answers for every servo (2.0); 1.0 pings ID by ID."""
    eeprom_needs_torque_off: bool
    """Whether EEPROM registers (the limits) take writes only with torque off."""

    def packet_handler(self) -> Any:
        """The SDK's packet handler of this protocol."""
        return sdk.PacketHandler(float(self.number))

    def register(self, name: str) -> tuple[int, int]:
        """(address, size) of register ``name``; ValueError names the known ones."""
        try:
            return self.registers[name]
        except KeyError:
            raise ValueError(
                f"no register {name!r} in Protocol {self.number}.0 servos; known: "
                f"{', '.join(sorted(self.registers))}"
            ) from None

    def data(self, packet: Sequence[int]) -> list[int]:
        """A status packet's parameters: between its error field and its checksum."""
        return list(packet[self.pkt_data : -self.tail])

    def status_packets(self, data: bytes) -> list[tuple[int, int, int]]:
        """``(offset, length, id)`` of every whole, intact status packet in ``data``, in
        order; bytes that make no such packet are skipped one at a time, as a parser does."""
        out: list[tuple[int, int, int]] = []
        i = data.find(self.header)
        while i >= 0:
            size = self.status_size(data, i)
            if size:
                out.append((i, size, data[i + len(self.header)]))
                i = data.find(self.header, i + size)
            else:
                i = data.find(self.header, i + 1)
        return out

    @abc.abstractmethod
    def status_size(self, data: bytes, i: int) -> int:
        """The length of the intact status packet starting at ``data[i]``, or 0."""

    @abc.abstractmethod
    def status_error(
        self, error: int, servo: str, op: str, alert_ok: bool = False
    ) -> ServoError | None:
        """The :class:`ServoError` a status packet's error field stands for (None: none).

        A hardware error (2.0's alert bit, 1.0's alarm bits) is ``hardware_alert``; the
        packet itself is good, so ``alert_ok`` lets a caller that reads the error status
        take the data."""

    @abc.abstractmethod
    def decode_state(self, data: Sequence[int], info: ct.ModelInfo) -> ServoState:
        """A servo's state from the bytes of :attr:`state_block` (or a fast read's)."""

    @abc.abstractmethod
    def rx(self, ph: Any, port: DxlPort) -> tuple[list[int], int]:
        """One status packet from the port (the SDK's parser of this protocol)."""

    @abc.abstractmethod
    def ping(self, bus: DynamixelBus, name: str, retries: int | None) -> int:
        """Ping servo ``name``; its model number."""

    @abc.abstractmethod
    def read_alarms(self, bus: DynamixelBus, name: str, retries: int | None, alert_ok: bool) -> int:
        """Servo ``name``'s hardware error bits (the ``hardware_error_status`` register,
        or where this protocol keeps them)."""

    @abc.abstractmethod
    def clear_hardware_error(self, bus: DynamixelBus, name: str) -> str:
        """Clear servo ``name``'s hardware error; returns what was done."""

    @abc.abstractmethod
    def limit_registers(self, low: int, high: int) -> dict[str, int]:
        """The registers (in write order) and values that make position control within
        ``[low, high]``."""

    def limp_reason(self, bus: DynamixelBus, name: str, retries: int | None) -> str:
        """Why servo ``name`` holds nothing, beyond a hardware error ('' if nothing)."""
        del bus, name, retries
        return ""


def protocols() -> dict[int, Protocol]:
    """The protocol objects by number."""
    from controller.dxl.protocol1 import PROTOCOL_1
    from controller.dxl.protocol2 import PROTOCOL_2

    return {1: PROTOCOL_1, 2: PROTOCOL_2}


def protocol(number: int) -> Protocol:
    """The :class:`Protocol` of ``[bus] protocol`` ``number`` (ValueError naming 1 and 2)."""
    try:
        return protocols()[number]
    except KeyError:
        raise ValueError(f"protocol {number!r}: Protocol 1 and 2 are supported") from None
