"""The table-driven register file: reads, checked writes, Protocol 2.0 error codes."""
# ruff: noqa: RUF005 - MicroPython runs this module too: no star-unpacking in displays

from __future__ import annotations

import pytest

from dynamixel import protocol2 as p
from dynamixel import x_series
from dynamixel.control_table import ControlTable

# A small table: twelve fields of the X-series table (dynamixel/x_series.py), Model 1060.
NAMES = (
    "model_number",
    "id",
    "baud_rate",
    "homing_offset",
    "velocity_limit",
    "torque_enable",
    "led",
    "status_return_level",
    "goal_velocity",
    "profile_velocity",
    "goal_position",
    "present_position",
)
FIELDS = tuple(
    x_series.spec(name)[:5] + (1060,) + x_series.spec(name)[6:]
    if name == "model_number"
    else x_series.spec(name)
    for name in NAMES
)


@pytest.fixture
def table() -> ControlTable:
    return ControlTable(FIELDS)


def test_initial_values_and_size(table: ControlTable) -> None:
    assert table.size == 136
    assert table.get("model_number") == 1060
    assert table.read(0, 2) == (p.ERR_NONE, b"\x24\x04")  # 1060 little-endian
    assert table.get("velocity_limit") == 265


def test_signed_values_round_trip(table: ControlTable) -> None:
    table.set("present_position", -12345)
    assert table.get("present_position") == -12345
    assert table.read(132, 4) == (p.ERR_NONE, p.le_bytes(-12345, 4))


def test_reserved_bytes_read_as_zero_and_the_end_is_an_access_error(table: ControlTable) -> None:
    error, data = table.read(64, 5)  # torque, led, two reserved bytes, status return level
    assert error == p.ERR_NONE
    assert data == b"\x00\x00\x00\x00\x02"
    assert table.read(130, 10)[0] == p.ERR_ACCESS
    assert table.read(0, 0)[0] == p.ERR_DATA_LENGTH


def test_write_spanning_fields_is_stored(table: ControlTable) -> None:
    data = p.le_bytes(300, 4) + p.le_bytes(2100, 4)  # profile velocity + goal position
    assert table.write(112, data) == p.ERR_NONE
    assert table.get("profile_velocity") == 300
    assert table.get("goal_position") == 2100
    assert [f.name for f in table.fields_in(112, 8)] == ["profile_velocity", "goal_position"]


def test_read_only_is_an_access_error(table: ControlTable) -> None:
    assert table.write(132, p.le_bytes(5, 4)) == p.ERR_ACCESS
    assert table.write(0, b"\x00\x00") == p.ERR_ACCESS
    assert table.get("present_position") == 0


def test_no_field_in_span_is_an_access_error(table: ControlTable) -> None:
    assert table.write(66, b"\x01\x01") == p.ERR_ACCESS
    assert table.write(200, b"\x01") == p.ERR_ACCESS


def test_partial_field_is_a_data_length_error(table: ControlTable) -> None:
    assert table.write(116, b"\x00\x08") == p.ERR_DATA_LENGTH  # 2 of goal position's 4 bytes
    assert table.write(118, b"\x00\x08\x00\x00") == p.ERR_DATA_LENGTH
    assert table.write(64, b"") == p.ERR_DATA_LENGTH


def test_out_of_range_is_a_data_range_error_and_changes_nothing(table: ControlTable) -> None:
    assert table.write(7, b"\xfd") == p.ERR_DATA_RANGE  # ID 253
    assert table.get("id") == 1
    # an atomic write: the first field is fine, the second is out of range -> nothing stored
    assert table.write(64, b"\x01\x07") == p.ERR_DATA_RANGE
    assert table.get("torque_enable") == 0
    assert table.write(20, p.le_bytes(-1_044_480, 4)) == p.ERR_DATA_RANGE
    assert table.write(20, p.le_bytes(-1_044_479, 4)) == p.ERR_NONE
    assert table.get("homing_offset") == -1_044_479


def test_range_relative_to_another_field(table: ControlTable) -> None:
    assert table.write(104, p.le_bytes(-265, 4)) == p.ERR_NONE
    assert table.write(104, p.le_bytes(-266, 4)) == p.ERR_DATA_RANGE
    assert table.write(44, p.le_bytes(100, 4)) == p.ERR_NONE
    assert table.write(104, p.le_bytes(101, 4)) == p.ERR_DATA_RANGE


def test_eeprom_is_locked_while_torque_is_on(table: ControlTable) -> None:
    assert table.write(64, b"\x01") == p.ERR_NONE
    assert table.torque_locked()
    assert table.write(7, b"\x05") == p.ERR_ACCESS
    assert table.write(44, p.le_bytes(100, 4)) == p.ERR_ACCESS
    assert table.write(65, b"\x01") == p.ERR_NONE  # RAM stays writable
    assert table.write(64, b"\x00") == p.ERR_NONE
    assert table.write(7, b"\x05") == p.ERR_NONE
    assert table.get("id") == 5


def test_check_does_not_store(table: ControlTable) -> None:
    assert table.check(65, b"\x01") == p.ERR_NONE
    assert table.get("led") == 0


def test_factory_reset_options(table: ControlTable) -> None:
    table.write(7, b"\x09")
    table.write(8, b"\x03")
    table.write(65, b"\x01")
    table.reset(keep_id=True, keep_baud=True)
    assert (table.get("id"), table.get("baud_rate"), table.get("led")) == (9, 3, 0)
    table.reset(keep_id=True)
    assert (table.get("id"), table.get("baud_rate")) == (9, 1)
    table.reset()
    assert table.get("id") == 1


def test_reset_ram_keeps_eeprom(table: ControlTable) -> None:
    table.write(7, b"\x09")
    table.write(65, b"\x01")
    table.reset_ram()
    assert (table.get("id"), table.get("led")) == (9, 0)


def test_bad_specs_are_refused() -> None:
    with pytest.raises(ValueError, match="overlaps"):
        ControlTable(
            [
                ("a", 0, 2, "R", "RAM", 0, None, None, False),
                ("b", 1, 1, "R", "RAM", 0, None, None, False),
            ]
        )
    with pytest.raises(ValueError, match="size"):
        ControlTable([("a", 0, 3, "R", "RAM", 0, None, None, False)])
    with pytest.raises(ValueError, match="access"):
        ControlTable([("a", 0, 1, "W", "RAM", 0, None, None, False)])
    with pytest.raises(KeyError, match="nope"):
        ControlTable(FIELDS).get("nope")


def test_plan_lists_every_field_reached_with_its_value(table: ControlTable) -> None:
    data = p.le_bytes(300, 4) + p.le_bytes(-2100, 4)
    error, writes = table.plan(112, data)
    assert error == p.ERR_NONE
    assert [(f.name, value) for f, value in writes] == [
        ("profile_velocity", 300),
        ("goal_position", -2100),
    ]
    assert table.get("goal_position") == 0  # planned, not stored
    assert [f.name for f in table.apply(writes)] == ["profile_velocity", "goal_position"]
    assert table.get("goal_position") == -2100


def test_a_lock_field_other_than_torque() -> None:
    # Protocol 1.0's AX/MX: Lock(47) locks the EEPROM area, Torque Enable does not.
    fields = (
        ("id", 3, 1, "RW", "EEPROM", 1, 0, 253, False),
        ("torque_enable", 24, 1, "RW", "RAM", 0, 0, 1, False),
        ("lock", 47, 1, "RW", "RAM", 0, 0, 1, False),
    )
    ax = ControlTable(fields, lock="lock")
    assert ax.write(24, b"\x01") == p.ERR_NONE
    assert ax.write(3, b"\x05") == p.ERR_NONE  # torque on, EEPROM still writable
    assert ax.write(47, b"\x01") == p.ERR_NONE
    assert ax.write(3, b"\x06") == p.ERR_ACCESS
    assert ControlTable(fields, lock=None).torque_locked() is False


# Indirect Address n at 168 + 2(n-1), Indirect Data n at 224 + n - 1, as on the X430.
# (Concatenated, not star-unpacked: MicroPython runs this module too.)
INDIRECT = (
    FIELDS
    + tuple(
        (f"indirect_address_{n + 1}", 168 + 2 * n, 2, "RW", "RAM", 224 + n, 64, 229, False)
        for n in range(6)
    )
    + tuple((f"indirect_data_{n + 1}", 224 + n, 1, "RW", "RAM", 0, 0, 255, False) for n in range(6))
)


@pytest.fixture
def indirect() -> ControlTable:
    return ControlTable(INDIRECT, indirect=((168, 224, 6),))


def _point(table: ControlTable, first: int, addresses: list[int]) -> None:
    for n, address in enumerate(addresses):
        assert table.write(168 + 2 * (first + n - 1), p.le_bytes(address, 2)) == p.ERR_NONE


def test_indirect_data_reads_the_addresses_it_points_at(indirect: ControlTable) -> None:
    # e-manual: Indirect Address 1..4 = 132..135 (Present Position), 5 = 64 (Torque Enable)
    _point(indirect, 1, [132, 133, 134, 135, 64])
    indirect.set("present_position", -5000)
    indirect.set("torque_enable", 1)
    assert indirect.read(224, 5) == (p.ERR_NONE, p.le_bytes(-5000, 4) + b"\x01")
    # a read spanning a plain byte and Indirect Data: each byte from where it lives
    assert indirect.read(223, 3)[1] == b"\x00" + p.le_bytes(-5000, 4)[:2]


def test_indirect_writes_inherit_the_target_fields_rules(indirect: ControlTable) -> None:
    _point(indirect, 1, [116, 117, 118, 119, 65, 132])  # goal position, LED, present pos.
    error, writes = indirect.plan(224, p.le_bytes(1024, 4))
    assert error == p.ERR_NONE and [(f.name, v) for f, v in writes] == [("goal_position", 1024)]
    assert indirect.write(224, p.le_bytes(1024, 4) + b"\x01") == p.ERR_NONE
    assert (indirect.get("goal_position"), indirect.get("led")) == (1024, 1)
    assert indirect.get("indirect_data_1") == 0  # the data bytes stay untouched
    assert indirect.write(224, p.le_bytes(7, 2)) == p.ERR_DATA_LENGTH  # half a goal position
    assert indirect.write(228, b"\x02") == p.ERR_DATA_RANGE  # LED is 0..1
    assert indirect.write(229, b"\x01") == p.ERR_DATA_LENGTH  # 1 of present position's 4
    _point(indirect, 1, [132, 133, 134, 135])
    assert indirect.write(224, p.le_bytes(9, 4)) == p.ERR_ACCESS  # present position: read-only


def test_indirect_data_of_a_reserved_byte_is_an_access_error(indirect: ControlTable) -> None:
    _point(indirect, 1, [66])  # nothing lives at 66
    assert indirect.write(224, b"\x01") == p.ERR_ACCESS
    assert indirect.read(224, 1) == (p.ERR_NONE, b"\x00")


def test_factory_pointers_make_indirect_data_plain_storage(indirect: ControlTable) -> None:
    assert indirect.get("indirect_address_1") == 224  # points at itself
    assert indirect.write(224, b"\x2a\x2b") == p.ERR_NONE
    assert indirect.read(224, 2) == (p.ERR_NONE, b"\x2a\x2b")
    assert indirect.get("indirect_data_2") == 0x2B


def test_indirect_address_range_keeps_out_the_eeprom(indirect: ControlTable) -> None:
    assert indirect.write(168, p.le_bytes(7, 2)) == p.ERR_DATA_RANGE  # ID(7): EEPROM
    assert indirect.write(168, p.le_bytes(64, 2)) == p.ERR_NONE


def test_an_indirect_block_needs_its_fields() -> None:
    with pytest.raises(ValueError, match="indirect block"):
        ControlTable(FIELDS, indirect=((168, 224, 2),))
