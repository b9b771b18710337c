"""The control tables as data: one X-series table, AX/MX in Protocol 1.0, the model numbers.

Addresses and values are the e-manual's (see each table module's sources). Portable: runs
under MicroPython too, where the firmware's node table is built from the same data.
"""

from __future__ import annotations

import pytest

from dynamixel import ax_mx, models, x_series
from dynamixel.control_table import ControlTable

X_NUMBERS = (1060, 1020, 1030, 1200, 1190)


@pytest.mark.parametrize("number", X_NUMBERS)
def test_every_x_model_builds_a_table(number: int) -> None:
    table = ControlTable(x_series.fields(number), indirect=x_series.indirect(number))
    assert table.get("model_number") == number
    assert table.field("goal_position").address == 116
    assert table.field("present_position").address == 132
    # register 126 is Present Load on the XL430, Present Current on the others
    load = "present_load" if number == 1060 else "present_current"
    assert table.field(load).address == 126


def test_indirect_blocks_are_the_emanuals() -> None:
    # X430: Indirect Address 1..28 at 168..222 pointing at 224..251, 29..56 at 578..632
    xl430 = ControlTable(x_series.fields(1060), indirect=x_series.indirect(1060))
    assert xl430.get("indirect_address_1") == 224 and xl430.get("indirect_address_28") == 251
    assert xl430.field("indirect_address_29").address == 578
    assert xl430.get("indirect_address_56") == 661 and xl430.size == 662
    # XL330: 20 of them, data at 208..227
    xl330 = ControlTable(x_series.fields(1200), indirect=x_series.indirect(1200))
    assert xl330.get("indirect_address_20") == 227 and not xl330.has("indirect_address_21")


def test_model_differences() -> None:
    assert ControlTable(x_series.fields(1020)).get("velocity_limit") == 200
    assert ControlTable(x_series.fields(1030)).get("velocity_limit") == 330  # the W210
    assert ControlTable(x_series.fields(1200)).get("shutdown") == 53
    assert sorted(x_series.baud_rates(1200)) == [0, 1, 2, 3, 4, 5, 6]  # no 4.5 Mbps
    assert x_series.baud_rates(1060)[7] == 4500000


@pytest.mark.parametrize(
    ("number", "top", "baud", "speed_field"),
    [
        (12, 1023, 1, "cw_compliance_slope"),
        (18, 1023, 1, "cw_compliance_slope"),
        (29, 4095, 34, "p_gain"),
    ],
)
def test_protocol_one_tables(number: int, top: int, baud: int, speed_field: str) -> None:
    table = ControlTable(ax_mx.fields(number), lock=ax_mx.LOCK)
    assert table.get("model_number") == number
    assert table.get("ccw_angle_limit") == top and table.field("goal_position").high == top
    assert table.get("baud_rate") == baud
    assert table.get("torque_limit") == table.get("max_torque") == 1023
    # e-manual addresses: ID(3), Baud Rate(4), Return Delay Time(5), Status Return Level(16),
    # Torque Enable(24), Goal Position(30), Moving Speed(32), Present Position(36), Lock(47)
    expect = {
        "id": 3,
        "baud_rate": 4,
        "return_delay_time": 5,
        "cw_angle_limit": 6,
        "ccw_angle_limit": 8,
        "status_return_level": 16,
        "shutdown": 18,
        "torque_enable": 24,
        "goal_position": 30,
        "moving_speed": 32,
        "torque_limit": 34,
        "present_position": 36,
        "present_speed": 38,
        "present_load": 40,
        "present_temperature": 43,
        "moving": 46,
        "lock": 47,
    }
    assert {name: table.field(name).address for name in expect} == expect
    assert table.field(speed_field).address in (26, 28)


def test_protocol_one_baud_rates() -> None:
    assert ax_mx.baud_rate(1, 12) == 1000000  # 2 Mbps / (1 + 1)
    assert ax_mx.baud_rate(34, 29) == 57142  # the MX-28's factory rate
    assert ax_mx.baud_rate(252, 29) == 3000000 and ax_mx.baud_rate(252, 12) == 7905
    assert ax_mx.baud_value(57600, 29) == 34  # within 3 %
    assert ax_mx.baud_value(1000000, 12) == 1
    with pytest.raises(ValueError, match="3 %"):
        ax_mx.baud_value(4000000, 12)
    with pytest.raises(KeyError, match="1.0 table"):
        ax_mx.fields(1060)


def test_the_model_registry() -> None:
    assert models.find("ax-12a")[1:] == (12, 1, "ax")
    assert models.find(1200)[0] == "XL330-M288-T"
    assert models.find(29, protocol=2) is None and models.find(29, protocol=1)[0] == "MX-28"
    assert models.name_of(30001) == "TH-PWM-NODE"
    assert models.name_of(4242) == "unknown (4242)"
    assert models.table_options("AX-18A")["lock"] == "lock"
    assert models.table_options("XL430-W250-T")["indirect"] == x_series.X430_INDIRECT
    with pytest.raises(KeyError, match="builds its table per device"):
        models.fields("TH-PWM-NODE")
    numbers = [row[1] for row in models.MODELS]
    assert len(numbers) == len(set(numbers))


def test_the_x_series_table_is_the_one_copy() -> None:
    # The node's table takes its geometry from the X-series table: the same address,
    # size, access, area and signedness for every field the two share.
    from firmware_proto import node_table
    from firmware_proto.calibration import Calibration

    common = {spec[0]: spec for spec in x_series.COMMON}
    for spec in node_table.channel_fields(Calibration(), 4):
        if spec[0] in common:
            assert spec[:5] == common[spec[0]][:5] and spec[8] == common[spec[0]][8], spec[0]
