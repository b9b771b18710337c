"""The instruction dispatcher: every Protocol 2.0 instruction, broadcast and error rules."""

from __future__ import annotations

import pytest

from dynamixel import protocol2 as p
from dynamixel.control_table import ControlTable
from dynamixel.dispatch import Device, Dispatcher

FIELDS = (
    ("model_number", 0, 2, "R", "EEPROM", 1020, None, None, False),
    ("firmware_version", 6, 1, "R", "EEPROM", 46, None, None, False),
    ("id", 7, 1, "RW", "EEPROM", 1, 0, 252, False),
    ("baud_rate", 8, 1, "RW", "EEPROM", 1, 0, 7, False),
    ("return_delay_time", 9, 1, "RW", "EEPROM", 250, 0, 254, False),
    ("torque_enable", 64, 1, "RW", "RAM", 0, 0, 1, False),
    ("led", 65, 1, "RW", "RAM", 0, 0, 1, False),
    ("status_return_level", 68, 1, "RW", "RAM", 2, 0, 2, False),
    ("registered_instruction", 69, 1, "R", "RAM", 0, None, None, False),
    ("hardware_error_status", 70, 1, "R", "RAM", 0, None, None, False),
    ("goal_position", 116, 4, "RW", "RAM", 0, 0, 4095, True),
    ("present_position", 132, 4, "R", "RAM", 0, None, None, True),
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
