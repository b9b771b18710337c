"""The simulated models carry the e-manual's tables (from ``dynamixel``) and physical figures."""

from __future__ import annotations

import pytest

from dynamixel import protocol2 as p
from sim.models import MODELS, get_model, model_names

X_MODELS = [m for m in MODELS if m.protocol == 2]
P1_MODELS = [m for m in MODELS if m.protocol == 1]

# (name, address, size, access, area, signed) straight from the three X-series e-manual pages.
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
    ("indirect_address_1", 168, 2, "RW", "RAM", False),
]


@pytest.mark.parametrize("model", X_MODELS, ids=lambda m: m.name)
@pytest.mark.parametrize(("name", "address", "size", "access", "area", "signed"), X_SERIES)
def test_shared_layout(
    model: object, name: str, address: int, size: int, access: str, area: str, signed: bool
) -> None:
    f = get_model(model).new_table().field(name)  # type: ignore[arg-type]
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
    table = model.new_table()
    assert model.model_number == number
    assert table.get("model_number") == number
    assert table.field(load_field).address == 126 and table.field(load_field).signed
    assert table.get("temperature_limit") == temperature_limit
    assert table.get("velocity_limit") == velocity_limit
    assert table.get("return_delay_time") == 250  # 500 us factory default


def test_current_limit_only_on_current_models() -> None:
    assert not get_model("XL430").new_table().has("current_limit")
    assert get_model("XM430").new_table().get("current_limit") == 1193
    assert get_model("XL330").new_table().get("current_limit") == 1750


def test_baud_tables() -> None:
    assert get_model("XL430").baud_register(1_000_000) == 3
    assert get_model("XL430").baud_register(4_500_000) == 7
    with pytest.raises(ValueError, match="4500000"):
        get_model("XL330").baud_register(4_500_000)
    # Protocol 1.0: 2 Mbps / (value + 1); 57600 bps reaches the MX-28's factory 34 (57142)
    assert get_model("AX-12A").baud_register(1_000_000) == 1
    assert get_model("MX-28").baud_register(57600) == 34
    assert get_model("MX-28").hears(34, 57600) and not get_model("MX-28").hears(34, 115200)
    assert not get_model("XL430").hears(1, 57142)  # the X series' rates are exact
    with pytest.raises(ValueError, match="2000000/\\(n\\+1\\)"):
        get_model("AX-12A").baud_register(4_000_000)


def test_lookup_by_alias_number_and_case() -> None:
    assert get_model("xm430").name == "XM430-W350-T"
    assert get_model("1200").name == "XL330-M288-T"
    assert get_model(1060).name == "XL430-W250-T"
    assert get_model("ax12").name == "AX-12A"
    assert get_model(18).name == "AX-18A"
    assert get_model("mx-28at").name == "MX-28"
    assert model_names() == (
        "XL430-W250-T",
        "XM430-W350-T",
        "XL330-M288-T",
        "AX-12A",
        "AX-18A",
        "MX-28",
    )


def test_unknown_model_names_the_known_ones() -> None:
    with pytest.raises(ValueError, match="XL430-W250-T.*AX-12A.*MX-28"):
        get_model("RX-64")


@pytest.mark.parametrize("model", P1_MODELS, ids=lambda m: m.name)
def test_protocol_one_models(model: object) -> None:
    m = get_model(model)  # type: ignore[arg-type]
    table = m.new_table()
    # e-manual: Goal Position(30), Moving Speed(32), Present Position(36), Lock(47)
    assert [table.field(n).address for n in ("goal_position", "moving_speed")] == [30, 32]
    assert table.field("present_position").address == 36 and table.field("lock").address == 47
    assert m.protocol == 1
    if m.name.startswith("AX"):
        # 1024 ticks over 300 degrees: 0.29 degrees a tick, 1228.8 ticks a turn
        assert table.field("goal_position").high == 1023
        assert 360.0 / m.ticks_per_rev == pytest.approx(0.293, abs=0.001)
        assert m.velocity_unit_rpm == 0.111
    else:
        assert table.field("goal_position").high == 4095 and m.ticks_per_rev == 4096


def test_indirect_registers_are_real_now() -> None:
    table = get_model("XM430").new_table()
    assert table.write(168, b"\x84\x00") == p.ERR_NONE  # Indirect Address 1 -> 132
    assert table.write(168, b"\x3f\x00") == p.ERR_DATA_RANGE  # below 64: EEPROM, refused
    xl330 = get_model("XL330").new_table()
    assert xl330.field("indirect_data_1").address == 208  # the XL330's block is elsewhere
    assert xl330.field("indirect_address_20").high == 227
