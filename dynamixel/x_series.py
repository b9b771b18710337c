"""The control table of the ROBOTIS X series (Protocol 2.0), as data: the one X-series table.

Source: ROBOTIS e-manual, "Control Table of EEPROM Area" / "Control Table of RAM Area" of
the XL430-W250-T, XM430-W350-T, XM430-W210-T and XL330-M288-T pages
(https://emanual.robotis.com/docs/en/dxl/x/, markdown sources in
github.com/ROBOTIS-GIT/emanual, docs/en/dxl/x/*.md). :data:`COMMON` holds every field whose
address, size, access, area and signedness the models share; :data:`MODELS` gives, per
model number, the values that differ (initial value and range), the fields only some
models have, the Indirect Address/Data blocks and the Baud Rate(8) values.
The XL330-M077-T is given the XL330-M288-T's values (the same layout and Current Limit;
its other initial values were not checked field by field).

Field tuples are ``(name, address, size, access, area, initial, low, high, signed)``, the
format of :mod:`dynamixel.control_table`. ``None`` as a range bound means the e-manual
gives no range (read-only, or "-"). External Port registers are left out (using them
is the access error, not silently wrong data).

MicroPython-compatible (the firmware's node table takes its fields from here).

``fields(model_number) -> tuple``    the model's whole table, in address order
``indirect(model_number) -> tuple``  its Indirect blocks, ``(first_address, first_data, n)``
``baud_rates(model_number) -> dict`` Baud Rate(8) value -> bits per second
``spec(name) -> tuple``              a field of :data:`COMMON` by name
"""

# Goal Position's widest range: Extended Position Control Mode, +-256 turns of 4096 ticks.
# The Position Control Mode range (Min/Max Position Limit) depends on the Operating Mode,
# which a static table cannot express; the simulated servo checks it.
EXTENDED_POSITION_LIMIT = 1048575

TICKS_PER_TURN = 4096
VELOCITY_UNIT_RPM = 0.229
"""Present/Goal/Profile Velocity and Velocity Limit: 0.229 rev/min a count."""
ACCELERATION_UNIT_RPM2 = 214.577
"""Profile Acceleration: 214.577 rev/min^2 a count."""

# Baud Rate(8) value -> bits per second; the XL330 stops at 6 (4 Mbps).
BAUD_RATES = {
    0: 9600,
    1: 57600,
    2: 115200,
    3: 1000000,
    4: 2000000,
    5: 3000000,
    6: 4000000,
    7: 4500000,
}

HARDWARE_ERROR_BITS = {
    0: "input_voltage",
    2: "overheating",
    3: "motor_encoder",
    4: "electrical_shock",
    5: "overload",
}
"""Bits of Hardware Error Status(70) and Shutdown(63) (e-manual "Shutdown")."""

COMMON = (
    # EEPROM area
    ("model_number", 0, 2, "R", "EEPROM", 0, None, None, False),
    ("model_information", 2, 4, "R", "EEPROM", 0, None, None, False),
    # a current X-series firmware; the e-manual gives no fixed value
    ("firmware_version", 6, 1, "R", "EEPROM", 46, None, None, False),
    ("id", 7, 1, "RW", "EEPROM", 1, 0, 252, False),
    ("baud_rate", 8, 1, "RW", "EEPROM", 1, 0, 7, False),
    ("return_delay_time", 9, 1, "RW", "EEPROM", 250, 0, 254, False),
    ("drive_mode", 10, 1, "RW", "EEPROM", 0, 0, 13, False),
    ("operating_mode", 11, 1, "RW", "EEPROM", 3, 0, 16, False),
    # Listed range 0 ~ 252; the initial 255 means "no shadow ID" and can be written back.
    ("secondary_id", 12, 1, "RW", "EEPROM", 255, 0, 255, False),
    ("protocol_type", 13, 1, "RW", "EEPROM", 2, 1, 2, False),
    ("homing_offset", 20, 4, "RW", "EEPROM", 0, -1044479, 1044479, True),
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

# Fields only some models have.
PRESENT_LOAD = ("present_load", 126, 2, "R", "RAM", 0, None, None, True)  # 0.1 % of output
_CURRENT = ("present_current", 126, 2, "R", "RAM", 0, None, None, True)
_GOAL_CURRENT = (
    "goal_current",
    102,
    2,
    "RW",
    "RAM",
    "current_limit",
    "-current_limit",
    "current_limit",
    True,
)
_STARTUP = ("startup_configuration", 60, 1, "RW", "EEPROM", 0, 0, 3, False)
_BACKUP_READY = ("backup_ready", 147, 1, "R", "RAM", 0, None, None, False)


def _current_limit(limit: int) -> tuple:
    return ("current_limit", 38, 2, "RW", "EEPROM", limit, 0, limit, False)


# Indirect Address n at first_address + 2(n-1) (2 bytes), Indirect Data n at first_data +
# n - 1: the X430 has 28 + 28 (the second block at 578/634), the XL330 20.
X430_INDIRECT = ((168, 224, 28), (578, 634, 28))
X330_INDIRECT = ((168, 208, 20),)

# model number -> (name, {field: (initial, low, high)}, extra fields, indirect, top baud)
_XL430 = {
    "temperature_limit": (72, 0, 100),
    "velocity_limit": (265, 0, 1023),
    "position_d_gain": (4000, 0, 16383),
    "position_p_gain": (640, 0, 16383),
}
_XM430 = {
    "temperature_limit": (80, 0, 100),
    "max_voltage_limit": (160, 95, 160),
    "min_voltage_limit": (95, 95, 160),
    "velocity_limit": (200, 0, 1023),
    "velocity_i_gain": (1920, 0, 16383),
}
# The XM430-W350 page lists its voltage limit range as 110 ~ 300 yet the initial values
# as 160 and 95; 95 ~ 160 (the XM430-W210 page's range) keeps the factory values writable.
_XL330 = {
    "baud_rate": (1, 0, 6),
    "protocol_type": (2, 2, 22),
    "temperature_limit": (70, 0, 100),
    "max_voltage_limit": (70, 31, 70),
    "min_voltage_limit": (35, 31, 70),
    "velocity_limit": (445, 0, 2047),
    "velocity_i_gain": (1600, 0, 16383),
    "velocity_p_gain": (180, 0, 16383),
    "position_p_gain": (400, 0, 16383),
    "shutdown": (53, None, None),  # Input Voltage Error is in its default Shutdown
}
_W210 = dict(_XM430)
_W210["velocity_limit"] = (330, 0, 1023)

MODELS = {
    1060: ("XL430-W250-T", _XL430, (_STARTUP, PRESENT_LOAD, _BACKUP_READY), X430_INDIRECT, 7),
    1020: (
        "XM430-W350-T",
        _XM430,
        (_current_limit(1193), _GOAL_CURRENT, _CURRENT),
        X430_INDIRECT,
        7,
    ),
    1030: (
        "XM430-W210-T",
        _W210,
        (_current_limit(1193), _STARTUP, _GOAL_CURRENT, _CURRENT, _BACKUP_READY),
        X430_INDIRECT,
        7,
    ),
    1200: (
        "XL330-M288-T",
        _XL330,
        (
            _current_limit(1750),
            _STARTUP,
            ("pwm_slope", 62, 1, "RW", "EEPROM", 140, 1, 255, False),
            _GOAL_CURRENT,
            _CURRENT,
            _BACKUP_READY,
        ),
        X330_INDIRECT,
        6,
    ),
}
MODELS[1190] = ("XL330-M077-T",) + MODELS[1200][1:]


def _model(model_number: int) -> tuple:
    entry = MODELS.get(model_number)
    if entry is None:
        raise KeyError("no X-series table for model number %r" % (model_number,))
    return entry


def _indirect_fields(blocks: tuple) -> list:
    out = []
    number = 1
    top = blocks[-1][1] + blocks[-1][2] - 1  # the last Indirect Data address
    for first_address, first_data, count in blocks:
        for n in range(count):
            name = "indirect_address_%d" % (number + n)
            out.append(
                (name, first_address + 2 * n, 2, "RW", "RAM", first_data + n, 64, top, False)
            )
            name = "indirect_data_%d" % (number + n)
            out.append((name, first_data + n, 1, "RW", "RAM", 0, 0, 255, False))
        number += count
    return out


def fields(model_number: int) -> tuple:
    """The whole control table of X-series model ``model_number`` (KeyError if unknown)."""
    _name, overrides, extra, blocks, _top_baud = _model(model_number)
    out: list = []
    for common in COMMON:
        spec: tuple = common
        if spec[0] == "model_number":
            spec = spec[:5] + (model_number,) + spec[6:]
        elif spec[0] in overrides:
            spec = spec[:5] + overrides[spec[0]] + spec[8:]
        out.append(spec)
    out.extend(extra)
    out.extend(_indirect_fields(blocks))
    return tuple(sorted(out, key=lambda spec: spec[1]))


def indirect(model_number: int) -> tuple:
    """The model's Indirect Address/Data blocks, ``((first_address, first_data, n), ...)``."""
    return _model(model_number)[3]


def baud_rates(model_number: int) -> dict:
    """Baud Rate(8) value -> bits per second for the model."""
    top = _model(model_number)[4]
    return {value: bps for value, bps in BAUD_RATES.items() if value <= top}


def name(model_number: int) -> str:
    """The model's full name ("XL430-W250-T")."""
    return _model(model_number)[0]


def spec(field_name: str) -> tuple:
    """The :data:`COMMON` field tuple called ``field_name`` (KeyError if none)."""
    for entry in COMMON:
        if entry[0] == field_name:
            return entry
    raise KeyError("no X-series field %r" % (field_name,))
