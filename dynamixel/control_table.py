"""A table-driven Dynamixel control table (register file), for either protocol.

MicroPython-compatible. Errors are Protocol 2.0's codes (``ERR_ACCESS`` ...), which the
dispatcher turns into Protocol 1.0's error bits where a device speaks 1.0. A model is
described as data: a tuple of field specs, each a plain tuple ::

    (name, address, size, access, area, initial, low, high, signed)

- ``name``: snake_case, e.g. ``"goal_position"``; ``address``/``size`` in bytes (1, 2, 4);
- ``access``: ``"R"`` or ``"RW"``; ``area``: ``"EEPROM"`` or ``"RAM"``;
- ``initial``: the factory value (an int; a field name string copies that field's initial);
- ``low``/``high``: the writable range, inclusive: an int, ``None`` (no check), or a field
  name (``"max_position_limit"``) or a negated field name (``"-velocity_limit"``) for ranges
  the e-manual gives relative to another register;
- ``signed``: True where the e-manual's values are signed (two's complement on the wire).

Public API (stable; the firmware node and the simulator use it):

``Field``          one field: ``name address size access eeprom initial low high signed``,
                   ``writable``, ``end`` (address + size).
``ControlTable(fields, size=None, lock="torque_enable", indirect=())``
    ``lock``       the field whose non-zero value locks the EEPROM area: Torque Enable on
                   the X series, Lock(47) on AX/MX in Protocol 1.0 (None: never locked).
    ``indirect``   Indirect Address/Data blocks, ``(first_address, first_data, count)``
                   each: Indirect Address ``n`` (2 bytes, a field of the table) holds the
                   address whose byte Indirect Data ``n`` (1 byte, a field too) stands
                   for. Reads and writes of an Indirect Data byte go to that address and
                   inherit its field's size, range and access (a multi-byte field must be
                   mapped whole, in one write); one that points at an Indirect Data byte
                   (the factory setting points each at its own) is plain storage.
    ``read(address, length) -> (error, data)``    Protocol 2.0 READ semantics: bytes of
                   undefined (reserved) addresses read as 0; past the end -> ``ERR_ACCESS``.
    ``plan(address, data) -> (error, writes)``    check a WRITE without changing anything;
                   ``writes`` is ``[(Field, value), ...]``, every field the bytes reach
                   (through Indirect Data too), the value decoded with its signedness.
    ``apply(writes) -> list[Field]``              store a planned write, return the fields.
    ``check(address, data) -> error``             ``plan``'s error alone.
    ``write(address, data) -> error``             ``plan`` then ``apply``.
    ``fields_in(address, length) -> list[Field]`` fields whose bytes lie in the span.
    ``get(name) -> int`` / ``set(name, value)``   device-side access (no access checks),
                   the value decoded with the field's signedness; ``value(field)`` and
                   ``put(field, value)`` do the same for a Field already looked up.
    ``version``    a counter bumped by every change except ``put`` (so a device can cache
                   what it derives from its configuration registers).
    ``has(name)``, ``field(name)``, ``fields`` (in address order), ``size``,
    ``torque_locked()`` (the lock field != 0 locks the EEPROM area),
    ``reset(keep_id=False, keep_baud=False)``  factory values (FACTORY_RESET options),
    ``reset_ram()``  RAM area to its initial values (REBOOT).

Write checks, in this order (the e-manual's status errors):
    length 0                                           -> ERR_DATA_LENGTH
    past the end of the table, or no field in the span -> ERR_ACCESS
    a field only partly covered                        -> ERR_DATA_LENGTH
    a read-only field                                  -> ERR_ACCESS
    an EEPROM field while the lock field is on         -> ERR_ACCESS
    a value outside [low, high]                        -> ERR_DATA_RANGE
Reserved bytes inside a write span are ignored (through Indirect Data they are the access
error). A failed write changes nothing.
"""

import struct

from dynamixel import protocol2 as _p

ERR_NONE = _p.ERR_NONE
ERR_DATA_RANGE = _p.ERR_DATA_RANGE
ERR_DATA_LENGTH = _p.ERR_DATA_LENGTH
ERR_ACCESS = _p.ERR_ACCESS

TORQUE_ENABLE = "torque_enable"

# struct formats by size: unsigned, signed (little-endian).
_FORMATS = {1: ("<B", "<b"), 2: ("<H", "<h"), 4: ("<I", "<i")}


class Field:
    """One control table item as the e-manual lists it."""

    def __init__(
        self,
        name: str,
        address: int,
        size: int,
        access: str,
        area: str,
        initial: "int | str",
        low: "int | str | None",
        high: "int | str | None",
        signed: bool,
    ) -> None:
        if size not in (1, 2, 4):
            raise ValueError("field %s: size must be 1, 2 or 4, got %r" % (name, size))
        if access not in ("R", "RW"):
            raise ValueError("field %s: access must be 'R' or 'RW', got %r" % (name, access))
        if area not in ("EEPROM", "RAM"):
            raise ValueError("field %s: area must be 'EEPROM' or 'RAM', got %r" % (name, area))
        self.name = name
        self.address = address
        self.size = size
        self.access = access
        self.eeprom = area == "EEPROM"
        self.initial = initial
        self.low = low
        self.high = high
        self.signed = signed
        # Precomputed for get/set, which the device calls for every packet.
        self.ufmt = _FORMATS[size][0]
        self.fmt = _FORMATS[size][1] if signed else self.ufmt
        self.mask = (1 << (8 * size)) - 1

    @property
    def writable(self) -> bool:
        """True for RW fields."""
        return self.access == "RW"

    @property
    def end(self) -> int:
        """One past the field's last byte."""
        return self.address + self.size

    def __repr__(self) -> str:
        return "Field(%s @%d/%d %s)" % (self.name, self.address, self.size, self.access)


class ControlTable:
    """The register file of one device, built from a model's field specs."""

    def __init__(
        self,
        fields: "list | tuple",
        size: "int | None" = None,
        lock: "str | None" = TORQUE_ENABLE,
        indirect: "list | tuple" = (),
    ) -> None:
        built: list[Field] = []
        for spec in fields:
            built.append(spec if isinstance(spec, Field) else Field(*spec))
        built.sort(key=lambda f: f.address)
        end = 0
        for f in built:
            if f.address < end:
                raise ValueError("field %s overlaps the field before it" % f.name)
            end = f.end
        self.size = end if size is None else size
        if self.size < end:
            raise ValueError("table size %d is smaller than its fields (%d)" % (self.size, end))
        self.fields = built
        self._by_name: dict[str, Field] = {}
        # _owner[a] is the index of the field holding byte a, or -1 for a reserved byte.
        self._owner = [-1] * self.size
        for index, f in enumerate(built):
            if f.name in self._by_name:
                raise ValueError("duplicate field name %s" % f.name)
            self._by_name[f.name] = f
            for a in range(f.address, f.end):
                self._owner[a] = index
        # _pointer[a] is the address of the Indirect Address register for Indirect Data byte
        # a, or -1; _indirect_spans the (start, end) of each data block, for a quick test.
        self._pointer = [-1] * self.size
        self._indirect_spans: list[tuple[int, int]] = []
        for first_address, first_data, count in indirect:
            for n in range(count):
                for a, size_ in ((first_address + 2 * n, 2), (first_data + n, 1)):
                    owner = self._owner[a] if a < self.size else -1
                    if owner < 0 or built[owner].address != a or built[owner].size != size_:
                        raise ValueError("indirect block needs a %d-byte field at %d" % (size_, a))
                self._pointer[first_data + n] = first_address + 2 * n
            self._indirect_spans.append((first_data, first_data + count))
        self._lock = self._by_name.get(lock) if lock else None
        self._mem = bytearray(self.size)
        # Bumped by every change except put(): a device may cache what it derives from the
        # table and rebuild it when the version moves (put is for present values).
        self.version = 0
        self.reset()

    # -- device-side access -------------------------------------------------------------

    def has(self, name: str) -> bool:
        """True if the model has a field of that name."""
        return name in self._by_name

    def field(self, name: str) -> Field:
        """The field called ``name``; KeyError naming it otherwise."""
        f = self._by_name.get(name)
        if f is None:
            raise KeyError("no control table field %r" % (name,))
        return f

    def get(self, name: str) -> int:
        """The field's current value, signed where the field is signed."""
        f = self.field(name)
        return struct.unpack_from(f.fmt, self._mem, f.address)[0]

    def set(self, name: str, value: int) -> None:
        """Store a value with no access or range check (the device updating its own state)."""
        f = self.field(name)
        struct.pack_into(f.ufmt, self._mem, f.address, int(value) & f.mask)
        self.version += 1

    def value(self, f: Field) -> int:
        """:meth:`get` for a :class:`Field` already looked up (hot paths)."""
        return struct.unpack_from(f.fmt, self._mem, f.address)[0]

    def put(self, f: Field, value: int) -> None:
        """:meth:`set` for a Field already looked up, without bumping ``version``."""
        struct.pack_into(f.ufmt, self._mem, f.address, int(value) & f.mask)

    def torque_locked(self) -> bool:
        """True while the lock field (Torque Enable, or Lock) is on: EEPROM is read-only."""
        f = self._lock
        return f is not None and self._mem[f.address] != 0

    def _initial(self, f: Field) -> int:
        value = f.initial
        if isinstance(value, str):
            value = self._initial(self.field(value))
        return int(value)

    def reset(self, keep_id: bool = False, keep_baud: bool = False) -> None:
        """All fields to their factory values; optionally keep ID and baud rate."""
        kept: dict[str, int] = {}
        if keep_id and self.has("id"):
            kept["id"] = self.get("id")
        if keep_baud and self.has("baud_rate"):
            kept["baud_rate"] = self.get("baud_rate")
        for f in self.fields:
            self.set(f.name, self._initial(f))
        for name in kept:
            self.set(name, kept[name])

    def reset_ram(self) -> None:
        """RAM fields back to their initial values (what a REBOOT does); EEPROM kept."""
        for f in self.fields:
            if not f.eeprom:
                self.set(f.name, self._initial(f))

    # -- bus-side access ----------------------------------------------------------------

    def _through_indirect(self, address: int, length: int) -> bool:
        for start, end in self._indirect_spans:
            if address < end and start < address + length:
                return True
        return False

    def _target(self, address: int) -> int:
        """Where the byte at ``address`` really lives (itself unless Indirect Data)."""
        pointer = self._pointer[address]
        if pointer < 0:
            return address
        target = self._mem[pointer] | (self._mem[pointer + 1] << 8)
        if target >= self.size or self._pointer[target] >= 0:
            return address  # points at Indirect Data (the factory setting): plain storage
        return target

    def read(self, address: int, length: int) -> "tuple[int, bytes]":
        """``(error, data)`` for a READ of ``length`` bytes at ``address``."""
        if length <= 0:
            return ERR_DATA_LENGTH, b""
        if address < 0 or address + length > self.size:
            return ERR_ACCESS, b""
        if not self._through_indirect(address, length):
            return ERR_NONE, bytes(self._mem[address : address + length])
        mem = self._mem
        return ERR_NONE, bytes([mem[self._target(a)] for a in range(address, address + length)])

    def fields_in(self, address: int, length: int) -> "list[Field]":
        """The fields with at least one byte in ``[address, address + length)``."""
        out: list[Field] = []
        last = -1
        owner = self._owner
        for a in range(max(address, 0), min(address + length, self.size)):
            index = owner[a]
            if index >= 0 and index != last:
                out.append(self.fields[index])
                last = index
        return out

    def _limit(self, bound: "int | str | None") -> "int | None":
        if bound is None or isinstance(bound, int):
            return bound
        if bound[0] == "-":
            return -self.get(bound[1:])
        return self.get(bound)

    def _gather(self, address: int, data: "bytes | bytearray") -> "tuple":
        """``(error, [(Field, bytes)])``: the bytes of ``data`` by the field they reach."""
        owner = self._owner
        fields = self.fields
        found: dict[int, bytearray] = {}
        covered: dict[int, int] = {}
        order: list[int] = []
        for offset in range(len(data)):
            a = address + offset
            target = self._target(a)
            index = owner[target]
            if index < 0:
                if target != a:
                    return ERR_ACCESS, []  # Indirect Data pointing at a reserved byte
                continue
            f = fields[index]
            if index not in found:
                found[index] = bytearray(f.size)
                covered[index] = 0
                order.append(index)
            found[index][target - f.address] = data[offset]
            covered[index] |= 1 << (target - f.address)
        if not order:
            return ERR_ACCESS, []
        out = []
        for index in order:
            f = fields[index]
            if covered[index] != (1 << f.size) - 1:
                return ERR_DATA_LENGTH, []
            out.append((f, bytes(found[index])))
        return ERR_NONE, out

    def plan(self, address: int, data: "bytes | bytearray") -> "tuple":
        """``(error, [(Field, value), ...])`` for a WRITE of ``data`` at ``address``.

        Nothing changes; ``error`` is 0 if the write is allowed, and then ``writes`` holds
        every field it reaches with the value it would get.
        """
        length = len(data)
        if length == 0:
            return ERR_DATA_LENGTH, []
        if address < 0 or address + length > self.size:
            return ERR_ACCESS, []
        if self._through_indirect(address, length):
            error, parts = self._gather(address, data)
        else:
            error, parts = self._parts(address, data)
        if error:
            return error, []
        locked = self.torque_locked()
        for f, _raw in parts:
            if not f.writable or (f.eeprom and locked):
                return ERR_ACCESS, []
        return self._values(parts)

    def _parts(self, address: int, data: "bytes | bytearray") -> "tuple":
        """``(error, [(Field, raw bytes), ...])``: the whole fields a plain WRITE covers."""
        fields = self.fields_in(address, len(data))
        if not fields:
            return ERR_ACCESS, []
        end = address + len(data)
        parts = []
        for f in fields:
            if f.address < address or f.end > end:
                return ERR_DATA_LENGTH, []
            parts.append((f, data[f.address - address : f.end - address]))
        return ERR_NONE, parts

    def _values(self, parts: "list") -> "tuple":
        """``(error, [(Field, value), ...])``: each part's value, refused outside its range."""
        writes = []
        for f, raw in parts:
            value = _p.le_value(raw, 0, f.size, f.signed)
            low = self._limit(f.low)
            high = self._limit(f.high)
            if (low is not None and value < low) or (high is not None and value > high):
                return ERR_DATA_RANGE, []
            writes.append((f, value))
        return ERR_NONE, writes

    def apply(self, writes: "list") -> "list[Field]":
        """Store a write :meth:`plan` accepted; returns the fields written."""
        out = []
        for f, value in writes:
            struct.pack_into(f.ufmt, self._mem, f.address, int(value) & f.mask)
            out.append(f)
        self.version += 1
        return out

    def check(self, address: int, data: "bytes | bytearray") -> int:
        """The status error a WRITE of ``data`` at ``address`` would get (0 if allowed)."""
        return self.plan(address, data)[0]

    def write(self, address: int, data: bytes) -> int:
        """Check and, if allowed, store a WRITE; returns the status error (0 on success)."""
        error, writes = self.plan(address, data)
        if error == ERR_NONE:
            self.apply(writes)
        return error
