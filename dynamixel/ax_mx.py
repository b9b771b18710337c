"""The control tables of the AX-12A, AX-18A and MX-28 in Protocol 1.0, as data.

Sources: ROBOTIS e-manual, AX-12A (https://emanual.robotis.com/docs/en/dxl/ax/ax-12a/),
AX-18A (.../dxl/ax/ax-18a/) and MX-28 (.../dxl/mx/mx-28/, the Protocol 1.0 table; the MX-28
in 2.0 is model 30 with an X-like table), markdown sources docs/en/dxl/ax/*.md and
docs/en/dxl/mx/mx-28.md in github.com/ROBOTIS-GIT/emanual, with the ranges of the
"Control Table Description" includes (_includes/en/dxl/control_table_*.md). The pages
give no range column; where the description gives none either, the range below is the
field's raw width, marked "assumed".

Field tuples as :mod:`dynamixel.control_table` takes them. These models have no Hardware
Error Status register: their errors ride on every status packet (Protocol 1.0's error
byte). Lock(47) = 1 locks the EEPROM area (until power-off); Torque Enable does not.
Alarm Shutdown(18): on an enabled error the motor output drops to 0 by Torque Limit(34)
being reset to 0.

Positions: AX 0..1023 ticks over 300 degrees (0.29 deg a tick); MX-28 0..4095 over 360.
Moving Speed(32): AX 0.111 rev/min a count, MX 0.114 (0 = as fast as it goes, without
speed control); Present Speed(38) and Present Load(40) carry the direction in bit 10
(0..1023 counter-clockwise, 1024..2047 clockwise). Both CW and CCW Angle Limit 0 is wheel
mode. Baud Rate(4) ``v`` runs at ``2,000,000 / (v + 1)`` bps (1 = 1 Mbps; the MX-28 adds
250, 251, 252 = 2.25, 2.5, 3 Mbps); a servo hears a line within 3 % of its rate.

``fields(model_number) -> tuple``, ``baud_rate(value, model_number) -> int``,
``baud_value(bps, model_number) -> int``.
"""

LOCK = "lock"
BAUD_TOLERANCE = 0.03
"""A UART hears a line whose rate is within 3 % of its own (e-manual, Baud Rate)."""

TICKS_AX = 1024
RANGE_DEG_AX = 300.0
TICKS_MX = 4096
SPEED_UNIT_RPM_AX = 0.111
SPEED_UNIT_RPM_MX = 0.114
GOAL_ACCELERATION_UNIT_DEG_S2 = 8.583
"""MX-28 Goal Acceleration(73): 8.583 deg/s^2 a count (0 = no acceleration control)."""

AX_12A = 12
AX_18A = 18
MX_28 = 29


def _common(
    model_number: int, top: int, baud: int, temperature: int, max_voltage: int, punch: int
) -> tuple:
    """The fields AX and MX share; ``top`` is the highest position tick."""
    return (
        # EEPROM area
        ("model_number", 0, 2, "R", "EEPROM", model_number, None, None, False),
        ("firmware_version", 2, 1, "R", "EEPROM", 0, None, None, False),
        ("id", 3, 1, "RW", "EEPROM", 1, 0, 253, False),
        ("baud_rate", 4, 1, "RW", "EEPROM", baud, 0, 254, False),
        ("return_delay_time", 5, 1, "RW", "EEPROM", 250, 0, 254, False),
        ("cw_angle_limit", 6, 2, "RW", "EEPROM", 0, 0, top, False),
        ("ccw_angle_limit", 8, 2, "RW", "EEPROM", top, 0, top, False),
        ("temperature_limit", 11, 1, "RW", "EEPROM", temperature, 0, 99, False),  # assumed
        ("min_voltage_limit", 12, 1, "RW", "EEPROM", 60, 50, 250, False),
        ("max_voltage_limit", 13, 1, "RW", "EEPROM", max_voltage, 50, 250, False),
        ("max_torque", 14, 2, "RW", "EEPROM", 1023, 0, 1023, False),
        ("status_return_level", 16, 1, "RW", "EEPROM", 2, 0, 2, False),
        ("alarm_led", 17, 1, "RW", "EEPROM", 36, 0, 127, False),
        ("shutdown", 18, 1, "RW", "EEPROM", 36, 0, 127, False),
        # RAM area
        ("torque_enable", 24, 1, "RW", "RAM", 0, 0, 1, False),
        ("led", 25, 1, "RW", "RAM", 0, 0, 1, False),
        ("goal_position", 30, 2, "RW", "RAM", 0, 0, top, False),
        ("moving_speed", 32, 2, "RW", "RAM", 0, 0, 2047, False),
        ("torque_limit", 34, 2, "RW", "RAM", "max_torque", 0, 1023, False),
        ("present_position", 36, 2, "R", "RAM", 0, None, None, False),
        ("present_speed", 38, 2, "R", "RAM", 0, None, None, False),
        ("present_load", 40, 2, "R", "RAM", 0, None, None, False),
        ("present_voltage", 42, 1, "R", "RAM", 0, None, None, False),
        ("present_temperature", 43, 1, "R", "RAM", 0, None, None, False),
        ("registered_instruction", 44, 1, "R", "RAM", 0, None, None, False),
        ("moving", 46, 1, "R", "RAM", 0, None, None, False),
        ("lock", 47, 1, "RW", "RAM", 0, 0, 1, False),
        ("punch", 48, 2, "RW", "RAM", punch, 0, 1023, False),
    )


_AX_ONLY = (
    ("cw_compliance_margin", 26, 1, "RW", "RAM", 1, 0, 255, False),
    ("ccw_compliance_margin", 27, 1, "RW", "RAM", 1, 0, 255, False),
    ("cw_compliance_slope", 28, 1, "RW", "RAM", 32, 0, 254, False),
    ("ccw_compliance_slope", 29, 1, "RW", "RAM", 32, 0, 254, False),
)

_MX_ONLY = (
    ("multi_turn_offset", 20, 2, "RW", "EEPROM", 0, -24576, 24576, True),
    ("resolution_divider", 22, 1, "RW", "EEPROM", 1, 1, 4, False),
    ("d_gain", 26, 1, "RW", "RAM", 0, 0, 254, False),
    ("i_gain", 27, 1, "RW", "RAM", 0, 0, 254, False),
    ("p_gain", 28, 1, "RW", "RAM", 32, 0, 254, False),
    ("realtime_tick", 50, 2, "R", "RAM", 0, None, None, False),
    ("goal_acceleration", 73, 1, "RW", "RAM", 0, 0, 254, False),
)


def fields(model_number: int) -> tuple:
    """The Protocol 1.0 control table of an AX-12A (12), AX-18A (18) or MX-28 (29)."""
    if model_number in (AX_12A, AX_18A):
        return _common(model_number, TICKS_AX - 1, 1, 70, 140, 32) + _AX_ONLY
    if model_number == MX_28:
        return _common(model_number, TICKS_MX - 1, 34, 80, 160, 0) + _MX_ONLY
    raise KeyError("no Protocol 1.0 table for model number %r" % (model_number,))


def baud_rate(value: int, model_number: int) -> int:
    """Bits per second of Baud Rate(4) value ``value`` (0 if the model has no such rate)."""
    if model_number == MX_28 and value in (250, 251, 252):
        return (2250000, 2500000, 3000000)[value - 250]
    if 0 <= value <= 249 or (value <= 254 and model_number != MX_28):
        return 2000000 // (value + 1)
    return 0


def baud_value(bps: int, model_number: int) -> int:
    """The Baud Rate(4) value whose rate is nearest ``bps``; ValueError if none within 3 %."""
    best = None
    best_error = 1.0
    for value in range(0, 255):
        rate = baud_rate(value, model_number)
        if rate:
            error = abs(rate - bps) / bps
            if error < best_error:
                best, best_error = value, error
    if best is None or best_error > BAUD_TOLERANCE:
        raise ValueError("no Baud Rate value runs within 3 %% of %r bps" % (bps,))
    return best
