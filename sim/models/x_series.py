"""The control table layout shared by the ROBOTIS X series (Protocol 2.0), as data.

Source: ROBOTIS e-manual, "Control Table of EEPROM Area" / "Control Table of RAM Area" of
the XL430-W250-T, XM430-W350-T and XL330-M288-T pages (emanual.robotis.com/docs/en/dxl/x/,
markdown sources in github.com/ROBOTIS-GIT/emanual, docs/en/dxl/x/*.md). Every address,
size, access, area and signedness below is the same on those three models; the values that
differ (initial value and range) are given per model in the model modules, which also add
the fields only some models have (Current Limit, Present Load vs Present Current, ...).

Field tuples are ``(name, address, size, access, area, initial, low, high, signed)``, the
format of :mod:`firmware_proto.control_table`. ``None`` as a range bound means the e-manual
gives no range (read-only, or "-"). Registers the simulator does not model (Indirect
Address/Data, External Port) are left out on purpose, so using them gets the access error
instead of silently wrong data.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

FieldSpec = tuple[str, int, int, str, str, int | str, int | str | None, int | str | None, bool]

# Goal Position's widest range: Extended Position Control Mode, +-256 turns of 4096 ticks.
# The Position Control Mode range (Min/Max Position Limit) depends on the Operating Mode,
# which a static table cannot express; the simulated servo checks it (sim.servo).
EXTENDED_POSITION_LIMIT = 1_048_575

# Baud Rate(8) register value -> bits per second, as the X-series pages list them; the
# XL330 stops at 6 (4 Mbps), the XL430 and XM430 add 7 (4.5 Mbps).
X_SERIES_BAUD_RATES: Mapping[int, int] = {
    0: 9600,
    1: 57600,
    2: 115200,
    3: 1_000_000,
    4: 2_000_000,
    5: 3_000_000,
    6: 4_000_000,
    7: 4_500_000,
}

COMMON: tuple[FieldSpec, ...] = (
    # EEPROM area
    ("model_number", 0, 2, "R", "EEPROM", 0, None, None, False),
    ("model_information", 2, 4, "R", "EEPROM", 0, None, None, False),
    ("firmware_version", 6, 1, "R", "EEPROM", 0, None, None, False),
    ("id", 7, 1, "RW", "EEPROM", 1, 0, 252, False),
    ("baud_rate", 8, 1, "RW", "EEPROM", 1, 0, 7, False),
    ("return_delay_time", 9, 1, "RW", "EEPROM", 250, 0, 254, False),
    ("drive_mode", 10, 1, "RW", "EEPROM", 0, 0, 13, False),
    ("operating_mode", 11, 1, "RW", "EEPROM", 3, 0, 16, False),
    # Listed range 0 ~ 252; the initial 255 means "no shadow ID" and can be written back.
    ("secondary_id", 12, 1, "RW", "EEPROM", 255, 0, 255, False),
    ("protocol_type", 13, 1, "RW", "EEPROM", 2, 1, 2, False),
    ("homing_offset", 20, 4, "RW", "EEPROM", 0, -1_044_479, 1_044_479, True),
    ("moving_threshold", 24, 4, "RW", "EEPROM", 10, 0, 1023, False),
    ("temperature_limit", 31, 1, "RW", "EEPROM", 72, 0, 100, False),
    ("max_voltage_limit", 32, 2, "RW", "EEPROM", 140, 60, 140, False),
    ("min_voltage_limit", 34, 2, "RW", "EEPROM", 60, 60, 140, False),
    ("pwm_limit", 36, 2, "RW", "EEPROM", 885, 0, 885, False),
    ("velocity_limit", 44, 4, "RW", "EEPROM", 265, 0, 1023, False),
    ("max_position_limit", 48, 4, "RW", "EEPROM", 4095, 0, 4095, False),
    ("min_position_limit", 52, 4, "RW", "EEPROM", 0, 0, 4095, False),
    ("shutdown", 63, 1, "RW", "EEPROM", 52, None, None, False),
    # RAM area
    ("torque_enable", 64, 1, "RW", "RAM", 0, 0, 1, False),
    ("led", 65, 1, "RW", "RAM", 0, 0, 1, False),
    ("status_return_level", 68, 1, "RW", "RAM", 2, 0, 2, False),
    ("registered_instruction", 69, 1, "R", "RAM", 0, None, None, False),
    ("hardware_error_status", 70, 1, "R", "RAM", 0, None, None, False),
    ("velocity_i_gain", 76, 2, "RW", "RAM", 1000, 0, 16383, False),
    ("velocity_p_gain", 78, 2, "RW", "RAM", 100, 0, 16383, False),
    ("position_d_gain", 80, 2, "RW", "RAM", 0, 0, 16383, False),
    ("position_i_gain", 82, 2, "RW", "RAM", 0, 0, 16383, False),
    ("position_p_gain", 84, 2, "RW", "RAM", 800, 0, 16383, False),
    ("feedforward_2nd_gain", 88, 2, "RW", "RAM", 0, 0, 16383, False),
    ("feedforward_1st_gain", 90, 2, "RW", "RAM", 0, 0, 16383, False),
    # Listed range 1 ~ 127 (x 20 ms); 0 disables the watchdog and must be writable.
    ("bus_watchdog", 98, 1, "RW", "RAM", 0, 0, 127, False),
    ("goal_pwm", 100, 2, "RW", "RAM", "pwm_limit", "-pwm_limit", "pwm_limit", True),
    ("goal_velocity", 104, 4, "RW", "RAM", 0, "-velocity_limit", "velocity_limit", True),
    ("profile_acceleration", 108, 4, "RW", "RAM", 0, 0, 32767, False),
    ("profile_velocity", 112, 4, "RW", "RAM", 0, 0, 32767, False),
    (
        "goal_position",
        116,
        4,
        "RW",
        "RAM",
        0,
        -EXTENDED_POSITION_LIMIT,
        EXTENDED_POSITION_LIMIT,
        True,
    ),
    ("realtime_tick", 120, 2, "R", "RAM", 0, None, None, False),
    ("moving", 122, 1, "R", "RAM", 0, None, None, False),
    ("moving_status", 123, 1, "R", "RAM", 0, None, None, False),
    ("present_pwm", 124, 2, "R", "RAM", 0, None, None, True),
    ("present_velocity", 128, 4, "R", "RAM", 0, None, None, True),
    ("present_position", 132, 4, "R", "RAM", 0, None, None, True),
    ("velocity_trajectory", 136, 4, "R", "RAM", 0, None, None, True),
    ("position_trajectory", 140, 4, "R", "RAM", 0, None, None, True),
    ("present_input_voltage", 144, 2, "R", "RAM", 0, None, None, False),
    ("present_temperature", 146, 1, "R", "RAM", 0, None, None, False),
)


def build(
    model_number: int,
    overrides: Mapping[str, tuple[int | str, int | str | None, int | str | None]],
    extra: Sequence[FieldSpec] = (),
) -> tuple[FieldSpec, ...]:
    """The model's table: :data:`COMMON` with its (initial, low, high) overrides and extras.

    ``model_number`` becomes the initial of Model Number(0). Raises ``ValueError`` for an
    override naming a field that is not in the common table, so a typo cannot pass.
    """
    names = {spec[0] for spec in COMMON}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ValueError(f"overrides name fields not in the X-series table: {unknown}")
    fields: list[FieldSpec] = []
    for name, address, size, access, area, initial, low, high, signed in COMMON:
        if name == "model_number":
            initial = model_number
        if name in overrides:
            initial, low, high = overrides[name]
        fields.append((name, address, size, access, area, initial, low, high, signed))
    fields.extend(extra)
    return tuple(sorted(fields, key=lambda spec: spec[1]))
