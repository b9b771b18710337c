"""Protocol 2.0 instruction dispatcher for a set of device IDs sharing one bus.

MicroPython-compatible. The dispatcher turns one decoded instruction :class:`Packet` into
the status replies the devices on the bus would send, in bus order, following the ROBOTIS
e-manual ("DYNAMIXEL Protocol 2.0", "Status Return Level(68)", "Return Delay Time(9)",
"Shutdown(63)"):

- PING (always answered, whatever the Status Return Level; broadcast: every device, in
  ascending ID order), READ, WRITE, REG_WRITE + ACTION, FACTORY_RESET (options 0xFF,
  0x01, 0x02; a broadcast with 0xFF is ignored), REBOOT, CLEAR (multi-turn), SYNC_READ,
  SYNC_WRITE, BULK_READ, BULK_WRITE (replies in the order the IDs are listed);
- an unknown instruction addressed to one device gets ``ERR_INSTRUCTION``; ACTION with
  nothing registered too; a broadcast READ/WRITE never gets a reply;
- Status Return Level 0: only PING is answered; 1: PING and reads; 2: everything;
- the alert bit (0x80) is set in the error byte while Hardware Error Status is non-zero;
  Torque Enable cannot be set again after a shutdown until REBOOT (``ERR_RESULT_FAIL``).

Hooks: subclass :class:`Device` to attach behaviour. The simulator attaches motor
dynamics, the firmware attaches PWM output:

``refresh()``                       before a read or ping: bring present values up to date
``receive(packet) -> bool``         called for every packet addressed to the device
                                    (broadcast included); False = the device ignores it
``validate_write(address, data, fields) -> error``   extra checks before a write commits
``on_write(fields)``                after a write committed (fields = the Field objects)
``on_reboot()`` / ``on_factory_reset()``   after the table was reset
``clear_multi_turn() -> error``     the CLEAR instruction (default: ``ERR_INSTRUCTION``)

Public API (stable):

``Device(table)``   ``table`` is a :class:`ControlTable` with at least ``model_number`` and
                    ``id``; properties ``id``, ``model_number``, ``firmware_version``,
                    ``status_return_level``, ``return_delay_us``, ``hardware_error``;
                    ``registered`` holds a pending REG_WRITE ``(address, data)`` or None.
``Reply``           ``device``, ``id``, ``error``, ``data``, ``packet`` (wire bytes),
                    ``delay_us`` (the device's return delay).
``Dispatcher(devices=())``
    ``add(device)``, ``remove(device)``, ``find(dxl_id)``, ``devices`` (list),
    ``handle(packet) -> list[Reply]``  replies in the order they go on the bus,
    ``write(device, address, data) -> error``  the checked write every write path uses,
    ``counts`` (instruction name -> packets handled), ``errors`` (error name -> errors
    produced, answered or not).
"""

try:
    from firmware_proto import protocol as _p
    from firmware_proto.control_table import ControlTable, Field
except ImportError:  # flat layout on a MicroPython board
    import protocol as _p  # type: ignore[no-redef]
    from control_table import ControlTable, Field  # type: ignore[no-redef]

# Status Return Level values (e-manual, Status Return Level(68)).
SRL_PING_ONLY = 0
SRL_READ = 1
SRL_ALL = 2

_CLEAR_MULTI_TURN = b"\x01\x44\x58\x4c\x22"


class Device:
    """One addressable device: a control table plus the hooks a subclass overrides."""

    def __init__(self, table: ControlTable) -> None:
        self.table = table
        self.registered: "tuple[int, bytes] | None" = None

    @property
    def id(self) -> int:
        """The device's current ID (Control Table ID(7))."""
        return self.table.get("id")

    @property
    def model_number(self) -> int:
        """Model Number(0)."""
        return self.table.get("model_number")

    @property
    def firmware_version(self) -> int:
        """Firmware Version(6), or 0 for a table without it."""
        if self.table.has("firmware_version"):
            return self.table.get("firmware_version")
        return 0

    @property
    def status_return_level(self) -> int:
        """Status Return Level(68); 2 (reply to everything) if the table lacks it."""
        if self.table.has("status_return_level"):
            return self.table.get("status_return_level")
        return SRL_ALL

    @property
    def return_delay_us(self) -> int:
        """Return Delay Time(9) in microseconds (the register counts 2 us units)."""
        if self.table.has("return_delay_time"):
            return 2 * self.table.get("return_delay_time")
        return 0

    @property
    def hardware_error(self) -> int:
        """Hardware Error Status(70), 0 if none or absent."""
        if self.table.has("hardware_error_status"):
            return self.table.get("hardware_error_status")
        return 0

    # -- hooks --------------------------------------------------------------------------

    def refresh(self) -> None:
        """Update present values before they are read (dynamics, sensors)."""

    def receive(self, packet: _p.Packet) -> bool:
        """Whether the device processes ``packet`` (it is addressed to it)."""
        return True

    def validate_write(self, address: int, data: bytes, fields: "list[Field]") -> int:
        """Device rules beyond the table's; default: no torque after a shutdown."""
        if self.hardware_error and self.table.has("torque_enable"):
            torque = self.table.field("torque_enable")
            if torque.address >= address and torque.address < address + len(data):
                if data[torque.address - address]:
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
    """One status packet a device puts on the bus."""

    def __init__(self, device: Device, dxl_id: int, error: int, data: bytes) -> None:
        self.device = device
        self.id = dxl_id
        self.error = error
        self.data = data
        self.packet = _p.build_status(dxl_id, error, data)
        self.delay_us = device.return_delay_us

    def __repr__(self) -> str:
        return "Reply(id=%d, error=%s, data=%r)" % (self.id, _p.error_text(self.error), self.data)


class Dispatcher:
    """Executes instruction packets against the devices of one bus."""

    def __init__(self, devices: "list | tuple" = ()) -> None:
        self.devices: list[Device] = []
        self.counts: dict[str, int] = {}
        self.errors: dict[str, int] = {}
        self._by_id: dict[int, Device] = {}
        for device in devices:
            self.add(device)

    def add(self, device: Device) -> None:
        """Put a device on the bus; its ID must be free."""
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

    def _reply(
        self, out: "list[Reply]", device: Device, dxl_id: int, error: int, data: bytes
    ) -> None:
        self._count_error(error)
        if device.hardware_error:
            error |= _p.ERR_ALERT
        out.append(Reply(device, dxl_id, error, data))

    def write(self, device: Device, address: int, data: bytes) -> int:
        """The checked write shared by WRITE, ACTION, SYNC_WRITE and BULK_WRITE."""
        table = device.table
        error = table.check(address, data)
        if error:
            return error
        fields = table.fields_in(address, len(data))
        error = device.validate_write(address, data, fields)
        if error:
            return error
        table.commit(address, data)
        device.on_write(fields)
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
        if instruction == _p.INST_STATUS:
            return []  # another device's reply seen on the half-duplex line
        name = _p.INSTRUCTION_NAMES.get(instruction, "unknown")
        self.counts[name] = self.counts.get(name, 0) + 1
        out: list[Reply] = []
        if instruction in _MULTI:
            if packet.id == _p.BROADCAST_ID:
                _MULTI[instruction](self, packet, out)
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

    def _execute(
        self, device: Device, packet: _p.Packet, out: "list[Reply]", broadcast: bool
    ) -> None:
        instruction = packet.instruction
        params = packet.params
        dxl_id = device.id
        if instruction == _p.INST_PING:
            device.refresh()
            data = _p.le_bytes(device.model_number, 2) + bytes([device.firmware_version])
            self._reply(out, device, dxl_id, _p.ERR_NONE, data)
            return
        if instruction == _p.INST_READ:
            if broadcast:
                return
            if len(params) != 4:
                self._reply_if(out, device, dxl_id, _p.ERR_DATA_LENGTH, b"", SRL_READ)
                return
            error, data = self._read(device, _p.le_value(params, 0, 2), _p.le_value(params, 2, 2))
            self._reply_if(out, device, dxl_id, error, data, SRL_READ)
            return
        if instruction in (_p.INST_WRITE, _p.INST_REG_WRITE):
            if len(params) < 3:
                error = _p.ERR_DATA_LENGTH
            else:
                address = _p.le_value(params, 0, 2)
                data = params[2:]
                if instruction == _p.INST_WRITE:
                    error = self.write(device, address, data)
                else:
                    error = self._register(device, address, data)
        elif instruction == _p.INST_ACTION:
            error = self._action(device, broadcast)
        elif instruction == _p.INST_FACTORY_RESET:
            option = params[0] if params else 0xFF
            if broadcast and option == 0xFF:
                return  # the e-manual: a broadcast "reset all" is not carried out
            error = self._factory_reset(device, option)
        elif instruction == _p.INST_REBOOT:
            error = _p.ERR_NONE
        elif instruction == _p.INST_CLEAR:
            if bytes(params) == _CLEAR_MULTI_TURN:
                error = device.clear_multi_turn()
            else:
                error = _p.ERR_DATA_RANGE
        else:
            error = _p.ERR_INSTRUCTION
        if broadcast:
            self._count_error(error)
        else:
            self._reply_if(out, device, dxl_id, error, b"", SRL_ALL)
        if instruction == _p.INST_REBOOT:
            # Reply first, then restart: RAM back to initial values, errors cleared.
            device.registered = None
            device.table.reset_ram()
            device.on_reboot()
        elif instruction == _p.INST_FACTORY_RESET and error == _p.ERR_NONE:
            device.registered = None
            device.table.reset(keep_id=option in (0x01, 0x02), keep_baud=option == 0x02)
            device.on_factory_reset()

    def _register(self, device: Device, address: int, data: bytes) -> int:
        table = device.table
        error = table.check(address, data)
        if error == _p.ERR_NONE:
            error = device.validate_write(address, data, table.fields_in(address, len(data)))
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

    def _sync_read(self, packet: _p.Packet, out: "list[Reply]") -> None:
        params = packet.params
        if len(params) < 5:
            return
        address = _p.le_value(params, 0, 2)
        length = _p.le_value(params, 2, 2)
        for dxl_id in params[4:]:
            device = self._target_id(packet, dxl_id)
            if device is not None:
                error, data = self._read(device, address, length)
                self._reply_if(out, device, dxl_id, error, data, SRL_READ)

    def _sync_write(self, packet: _p.Packet, out: "list[Reply]") -> None:
        params = packet.params
        if len(params) < 4:
            return
        address = _p.le_value(params, 0, 2)
        length = _p.le_value(params, 2, 2)
        step = length + 1
        if length == 0 or (len(params) - 4) % step:
            return  # malformed: a real device cannot tell where its data is
        for offset in range(4, len(params), step):
            device = self._target_id(packet, params[offset])
            if device is not None:
                self._count_error(self.write(device, address, params[offset + 1 : offset + step]))

    def _bulk_read(self, packet: _p.Packet, out: "list[Reply]") -> None:
        params = packet.params
        if len(params) % 5:
            return
        for offset in range(0, len(params), 5):
            dxl_id = params[offset]
            device = self._target_id(packet, dxl_id)
            if device is not None:
                address = _p.le_value(params, offset + 1, 2)
                length = _p.le_value(params, offset + 3, 2)
                error, data = self._read(device, address, length)
                self._reply_if(out, device, dxl_id, error, data, SRL_READ)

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
            device = self._target_id(packet, dxl_id)
            if device is not None:
                self._count_error(self.write(device, address, data))

    def _target_id(self, packet: _p.Packet, dxl_id: int) -> "Device | None":
        device = self.find(dxl_id)
        if device is None or not device.receive(packet):
            return None
        return device


_MULTI = {
    _p.INST_SYNC_READ: Dispatcher._sync_read,
    _p.INST_SYNC_WRITE: Dispatcher._sync_write,
    _p.INST_BULK_READ: Dispatcher._bulk_read,
    _p.INST_BULK_WRITE: Dispatcher._bulk_write,
}
