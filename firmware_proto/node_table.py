"""The control table of one PWM channel of the servo node, as data.

Every field the node has sits at the address, size, unit and signedness of the same field in
the Dynamixel X-series tables (ROBOTIS e-Manual, XL330-M288-T / XL430-W250-T "Control Table",
https://emanual.robotis.com/docs/en/dxl/x/xl330-m288/), so the controller's table-driven
driver reads and writes a channel exactly as it does an X-series servo: ping, Min/Max
Position Limit, Torque Enable, Goal Position, and one sync read of 126..135 (load, velocity,
position). Fields the node does not have are reserved bytes: they read as 0 and a write
covering only them gets the access error. The one field of our own, Watchdog Status (99),
sits in a byte the X-series leaves unused.

====  ====  =====================  ======  =========================================  ============
addr  size  name                   access  initial; range                             unit
====  ====  =====================  ======  =========================================  ============
0     2     model_number           R       MODEL_NUMBER (30001)
6     1     firmware_version       R       FIRMWARE_VERSION
7     1     id                     RW      configured; 0..252
8     1     baud_rate              RW      configured; 0..6, node-wide                BAUD_RATES
9     1     return_delay_time      RW      configured (250); 0..254                   2 us
11    1     operating_mode         RW      3 (position); 3..3
44    4     velocity_limit         RW      calibrated rate; 1..calibrated rate        0.229 rpm
48    4     max_position_limit     RW      calibrated max tick; cal. min..max         tick
52    4     min_position_limit     RW      calibrated min tick; cal. min..max         tick
64    1     torque_enable          RW      0; 0..1 (1 = pulses on)
68    1     status_return_level    RW      2; 0..2
70    1     hardware_error_status  R       0 (a hobby servo reports nothing)
98    1     bus_watchdog           RW      configured; 0..127, 0 = off, node-wide     20 ms
99    1     watchdog_status        RW      bit 0 tripped now, bit 1 tripped since
                                           cleared; write 0 to clear bit 1
108   4     profile_acceleration   RW      0; 0..32767 (0 = unlimited)                214.577 r/min2
112   4     profile_velocity       RW      0; 0..velocity_limit (0 = the limit)       0.229 rpm
116   4     goal_position          RW      neutral; min..max position limit           tick
120   2     realtime_tick          R       ms, wraps at 32768                         1 ms
122   1     moving                 R       1 while pulse or horn has not arrived
126   2     present_load           R       0 (no current sensor), signed              0.1 %
128   4     present_velocity       R       estimated, signed                          0.229 rpm
132   4     present_position       R       estimated from the slew model, signed      tick
====  ====  =====================  ======  =========================================  ============

EEPROM fields (address < 64) are written only with Torque Enable = 0, as on the X-series.

MicroPython-compatible.
"""

MODEL_NUMBER = 30001
"""Model Number(0) of a node channel; ROBOTIS numbers are far below it."""

MODEL_NAME = "TH-PWM-NODE"
"""The name a head file gives a node channel (``model = "TH-PWM-NODE"``)."""

FIRMWARE_VERSION = 1

TABLE_SIZE = 147
"""Bytes of the table (through address 146, where the X-series RAM ends its basic block)."""

BAUD_RATES = (9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000)
"""Baud Rate(8) value -> bits per second, as on the X-series (values 0..6)."""

DEFAULT_BAUD_INDEX = 3  # 1 Mbps
DEFAULT_RETURN_DELAY = 250  # 500 us, the X-series factory value
POSITION_CONTROL_MODE = 3

VELOCITY_UNIT_TICKS_PER_S = 0.229 * 4096 / 60.0
"""One unit of Present/Profile Velocity and Velocity Limit (0.229 rev/min) in ticks/s."""

ACCELERATION_UNIT_TICKS_PER_S2 = 214.577 * 4096 / 3600.0
"""One unit of Profile Acceleration (214.577 rev/min^2) in ticks/s^2."""

WATCHDOG_UNIT_MS = 20
"""One unit of Bus Watchdog(98)."""

# Fields mirrored across every channel of a node: they describe the node's one UART link
# and its one watchdog, so a write to any channel sets them for all.
NODE_WIDE = ("baud_rate", "bus_watchdog", "watchdog_status")


def velocity_units(ticks_per_s):
    """Ticks/s as the nearest whole count of 0.229 rev/min units."""
    units = ticks_per_s / VELOCITY_UNIT_TICKS_PER_S
    return int(units + 0.5) if units >= 0 else -int(-units + 0.5)


def baud_index(bps):
    """The Baud Rate(8) value for ``bps``; ValueError naming the valid rates otherwise."""
    for index, rate in enumerate(BAUD_RATES):
        if rate == bps:
            return index
    raise ValueError(
        "baud rate %r is not a Dynamixel rate; use one of %s"
        % (bps, ", ".join(str(r) for r in BAUD_RATES))
    )


def channel_fields(calibration, dxl_id, baud=DEFAULT_BAUD_INDEX, return_delay=250, watchdog=0):
    """The field specs (control_table.py's tuple form) of one channel.

    ``calibration`` fixes the position and velocity ranges; ``dxl_id``, ``baud`` (a Baud
    Rate(8) value), ``return_delay`` (2 us units) and ``watchdog`` (20 ms units) are the
    configured initial values, which FACTORY_RESET also returns to.
    """
    cal = calibration
    rate_units = max(1, velocity_units(cal.rate_us_per_s / cal.us_per_tick))
    # (name, address, size, access, area, initial, low, high, signed)
    return (
        ("model_number", 0, 2, "R", "EEPROM", MODEL_NUMBER, None, None, False),
        ("firmware_version", 6, 1, "R", "EEPROM", FIRMWARE_VERSION, None, None, False),
        ("id", 7, 1, "RW", "EEPROM", dxl_id, 0, 252, False),
        ("baud_rate", 8, 1, "RW", "EEPROM", baud, 0, len(BAUD_RATES) - 1, False),
        ("return_delay_time", 9, 1, "RW", "EEPROM", return_delay, 0, 254, False),
        (
            "operating_mode",
            11,
            1,
            "RW",
            "EEPROM",
            POSITION_CONTROL_MODE,
            POSITION_CONTROL_MODE,
            POSITION_CONTROL_MODE,
            False,
        ),
        ("velocity_limit", 44, 4, "RW", "EEPROM", rate_units, 1, rate_units, False),
        (
            "max_position_limit",
            48,
            4,
            "RW",
            "EEPROM",
            cal.max_ticks,
            cal.min_ticks,
            cal.max_ticks,
            False,
        ),
        (
            "min_position_limit",
            52,
            4,
            "RW",
            "EEPROM",
            cal.min_ticks,
            cal.min_ticks,
            cal.max_ticks,
            False,
        ),
        ("torque_enable", 64, 1, "RW", "RAM", 0, 0, 1, False),
        ("status_return_level", 68, 1, "RW", "RAM", 2, 0, 2, False),
        ("hardware_error_status", 70, 1, "R", "RAM", 0, None, None, False),
        ("bus_watchdog", 98, 1, "RW", "RAM", watchdog, 0, 127, False),
        ("watchdog_status", 99, 1, "RW", "RAM", 0, 0, 0, False),
        ("profile_acceleration", 108, 4, "RW", "RAM", 0, 0, 32767, False),
        ("profile_velocity", 112, 4, "RW", "RAM", 0, 0, "velocity_limit", False),
        (
            "goal_position",
            116,
            4,
            "RW",
            "RAM",
            cal.neutral,
            "min_position_limit",
            "max_position_limit",
            True,
        ),
        ("realtime_tick", 120, 2, "R", "RAM", 0, None, None, False),
        ("moving", 122, 1, "R", "RAM", 0, None, None, False),
        ("present_load", 126, 2, "R", "RAM", 0, None, None, True),
        ("present_velocity", 128, 4, "R", "RAM", 0, None, None, True),
        ("present_position", 132, 4, "R", "RAM", cal.neutral, None, None, True),
    )
