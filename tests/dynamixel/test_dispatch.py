"""The instruction dispatcher: every Protocol 2.0 and 1.0 instruction, broadcast and error
rules, the fast reads. Portable: runs under MicroPython too."""
# ruff: noqa: RUF005 - MicroPython runs this module too: no star-unpacking in displays

from __future__ import annotations

import pytest

from dynamixel import ax_mx, x_series
from dynamixel import protocol1 as p1
from dynamixel import protocol2 as p
from dynamixel.control_table import ControlTable
from dynamixel.dispatch import Device, Dispatcher, reply_expected


def _x(name: str, initial: object = None, low: object = "same", high: object = "same") -> tuple:
    """An X-series field (dynamixel/x_series.py), with another initial value or range."""
    spec = x_series.spec(name)
    return (
        spec[:5]
        + (spec[5] if initial is None else initial,)
        + (spec[6] if low == "same" else low, spec[7] if high == "same" else high)
        + spec[8:]
    )


# A small table in the X-series layout: Model Number 1020, Goal Position 0..4095.
FIELDS = (
    _x("model_number", 1020),
    _x("firmware_version"),
    _x("id"),
    _x("baud_rate"),
    _x("return_delay_time"),
    _x("torque_enable"),
    _x("led"),
    _x("status_return_level"),
    _x("registered_instruction"),
    _x("hardware_error_status"),
    _x("goal_position", 0, 0, 4095),
    _x("present_position"),
)


class Recorder(Device):
    """A device that records its hooks, to check when the dispatcher calls them."""

    def __init__(self, dxl_id: int) -> None:
        super().__init__(ControlTable(FIELDS))
        self.table.set("id", dxl_id)
        self.table.set("present_position", 1000 + dxl_id)
        self.refreshed = 0
        self.written: list[list[str]] = []
        self.rebooted = 0
        self.deaf = False

    def refresh(self) -> None:
        self.refreshed += 1

    def receive(self, packet: object) -> bool:
        return not self.deaf

    def on_write(self, fields: list) -> None:
        self.written.append([f.name for f in fields])

    def on_reboot(self) -> None:
        self.rebooted += 1


@pytest.fixture
def bus() -> tuple[Dispatcher, dict[int, Recorder]]:
    devices = {i: Recorder(i) for i in (3, 1, 2)}
    return Dispatcher(devices.values()), devices


def run(dispatcher: Dispatcher, dxl_id: int, inst: int, params: bytes = b"") -> list:
    """Send one packet through the real codec and decode the replies."""
    (packet,) = p.Parser().feed(p.build_packet(dxl_id, inst, params))
    replies = dispatcher.handle(packet)
    wire = b"".join(r.packet for r in replies)
    decoded = p.Parser().feed(wire)
    assert len(decoded) == len(replies)
    return decoded


def test_ping_returns_model_and_firmware(bus: tuple) -> None:
    dispatcher, _ = bus
    (reply,) = run(dispatcher, 2, p.INST_PING)
    assert (reply.id, reply.error, reply.data) == (2, 0, b"\xfc\x03\x2e")  # 1020, v46


def test_broadcast_ping_answers_in_id_order(bus: tuple) -> None:
    dispatcher, _ = bus
    assert [r.id for r in run(dispatcher, p.BROADCAST_ID, p.INST_PING)] == [1, 2, 3]


def test_missing_id_gets_no_reply(bus: tuple) -> None:
    dispatcher, _ = bus
    assert run(dispatcher, 9, p.INST_PING) == []


def test_read_refreshes_then_reads(bus: tuple) -> None:
    dispatcher, devices = bus
    (reply,) = run(dispatcher, 3, p.INST_READ, b"\x84\x00\x04\x00")
    assert p.le_value(reply.data, 0, 4, signed=True) == 1003
    assert devices[3].refreshed == 1


def test_read_errors(bus: tuple) -> None:
    dispatcher, _ = bus
    (failed,) = run(dispatcher, 1, p.INST_READ, b"\x90\x01\x04\x00")
    assert (failed.error, failed.data) == (p.ERR_ACCESS, bytes(4))  # zeros, the asked length
    assert run(dispatcher, 1, p.INST_READ, b"\x84\x00")[0].error == p.ERR_DATA_LENGTH
    assert run(dispatcher, p.BROADCAST_ID, p.INST_READ, b"\x84\x00\x04\x00") == []


def test_write_and_its_errors(bus: tuple) -> None:
    dispatcher, devices = bus
    (ok,) = run(dispatcher, 1, p.INST_WRITE, b"\x74\x00" + p.le_bytes(2000, 4))
    assert ok.error == 0 and ok.data == b""
    assert devices[1].table.get("goal_position") == 2000
    assert devices[1].written == [["goal_position"]]
    bad = run(dispatcher, 1, p.INST_WRITE, b"\x74\x00" + p.le_bytes(5000, 4))[0]
    assert bad.error == p.ERR_DATA_RANGE
    assert run(dispatcher, 1, p.INST_WRITE, b"\x84\x00\x01\x00\x00\x00")[0].error == p.ERR_ACCESS
    assert run(dispatcher, 1, p.INST_WRITE, b"\x74")[0].error == p.ERR_DATA_LENGTH
    run(dispatcher, 1, p.INST_WRITE, b"\x40\x00\x01")  # torque on
    assert run(dispatcher, 1, p.INST_WRITE, b"\x09\x00\x00")[0].error == p.ERR_ACCESS
    assert dispatcher.errors == {"data_range": 1, "access": 2, "data_length": 1}


def test_broadcast_write_reaches_all_silently(bus: tuple) -> None:
    dispatcher, devices = bus
    assert run(dispatcher, p.BROADCAST_ID, p.INST_WRITE, b"\x41\x00\x01") == []
    assert all(d.table.get("led") == 1 for d in devices.values())


def test_unknown_instruction_is_an_instruction_error(bus: tuple) -> None:
    dispatcher, _ = bus
    assert run(dispatcher, 2, 0x77)[0].error == p.ERR_INSTRUCTION
    assert run(dispatcher, 2, p.INST_SYNC_READ, b"\x84\x00\x04\x00\x02")[0].error == (
        p.ERR_INSTRUCTION
    )
    assert run(dispatcher, p.BROADCAST_ID, 0x77) == []


def test_reg_write_then_action(bus: tuple) -> None:
    dispatcher, devices = bus
    for i in (1, 2):
        (reply,) = run(dispatcher, i, p.INST_REG_WRITE, b"\x74\x00" + p.le_bytes(100 * i, 4))
        assert reply.error == 0
    assert devices[1].table.get("goal_position") == 0
    assert devices[1].table.get("registered_instruction") == 1
    assert run(dispatcher, p.BROADCAST_ID, p.INST_ACTION) == []
    assert [devices[i].table.get("goal_position") for i in (1, 2)] == [100, 200]
    assert devices[1].table.get("registered_instruction") == 0
    # ACTION with nothing registered is an instruction error
    assert run(dispatcher, 1, p.INST_ACTION)[0].error == p.ERR_INSTRUCTION


def test_reg_write_is_checked_when_registered(bus: tuple) -> None:
    dispatcher, devices = bus
    bad = run(dispatcher, 1, p.INST_REG_WRITE, b"\x74\x00" + p.le_bytes(9999, 4))[0]
    assert bad.error == p.ERR_DATA_RANGE
    assert devices[1].registered is None


def test_sync_read_answers_in_listed_order_skipping_missing(bus: tuple) -> None:
    dispatcher, _ = bus
    replies = run(dispatcher, p.BROADCAST_ID, p.INST_SYNC_READ, b"\x84\x00\x04\x00\x03\x09\x01")
    assert [(r.id, p.le_value(r.data, 0, 4)) for r in replies] == [(3, 1003), (1, 1001)]


def test_sync_write_writes_each_device(bus: tuple) -> None:
    dispatcher, devices = bus
    params = b"\x74\x00\x04\x00" + b"\x01" + p.le_bytes(11, 4) + b"\x03" + p.le_bytes(33, 4)
    assert run(dispatcher, p.BROADCAST_ID, p.INST_SYNC_WRITE, params) == []
    assert [devices[i].table.get("goal_position") for i in (1, 2, 3)] == [11, 0, 33]
    # a malformed sync write (length not a multiple) is ignored entirely
    run(dispatcher, p.BROADCAST_ID, p.INST_SYNC_WRITE, params[:-1])
    assert devices[1].table.get("goal_position") == 11


def test_bulk_read_and_write(bus: tuple) -> None:
    dispatcher, devices = bus
    params = b"\x02\x41\x00\x01\x00\x01" + b"\x03\x74\x00\x04\x00" + p.le_bytes(77, 4)
    assert run(dispatcher, p.BROADCAST_ID, p.INST_BULK_WRITE, params) == []
    assert devices[2].table.get("led") == 1
    assert devices[3].table.get("goal_position") == 77
    read = b"\x03\x74\x00\x04\x00" + b"\x02\x07\x00\x01\x00"
    replies = run(dispatcher, p.BROADCAST_ID, p.INST_BULK_READ, read)
    assert [(r.id, r.data) for r in replies] == [(3, p.le_bytes(77, 4)), (2, b"\x02")]


def test_status_return_level(bus: tuple) -> None:
    dispatcher, devices = bus
    devices[1].table.set("status_return_level", 1)
    assert run(dispatcher, 1, p.INST_WRITE, b"\x41\x00\x01") == []
    assert len(run(dispatcher, 1, p.INST_READ, b"\x41\x00\x01\x00")) == 1
    devices[1].table.set("status_return_level", 0)
    assert run(dispatcher, 1, p.INST_READ, b"\x41\x00\x01\x00") == []
    assert len(run(dispatcher, 1, p.INST_PING)) == 1  # PING is always answered
    assert run(dispatcher, p.BROADCAST_ID, p.INST_SYNC_READ, b"\x41\x00\x01\x00\x01") == []


def test_return_delay_is_reported_in_microseconds(bus: tuple) -> None:
    dispatcher, devices = bus
    devices[2].table.set("return_delay_time", 10)
    (packet,) = p.Parser().feed(p.build_packet(2, p.INST_PING))
    assert dispatcher.handle(packet)[0].delay_us == 20


def test_alert_bit_and_no_torque_after_shutdown(bus: tuple) -> None:
    dispatcher, devices = bus
    devices[1].table.set("hardware_error_status", 0x20)  # overload
    (reply,) = run(dispatcher, 1, p.INST_WRITE, b"\x40\x00\x01")
    assert reply.error == p.ERR_ALERT | p.ERR_RESULT_FAIL
    assert devices[1].table.get("torque_enable") == 0
    assert run(dispatcher, 1, p.INST_PING)[0].error == p.ERR_ALERT
    # REBOOT replies first, then clears the error (RAM back to initial values)
    assert run(dispatcher, 1, p.INST_REBOOT)[0].error == p.ERR_ALERT
    assert devices[1].rebooted == 1
    assert run(dispatcher, 1, p.INST_WRITE, b"\x40\x00\x01")[0].error == 0


def test_factory_reset(bus: tuple) -> None:
    dispatcher, devices = bus
    run(dispatcher, 2, p.INST_WRITE, b"\x08\x00\x03")  # baud 1M
    run(dispatcher, 2, p.INST_WRITE, b"\x09\x00\x00")  # return delay 0
    assert run(dispatcher, 2, p.INST_FACTORY_RESET, b"\x02")[0].error == 0
    assert (devices[2].id, devices[2].table.get("baud_rate")) == (2, 3)
    assert devices[2].table.get("return_delay_time") == 250
    # a broadcast "reset all" is not carried out
    run(dispatcher, p.BROADCAST_ID, p.INST_FACTORY_RESET, b"\xff")
    assert devices[3].id == 3
    assert run(dispatcher, 2, p.INST_FACTORY_RESET, b"\x07")[0].error == p.ERR_DATA_RANGE
    # the reply to "reset all" still comes from the old ID
    (reply,) = run(dispatcher, 3, p.INST_FACTORY_RESET, b"\xff")
    assert reply.id == 3 and devices[3].id == 1


def test_changed_id_is_followed(bus: tuple) -> None:
    dispatcher, _ = bus
    run(dispatcher, 3, p.INST_WRITE, b"\x07\x00\x0a")
    assert run(dispatcher, 3, p.INST_PING) == []
    assert run(dispatcher, 10, p.INST_PING)[0].id == 10


def test_clear_is_an_instruction_error_on_a_plain_device(bus: tuple) -> None:
    dispatcher, _ = bus
    (reply,) = run(dispatcher, 1, p.INST_CLEAR, b"\x01\x44\x58\x4c\x22")
    assert reply.error == p.ERR_INSTRUCTION
    assert run(dispatcher, 1, p.INST_CLEAR, b"\x02")[0].error == p.ERR_DATA_RANGE


def test_a_deaf_device_neither_acts_nor_answers(bus: tuple) -> None:
    dispatcher, devices = bus
    devices[2].deaf = True
    assert run(dispatcher, 2, p.INST_WRITE, b"\x41\x00\x01") == []
    assert devices[2].table.get("led") == 0
    assert [r.id for r in run(dispatcher, p.BROADCAST_ID, p.INST_PING)] == [1, 3]


def test_status_packets_on_the_line_are_ignored(bus: tuple) -> None:
    dispatcher, _ = bus
    (packet,) = p.Parser().feed(p.build_status(1, 0, b""))
    assert dispatcher.handle(packet) == []


def test_duplicate_ids_are_refused() -> None:
    with pytest.raises(ValueError, match="ID 1"):
        Dispatcher([Recorder(1), Recorder(1)])


def test_instruction_counts(bus: tuple) -> None:
    dispatcher, _ = bus
    run(dispatcher, 1, p.INST_PING)
    run(dispatcher, p.BROADCAST_ID, p.INST_PING)
    run(dispatcher, 1, p.INST_READ, b"\x84\x00\x04\x00")
    assert dispatcher.counts == {"ping": 2, "read": 1}


# -- fast reads -------------------------------------------------------------------------


def _wire(replies: list) -> bytes:
    return b"".join(r.packet for r in replies)


def test_fast_sync_read_builds_the_emanuals_packet(bus: tuple) -> None:
    # e-manual "Fast Sync Read (0x8A)": IDs 3, 7, 4 with Present Position 166, 2079, 1023
    devices = {i: Recorder(i) for i in (3, 7, 4)}
    for i, position in ((3, 166), (7, 2079), (4, 1023)):
        devices[i].table.set("present_position", position)
    dispatcher = Dispatcher(devices.values())
    (packet,) = p.Parser().feed(bytes.fromhex("FFFFFD00FE0A008A8400040003070420F2"))
    replies = dispatcher.handle(packet)
    assert [r.id for r in replies] == [3, 7, 4]
    assert _wire(replies) == bytes.fromhex(
        "FFFFFD00FE1900550003A6000000840800071F08000016CA0004FF030000D19E"
    )
    # only the first part waits the return delay; the others follow it on the line
    assert [r.delay_us for r in replies] == [500, 0, 0]
    assert all(d.refreshed == 1 for d in devices.values())
    assert dispatcher.counts == {"fast_sync_read": 1}


def test_fast_bulk_read_reads_each_devices_own_span(bus: tuple) -> None:
    dispatcher, devices = bus
    devices[2].table.set("led", 1)
    params = b"\x03\x84\x00\x04\x00" + b"\x02\x41\x00\x01\x00"  # ID3 position, ID2 LED
    (packet,) = p.Parser().feed(p.build_packet(p.BROADCAST_ID, p.INST_FAST_BULK_READ, params))
    (status,) = p.Parser().feed(_wire(dispatcher.handle(packet)))
    assert status.id == p.BROADCAST_ID
    assert p.split_fast_status(status.params, [4, 1]) == [
        (0, 3, p.le_bytes(1003, 4)),
        (0, 2, b"\x01"),
    ]


def test_a_missing_device_leaves_the_fast_read_unfinished(bus: tuple) -> None:
    dispatcher, _ = bus
    params = b"\x84\x00\x04\x00\x01\x09\x02"  # ID 9 is not on the bus
    (packet,) = p.Parser().feed(p.build_packet(p.BROADCAST_ID, p.INST_FAST_SYNC_READ, params))
    replies = dispatcher.handle(packet)
    assert [r.id for r in replies] == [1, 2]
    assert p.Parser().feed(_wire(replies)) == []  # shorter than its length: no packet


def test_fast_reads_carry_errors_and_refuse_impossible_lengths(bus: tuple) -> None:
    dispatcher, devices = bus
    devices[1].table.set("hardware_error_status", 0x20)
    (status,) = run(dispatcher, p.BROADCAST_ID, p.INST_FAST_SYNC_READ, b"\x84\x00\x04\x00\x01")
    assert p.split_fast_status(status.params, [4])[0][0] == p.ERR_ALERT
    # a read past the table: the access error, with zeros
    (past,) = run(dispatcher, p.BROADCAST_ID, p.INST_FAST_SYNC_READ, b"\x86\x00\x04\x00\x02")
    assert p.split_fast_status(past.params, [4]) == [(p.ERR_ACCESS, 2, bytes(4))]
    assert run(dispatcher, p.BROADCAST_ID, p.INST_FAST_SYNC_READ, b"\x84\x00\x00\x00\x01") == []
    huge = b"\x84\x00\x00\x04\x01\x02"  # 2 x 1024 bytes: more than any receive buffer
    assert run(dispatcher, p.BROADCAST_ID, p.INST_FAST_SYNC_READ, huge) == []
    # addressed to one device: the instruction error, as for every multi-device instruction
    assert run(dispatcher, 1, p.INST_FAST_SYNC_READ, b"\x84\x00\x04\x00\x01")[0].error & 0x7F == (
        p.ERR_INSTRUCTION
    )


class NoFastReads(Recorder):
    """A device without the fast reads (as the PWM node on a mixed bus)."""

    def supports(self, instruction: int) -> bool:
        return instruction not in (p.INST_FAST_SYNC_READ, p.INST_FAST_BULK_READ)


def test_a_device_without_an_instruction_stays_silent_or_says_so() -> None:
    dispatcher = Dispatcher([NoFastReads(1), Recorder(2)])
    replies = dispatcher.handle(
        p.Parser().feed(
            p.build_packet(p.BROADCAST_ID, p.INST_FAST_SYNC_READ, b"\x84\x00\x04\x00\x01\x02")
        )[0]
    )
    assert [r.id for r in replies] == [2]
    assert run(dispatcher, 1, p.INST_FAST_SYNC_READ, b"\x84\x00\x04\x00\x01")[0].error == (
        p.ERR_INSTRUCTION
    )


def test_reply_expected_is_per_status_packet_owed() -> None:
    def packet(dxl_id: int, inst: int, params: bytes = b"") -> p.Packet:
        return p.Parser().feed(p.build_packet(dxl_id, inst, params))[0]

    assert reply_expected(packet(p.BROADCAST_ID, p.INST_PING), 0)
    assert reply_expected(packet(1, p.INST_READ, b"\x84\x00\x04\x00"), 1)
    assert not reply_expected(packet(1, p.INST_READ, b"\x84\x00\x04\x00"), 0)
    assert reply_expected(packet(p.BROADCAST_ID, p.INST_SYNC_READ, b"\x84\x00\x04\x00\x01"), 1)
    assert not reply_expected(packet(p.BROADCAST_ID, p.INST_READ, b"\x84\x00\x04\x00"), 2)
    assert reply_expected(packet(1, p.INST_WRITE, b"\x41\x00\x01"), 2)
    assert not reply_expected(packet(1, p.INST_WRITE, b"\x41\x00\x01"), 1)
    assert not reply_expected(
        packet(p.BROADCAST_ID, p.INST_SYNC_WRITE, b"\x41\x00\x01\x00\x01\x01"), 2
    )


# -- Protocol 1.0 ------------------------------------------------------------------------

# A small Protocol 1.0 table: ten fields of the AX-12A's (dynamixel/ax_mx.py).
AX_NAMES = (
    "model_number",
    "id",
    "return_delay_time",
    "cw_angle_limit",
    "status_return_level",
    "torque_enable",
    "goal_position",
    "present_position",
    "registered_instruction",
    "lock",
)
AX_FIELDS = tuple(spec for spec in ax_mx.fields(ax_mx.AX_12A) if spec[0] in AX_NAMES)


class Ax(Device):
    """A Protocol 1.0 device with a small AX-like table and settable alarm bits."""

    protocol = 1

    def __init__(self, dxl_id: int, bulk: bool = False) -> None:
        super().__init__(ControlTable(AX_FIELDS, lock="lock"))
        self.table.set("id", dxl_id)
        self.table.set("present_position", 500 + dxl_id)
        self.alarm = 0
        self.bulk = bulk

    @property
    def hardware_error(self) -> int:
        return self.alarm

    def supports(self, instruction: int) -> bool:
        return instruction != p1.INST_BULK_READ or self.bulk


def run1(dispatcher: Dispatcher, dxl_id: int, inst: int, params: bytes = b"") -> list:
    (packet,) = p1.Parser().feed(p1.build_packet(dxl_id, inst, params))
    replies = dispatcher.handle(packet)
    decoded = p1.Parser(status=True).feed(b"".join(r.packet for r in replies))
    assert len(decoded) == len(replies)
    return decoded


@pytest.fixture
def bus1() -> tuple[Dispatcher, dict[int, Ax]]:
    devices = {1: Ax(1), 2: Ax(2, bulk=True), 3: Ax(3, bulk=True)}
    return Dispatcher(devices.values(), protocol=1), devices


def test_protocol_one_ping_read_write(bus1: tuple) -> None:
    dispatcher, devices = bus1
    (pong,) = run1(dispatcher, 2, p1.INST_PING)
    assert (pong.id, pong.error, pong.data) == (2, 0, b"")  # a 1.0 ping carries no data
    (read,) = run1(dispatcher, 3, p1.INST_READ, b"\x24\x02")
    assert p.le_value(read.data, 0, 2) == 503
    assert run1(dispatcher, 1, p1.INST_WRITE, b"\x1e\x00\x02")[0].error == 0
    assert devices[1].table.get("goal_position") == 512
    # the 2.0 error kinds become 1.0's bits
    assert run1(dispatcher, 1, p1.INST_WRITE, b"\x1e\x00\x04")[0].error == p1.ERR_RANGE  # 1024
    assert run1(dispatcher, 1, p1.INST_WRITE, b"\x24\x00\x00")[0].error == p1.ERR_RANGE  # R/O
    assert run1(dispatcher, 1, 0x77)[0].error == p1.ERR_INSTRUCTION
    assert run1(dispatcher, 1, p.INST_REBOOT)[0].error == p1.ERR_INSTRUCTION  # no REBOOT
    assert run1(dispatcher, 1, p1.INST_ACTION)[0].error == p1.ERR_INSTRUCTION  # nothing held


def test_protocol_one_alarm_bits_ride_on_every_status(bus1: tuple) -> None:
    dispatcher, devices = bus1
    devices[2].alarm = p1.ERR_OVERLOAD | p1.ERR_OVERHEATING
    assert run1(dispatcher, 2, p1.INST_PING)[0].error == 0x24  # the e-manual's example byte
    assert run1(dispatcher, 2, p1.INST_WRITE, b"\x1e\x00\x04")[0].error == 0x24 | p1.ERR_RANGE


def test_protocol_one_sync_write_and_bulk_read(bus1: tuple) -> None:
    dispatcher, devices = bus1
    params = b"\x1e\x02" + b"\x01\x10\x00" + b"\x03\x20\x02"
    assert run1(dispatcher, p1.BROADCAST_ID, p1.INST_SYNC_WRITE, params) == []
    assert [devices[i].table.get("goal_position") for i in (1, 2, 3)] == [0x10, 0, 0x220]
    # BULK_READ: 0x00, then (length, ID, address); only devices that support it answer
    bulk = b"\x00" + b"\x02\x03\x24" + b"\x02\x01\x24" + b"\x01\x02\x03"
    replies = run1(dispatcher, p1.BROADCAST_ID, p1.INST_BULK_READ, bulk)
    assert [(r.id, r.data) for r in replies] == [(3, p.le_bytes(503, 2)), (2, b"\x02")]
    assert run1(dispatcher, p1.BROADCAST_ID, p1.INST_BULK_READ, b"\x01\x02\x03\x24") == []


def test_protocol_one_reg_write_action_and_lock(bus1: tuple) -> None:
    dispatcher, devices = bus1
    assert run1(dispatcher, 1, p1.INST_REG_WRITE, b"\x1e\xf4\x01")[0].error == 0
    assert devices[1].table.get("registered_instruction") == 1
    run1(dispatcher, p1.BROADCAST_ID, p1.INST_ACTION)
    assert devices[1].table.get("goal_position") == 500
    assert run1(dispatcher, 1, p1.INST_WRITE, b"\x18\x01")[0].error == 0  # torque on
    assert run1(dispatcher, 1, p1.INST_WRITE, b"\x05\x00")[0].error == 0  # EEPROM still open
    run1(dispatcher, 1, p1.INST_WRITE, b"\x2f\x01")  # Lock
    assert run1(dispatcher, 1, p1.INST_WRITE, b"\x05\x10")[0].error == p1.ERR_RANGE


def test_protocol_one_factory_reset_resets_everything(bus1: tuple) -> None:
    dispatcher, devices = bus1
    run1(dispatcher, 3, p1.INST_WRITE, b"\x05\x00")
    (reply,) = run1(dispatcher, 3, p1.INST_FACTORY_RESET)
    assert reply.id == 3 and devices[3].id == 1  # ID back to 1 (1.0 has no keep-ID option)
    assert devices[3].table.get("return_delay_time") == 250


def test_one_wire_runs_one_protocol() -> None:
    with pytest.raises(ValueError, match="one wire runs one protocol"):
        Dispatcher([Recorder(1), Ax(2)])
    with pytest.raises(ValueError, match="protocol must be 1 or 2"):
        Dispatcher(protocol=3)
