"""Instruction dispatcher for the devices on one bus, in Protocol 2.0 or Protocol 1.0.

MicroPython-compatible. The dispatcher turns one decoded instruction :class:`Packet` into
the status replies the devices on the bus would send, in bus order, following the ROBOTIS
e-manual ("DYNAMIXEL Protocol 2.0", "Protocol 1.0", "Status Return Level", "Return Delay
Time", "Shutdown"). One wire runs one protocol: every device on a dispatcher speaks its
``protocol``.

Protocol 2.0 (``Dispatcher(devices)``):

- PING (always answered, whatever the Status Return Level; broadcast: every device, in
  ascending ID order), READ, WRITE, REG_WRITE + ACTION, FACTORY_RESET (options 0xFF,
  0x01, 0x02; a broadcast with 0xFF is ignored), REBOOT, CLEAR (multi-turn), SYNC_READ,
  SYNC_WRITE, BULK_READ, BULK_WRITE (replies in the order the IDs are listed), and
  FAST_SYNC_READ / FAST_BULK_READ: one status packet (ID 0xFE) built of each listed
  device's part, in list order (:func:`dynamixel.protocol2.build_fast_status`). The first
  part announces the length of all of them, so a listed device that does not answer
  leaves the client a packet shorter than its length (the whole read fails, as on a real
  bus); the parts after the first have no return delay;
- the alert bit (0x80) is set in the error byte while Hardware Error Status is non-zero;
  Torque Enable cannot be set again after a shutdown until REBOOT (``ERR_RESULT_FAIL``).

Protocol 1.0 (``Dispatcher(devices, protocol=1)``): PING (no data), READ, WRITE,
REG_WRITE + ACTION, FACTORY_RESET (everything), SYNC_WRITE and, on devices that support
it (the MX series), BULK_READ; one-byte addresses and lengths. The error byte carries the
device's alarm bits (overload, overheating, input voltage: Hardware Error Status's bit
layout) and the instruction's error as 1.0 bits: a data range, length or access error is
the Range Error (0x08), a data limit error the Angle Limit Error (0x02).

Both: an unknown instruction, or one the device does not support, addressed to one device
gets the instruction error; ACTION with nothing registered too; a broadcast READ/WRITE
never gets a reply; Status Return Level 0: only PING is answered; 1: PING and reads;
2: everything.

Hooks: subclass :class:`Device` to attach behaviour. The simulator attaches motor
dynamics, the firmware attaches PWM output:

``protocol``                        class attribute, 2 or 1
``supports(instruction) -> bool``   False: a broadcast leaves the device silent, a unicast
                                    gets the instruction error (default: everything)
``refresh()``                       before a read or ping: bring present values up to date
``receive(packet) -> bool``         called for every packet addressed to the device
                                    (broadcast included); False = the device ignores it
``validate_write(writes) -> error`` extra checks before a write commits; ``writes`` is
                                    ``[(Field, value), ...]`` (:meth:`ControlTable.plan`)
``on_write(fields)``                after a write committed (fields = the Field objects)
``on_reboot()`` / ``on_factory_reset()``   after the table was reset
``clear_multi_turn() -> error``     the CLEAR instruction (default: ``ERR_INSTRUCTION``)

Public API (stable):

``Device(table)``   ``table`` is a :class:`ControlTable` with at least ``model_number`` and
                    ``id``; properties ``id``, ``model_number``, ``firmware_version``,
                    ``status_return_level``, ``return_delay_us``, ``hardware_error``;
                    ``registered`` holds a pending REG_WRITE ``(address, data)`` or None.
``Reply``           ``device``, ``id``, ``error``, ``data``, ``packet`` (the bytes it puts on
                    the wire: a status packet, or its part of a fast-read packet),
                    ``delay_us`` (the wait before them).
``Dispatcher(devices=(), protocol=2)``
    ``add(device)``, ``remove(device)``, ``find(dxl_id)``, ``devices`` (list),
    ``handle(packet) -> list[Reply]``  replies in the order they go on the bus,
    ``write(device, address, data) -> error``  the checked write every write path uses,
    ``counts`` (instruction name -> packets handled), ``errors`` (error kind -> errors
    produced, answered or not; the kinds are Protocol 2.0's error names).
``reply_expected(packet, status_return_level) -> bool``  whether a device that heard
                    ``packet`` (addressed to it or listed in it) owes a status packet.
"""

from dynamixel import protocol2 as _p
from dynamixel.device import (  # noqa: F401 (Device, Reply, reply_expected re-exported)
    SRL_ALL,
    SRL_PING_ONLY,
    SRL_READ,
    Device,
    Reply,
    reply_expected,
)
from dynamixel.protocols import device_protocol

_CLEAR_MULTI_TURN = b"\x01\x44\x58\x4c\x22"


class Dispatcher:
    """Executes instruction packets against the devices of one bus."""

    def __init__(self, devices: "list | tuple" = (), protocol: int = 2) -> None:
        # What the protocol decides (codec, error byte, instruction set, layouts) is its
        # protocol object's: chosen once here, never branched on below.
        self.wire = device_protocol(protocol)
        self.protocol = protocol
        self.devices: list[Device] = []
        self.counts: dict[str, int] = {}
        self.errors: dict[str, int] = {}
        self._by_id: dict[int, Device] = {}
        self._names = self.wire.names
        self._single = self.wire.single
        self._multi = {code: getattr(self, name) for code, name in self.wire.multi.items()}
        self._addr = self.wire.address_size
        for device in devices:
            self.add(device)

    def add(self, device: Device) -> None:
        """Put a device on the bus; its ID must be free and it must speak the protocol."""
        if device.protocol != self.protocol:
            raise ValueError(
                "device %d speaks Protocol %d.0, this bus runs %d.0: one wire runs one protocol"
                % (device.id, device.protocol, self.protocol)
            )
        if self.find(device.id) is not None:
            raise ValueError("ID %d is already on the bus" % device.id)
        self.devices.append(device)
        self._by_id = {}

    def remove(self, device: Device) -> None:
        """Take a device off the bus."""
        self.devices.remove(device)
        self._by_id = {}

    def find(self, dxl_id: int) -> "Device | None":
        """The device answering to ``dxl_id``, or None."""
        # A cached map, checked against the device's current ID (IDs change by writes and
        # factory resets); any miss rebuilds it, so it is never wrong, only sometimes slow.
        device = self._by_id.get(dxl_id)
        if device is not None and device.id == dxl_id:
            return device
        found = None
        by_id = {}
        for candidate in self.devices:
            current = candidate.id
            if current not in by_id:
                by_id[current] = candidate
            if current == dxl_id and found is None:
                found = candidate
        self._by_id = by_id
        return found

    def _sorted(self) -> "list[Device]":
        return sorted(self.devices, key=lambda d: d.id)

    def _count_error(self, error: int) -> None:
        if error:
            name = _p.ERROR_NAMES.get(error & 0x7F, "unknown")
            self.errors[name] = self.errors.get(name, 0) + 1

    def _wire_error(self, device: Device, error: int) -> int:
        """The error byte as the device's protocol writes it, alarm bits included."""
        return self.wire.wire_error(error, device.hardware_error)

    def _reply(
        self, out: "list[Reply]", device: Device, dxl_id: int, error: int, data: bytes
    ) -> None:
        self._count_error(error)
        error = self._wire_error(device, error)
        out.append(Reply(device, dxl_id, error, data, self.wire.build_status(dxl_id, error, data)))

    def write(self, device: Device, address: int, data: bytes) -> int:
        """The checked write shared by WRITE, ACTION, SYNC_WRITE and BULK_WRITE."""
        table = device.table
        error, writes = table.plan(address, data)
        if error:
            return error
        error = device.validate_write(writes)
        if error:
            return error
        device.on_write(table.apply(writes))
        return _p.ERR_NONE

    def _read(self, device: Device, address: int, length: int) -> "tuple[int, bytes]":
        device.refresh()
        error, data = device.table.read(address, length)
        if error and 0 < length <= _p.MAX_PACKET_LENGTH:
            # A failed read still carries the requested number of bytes (zeros): the SDK's
            # readNByteTxRx index the data whatever the error byte says.
            data = bytes(length)
        return error, data

    def handle(self, packet: _p.Packet) -> "list[Reply]":
        """Execute one instruction packet; the status replies in bus order."""
        instruction = packet.instruction
        if self.wire.is_status(instruction):
            return []  # another device's reply seen on the half-duplex line
        name = self._names.get(instruction, "unknown")
        self.counts[name] = self.counts.get(name, 0) + 1
        out: list[Reply] = []
        if instruction in self._multi:
            if packet.id == _p.BROADCAST_ID:
                self._multi[instruction](packet, out)
            else:
                device = self._target(packet)
                if device is not None:
                    self._reply_if(out, device, packet.id, _p.ERR_INSTRUCTION, b"", SRL_ALL)
            return out
        if packet.id == _p.BROADCAST_ID:
            for device in self._sorted():
                if device.receive(packet):
                    self._execute(device, packet, out, True)
        else:
            device = self._target(packet)
            if device is not None:
                self._execute(device, packet, out, False)
        return out

    def _target(self, packet: _p.Packet) -> "Device | None":
        return self._target_id(packet, packet.id)

    def _reply_if(
        self, out: "list[Reply]", device: Device, dxl_id: int, error: int, data: bytes, level: int
    ) -> None:
        if device.status_return_level >= level:
            self._reply(out, device, dxl_id, error, data)
        else:
            self._count_error(error)

    def _address(self, params: bytes, offset: int) -> int:
        return _p.le_value(params, offset, self._addr)

    def _execute(
        self, device: Device, packet: _p.Packet, out: "list[Reply]", broadcast: bool
    ) -> None:
        instruction = packet.instruction
        params = packet.params
        dxl_id = device.id  # the reply's ID: the one the packet reached (a write may change it)
        option = 0xFF
        if instruction not in self._single or not device.supports(instruction):
            error = _p.ERR_INSTRUCTION
        elif instruction == _p.INST_PING:
            self._ping(device, out)
            return
        elif instruction == _p.INST_READ:
            if not broadcast:
                self._read_one(device, params, out)
            return
        else:
            if instruction == _p.INST_FACTORY_RESET:
                reset = self.wire.reset_option(params, broadcast)
                if reset is None:
                    return  # a reset the protocol does not carry out (2.0: broadcast "all")
                option = reset
            error = self._status(device, instruction, params, broadcast, option)
        if broadcast:
            self._count_error(error)
        else:
            self._reply_if(out, device, dxl_id, error, b"", SRL_ALL)
        if error == _p.ERR_NONE:
            self._restart(device, instruction, option)

    def _ping(self, device: Device, out: "list[Reply]") -> None:
        device.refresh()
        data = self.wire.ping_data(device.model_number, device.firmware_version)
        self._reply(out, device, device.id, _p.ERR_NONE, data)

    def _read_one(self, device: Device, params: bytes, out: "list[Reply]") -> None:
        step = self._addr
        if len(params) != 2 * step:
            self._reply_if(out, device, device.id, _p.ERR_DATA_LENGTH, b"", SRL_READ)
            return
        address, length = self._address(params, 0), self._address(params, step)
        error, data = self._read(device, address, length)
        self._reply_if(out, device, device.id, error, data, SRL_READ)

    def _status(
        self, device: Device, instruction: int, params: bytes, broadcast: bool, option: int
    ) -> int:
        """The status error of an instruction that answers with no data."""
        step = self._addr
        if instruction in (_p.INST_WRITE, _p.INST_REG_WRITE):
            if len(params) < step + 1:
                return _p.ERR_DATA_LENGTH
            address, data = self._address(params, 0), params[step:]
            if instruction == _p.INST_WRITE:
                return self.write(device, address, data)
            return self._register(device, address, data)
        if instruction == _p.INST_ACTION:
            return self._action(device, broadcast)
        if instruction == _p.INST_FACTORY_RESET:
            return self._factory_reset(device, option)
        if instruction == _p.INST_REBOOT:
            return _p.ERR_NONE
        if bytes(params) == _CLEAR_MULTI_TURN:  # CLEAR
            return device.clear_multi_turn()
        return _p.ERR_DATA_RANGE

    def _restart(self, device: Device, instruction: int, option: int) -> None:
        """After the reply to a REBOOT or FACTORY_RESET that succeeded: carry it out."""
        if instruction == _p.INST_REBOOT:
            # Reply first, then restart: RAM back to initial values, errors cleared.
            device.registered = None
            device.table.reset_ram()
            device.on_reboot()
        elif instruction == _p.INST_FACTORY_RESET:
            device.registered = None
            device.table.reset(keep_id=option in (0x01, 0x02), keep_baud=option == 0x02)
            device.on_factory_reset()

    def _register(self, device: Device, address: int, data: bytes) -> int:
        table = device.table
        error, writes = table.plan(address, data)
        if error == _p.ERR_NONE:
            error = device.validate_write(writes)
        if error == _p.ERR_NONE:
            device.registered = (address, bytes(data))
            if table.has("registered_instruction"):
                table.set("registered_instruction", 1)
        return error

    def _action(self, device: Device, broadcast: bool) -> int:
        if device.registered is None:
            return _p.ERR_NONE if broadcast else _p.ERR_INSTRUCTION
        address, data = device.registered
        device.registered = None
        if device.table.has("registered_instruction"):
            device.table.set("registered_instruction", 0)
        return self.write(device, address, data)

    def _factory_reset(self, device: Device, option: int) -> int:
        if option not in (0xFF, 0x01, 0x02):
            return _p.ERR_DATA_RANGE
        if device.table.torque_locked():
            return _p.ERR_ACCESS
        return _p.ERR_NONE

    # -- broadcast-only multi-device instructions ---------------------------------------

    def _listed(self, packet: _p.Packet, dxl_id: int) -> "Device | None":
        """A listed device that hears the packet and implements its instruction."""
        device = self._target_id(packet, dxl_id)
        if device is None or not device.supports(packet.instruction):
            return None
        return device

    def _sync_entries(self, packet: _p.Packet) -> "list":
        params = packet.params
        if len(params) < 5:
            return []
        address = _p.le_value(params, 0, 2)
        length = _p.le_value(params, 2, 2)
        return [(dxl_id, address, length) for dxl_id in params[4:]]

    def _bulk_entries(self, packet: _p.Packet) -> "list":
        return self.wire.bulk_entries(packet.params)

    def _read_each(self, packet: _p.Packet, entries: "list", out: "list[Reply]") -> None:
        for dxl_id, address, length in entries:
            device = self._listed(packet, dxl_id)
            if device is not None:
                error, data = self._read(device, address, length)
                self._reply_if(out, device, dxl_id, error, data, SRL_READ)

    def _sync_read(self, packet: _p.Packet, out: "list[Reply]") -> None:
        self._read_each(packet, self._sync_entries(packet), out)

    def _bulk_read(self, packet: _p.Packet, out: "list[Reply]") -> None:
        self._read_each(packet, self._bulk_entries(packet), out)

    def _fast_read(self, packet: _p.Packet, entries: "list", out: "list[Reply]") -> None:
        total = 0
        for _dxl_id, _address, length in entries:
            if length <= 0:
                return  # no part can be built: nobody answers
            total += 4 + length
        if total > _p.MAX_PACKET_LENGTH:
            return  # longer than any client's receive buffer: refused, unanswered
        parts: list = []
        answering: "list[Device | None]" = []
        for dxl_id, address, length in entries:
            device = self._listed(packet, dxl_id)
            if device is None or device.status_return_level < SRL_READ:
                parts.append((dxl_id, None, bytes(length)))  # its part never comes
                answering.append(None)
                continue
            error, data = self._read(device, address, length)
            self._count_error(error)
            error = self._wire_error(device, error)
            parts.append((dxl_id, error, data))
            answering.append(device)
        pieces = _p.build_fast_status(parts)
        first = True
        for (dxl_id, error, data), device, piece in zip(parts, answering, pieces):
            if device is None or error is None:
                continue
            # Only the first part waits the return delay; the rest follow on the line.
            out.append(Reply(device, dxl_id, error, data, piece, None if first else 0))
            first = False

    def _fast_sync_read(self, packet: _p.Packet, out: "list[Reply]") -> None:
        entries = self._sync_entries(packet)
        if entries:
            self._fast_read(packet, entries, out)

    def _fast_bulk_read(self, packet: _p.Packet, out: "list[Reply]") -> None:
        entries = self._bulk_entries(packet)
        if entries:
            self._fast_read(packet, entries, out)

    def _sync_write(self, packet: _p.Packet, out: "list[Reply]") -> None:
        params = packet.params
        step = self._addr
        if len(params) < 2 * step:
            return
        address = self._address(params, 0)
        length = self._address(params, step)
        stride = length + 1
        if length == 0 or (len(params) - 2 * step) % stride:
            return  # malformed: a real device cannot tell where its data is
        for offset in range(2 * step, len(params), stride):
            device = self._listed(packet, params[offset])
            if device is not None:
                self._count_error(self.write(device, address, params[offset + 1 : offset + stride]))

    def _bulk_write(self, packet: _p.Packet, out: "list[Reply]") -> None:
        params = packet.params
        offset = 0
        while offset + 5 <= len(params):
            dxl_id = params[offset]
            address = _p.le_value(params, offset + 1, 2)
            length = _p.le_value(params, offset + 3, 2)
            data = params[offset + 5 : offset + 5 + length]
            offset += 5 + length
            if len(data) != length:
                return  # truncated entry: nothing more can be trusted
            device = self._listed(packet, dxl_id)
            if device is not None:
                self._count_error(self.write(device, address, data))

    def _target_id(self, packet: _p.Packet, dxl_id: int) -> "Device | None":
        device = self.find(dxl_id)
        if device is None or not device.receive(packet):
            return None
        return device
