"""The control tables are the e-manual's: model numbers, addresses, sizes, signedness, areas."""

from __future__ import annotations

import pytest

from firmware_proto import protocol as p
from firmware_proto.control_table import ControlTable
from sim.models import MODELS, get_model, model_names

# (name, address, size, access, area, signed) straight from the three e-manual pages.
X_SERIES = [
    ("model_number", 0, 2, "R", "EEPROM", False),
    ("id", 7, 1, "RW", "EEPROM", False),
    ("baud_rate", 8, 1, "RW", "EEPROM", False),
    ("return_delay_time", 9, 1, "RW", "EEPROM", False),
    ("operating_mode", 11, 1, "RW", "EEPROM", False),
    ("homing_offset", 20, 4, "RW", "EEPROM", True),
    ("max_position_limit", 48, 4, "RW", "EEPROM", False),
    ("min_position_limit", 52, 4, "RW", "EEPROM", False),
    ("torque_enable", 64, 1, "RW", "RAM", False),
    ("led", 65, 1, "RW", "RAM", False),
    ("status_return_level", 68, 1, "RW", "RAM", False),
    ("hardware_error_status", 70, 1, "R", "RAM", False),
    ("goal_velocity", 104, 4, "RW", "RAM", True),
    ("profile_acceleration", 108, 4, "RW", "RAM", False),
    ("profile_velocity", 112, 4, "RW", "RAM", False),
    ("goal_position", 116, 4, "RW", "RAM", True),
    ("moving", 122, 1, "R", "RAM", False),
    ("present_velocity", 128, 4, "R", "RAM", True),
    ("present_position", 132, 4, "R", "RAM", True),
    ("present_temperature", 146, 1, "R", "RAM", False),
]


@pytest.mark.parametrize("model", MODELS, ids=lambda m: m.name)
@pytest.mark.parametrize(("name", "address", "size", "access", "area", "signed"), X_SERIES)
def test_shared_layout(
    model: object, name: str, address: int, size: int, access: str, area: str, signed: bool
) -> None:
    table = ControlTable(get_model(model).fields)  # type: ignore[arg-type]
    f = table.field(name)
    assert (f.address, f.size, f.access, f.eeprom, f.signed) == (
        address,
        size,
        access,
        area == "EEPROM",
        signed,
    )


@pytest.mark.parametrize(
    ("name", "number", "load_field", "temperature_limit", "velocity_limit"),
    [
        ("XL430-W250-T", 1060, "present_load", 72, 265),
        ("XM430-W350-T", 1020, "present_current", 80, 200),
        ("XL330-M288-T", 1200, "present_current", 70, 445),
    ],
)
def test_model_specifics(
    name: str, number: int, load_field: str, temperature_limit: int, velocity_limit: int
) -> None:
    model = get_model(name)
    table = ControlTable(model.fields)
    assert model.model_number == number
    assert table.get("model_number") == number
    assert table.field(load_field).address == 126 and table.field(load_field).signed
    assert table.get("temperature_limit") == temperature_limit
    assert table.get("velocity_limit") == velocity_limit
    assert table.get("return_delay_time") == 250  # 500 us factory default


def test_current_limit_only_on_current_models() -> None:
    assert not ControlTable(get_model("XL430").fields).has("current_limit")
    assert ControlTable(get_model("XM430").fields).get("current_limit") == 1193
    assert ControlTable(get_model("XL330").fields).get("current_limit") == 1750


def test_baud_tables() -> None:
    assert get_model("XL430").baud_register(1_000_000) == 3
    assert get_model("XL430").baud_register(4_500_000) == 7
    with pytest.raises(ValueError, match="4500000"):
        get_model("XL330").baud_register(4_500_000)


def test_lookup_by_alias_number_and_case() -> None:
    assert get_model("xm430").name == "XM430-W350-T"
    assert get_model("1200").name == "XL330-M288-T"
    assert get_model(1060).name == "XL430-W250-T"
    assert model_names() == ("XL430-W250-T", "XM430-W350-T", "XL330-M288-T")


def test_unknown_model_names_the_known_ones() -> None:
    with pytest.raises(ValueError, match="XL430-W250-T.*XM430-W350-T"):
        get_model("AX-12A")


def test_indirect_registers_are_not_pretended() -> None:
    table = ControlTable(get_model("XM430").fields)
    assert table.write(168, b"\x84\x00") == p.ERR_ACCESS  # not simulated, so not faked
