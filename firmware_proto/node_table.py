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

from dynamixel import models, x_series

MODEL_NUMBER = models.NODE_MODEL_NUMBER
"""Model Number(0) of a node channel (30001); ROBOTIS numbers are far below it."""

MODEL_NAME = models.NODE_MODEL_NAME
"""The name a head file gives a node channel (``model = "TH-PWM-NODE"``)."""

FIRMWARE_VERSION = 1

TABLE_SIZE = 147
"""Bytes of the table (through address 146, where the X-series RAM ends its basic block)."""

BAUD_RATES = tuple(x_series.BAUD_RATES[v] for v in range(7))
"""Baud Rate(8) value -> bits per second, as on the X-series (values 0..6)."""

DEFAULT_BAUD_INDEX = 3  # 1 Mbps
DEFAULT_RETURN_DELAY = 250  # 500 us, the X-series factory value
POSITION_CONTROL_MODE = 3

VELOCITY_UNIT_TICKS_PER_S = x_series.VELOCITY_UNIT_RPM * x_series.TICKS_PER_TURN / 60.0
"""One unit of Present/Profile Velocity and Velocity Limit (0.229 rev/min) in ticks/s."""

ACCELERATION_UNIT_TICKS_PER_S2 = x_series.ACCELERATION_UNIT_RPM2 * x_series.TICKS_PER_TURN / 3600.0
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


def _x(name, initial, low, high):
    """The X-series field ``name`` (address, size, access, area, signedness) with the
    channel's own initial value and range."""
    spec = x_series.spec(name)
    return spec[:5] + (initial, low, high) + spec[8:]


def channel_fields(calibration, dxl_id, baud=DEFAULT_BAUD_INDEX, return_delay=250, watchdog=0):
    """The field specs (control_table.py's tuple form) of one channel.

    ``calibration`` fixes the position and velocity ranges; ``dxl_id``, ``baud`` (a Baud
    Rate(8) value), ``return_delay`` (2 us units) and ``watchdog`` (20 ms units) are the
    configured initial values, which FACTORY_RESET also returns to. Every field but
    Watchdog Status is the X-series field of that name (dynamixel/x_series.py).
    """
    cal = calibration
    rate_units = max(1, velocity_units(cal.rate_us_per_s / cal.us_per_tick))
    mode = POSITION_CONTROL_MODE
    return (
        _x("model_number", MODEL_NUMBER, None, None),
        _x("firmware_version", FIRMWARE_VERSION, None, None),
        _x("id", dxl_id, 0, 252),
        _x("baud_rate", baud, 0, len(BAUD_RATES) - 1),
        _x("return_delay_time", return_delay, 0, 254),
        _x("operating_mode", mode, mode, mode),
        _x("velocity_limit", rate_units, 1, rate_units),
        _x("max_position_limit", cal.max_ticks, cal.min_ticks, cal.max_ticks),
        _x("min_position_limit", cal.min_ticks, cal.min_ticks, cal.max_ticks),
        _x("torque_enable", 0, 0, 1),
        _x("status_return_level", 2, 0, 2),
        _x("hardware_error_status", 0, None, None),
        _x("bus_watchdog", watchdog, 0, 127),
        # ours, in a byte the X series leaves unused
        ("watchdog_status", 99, 1, "RW", "RAM", 0, 0, 0, False),
        _x("profile_acceleration", 0, 0, 32767),
        _x("profile_velocity", 0, 0, "velocity_limit"),
        _x("goal_position", cal.neutral, "min_position_limit", "max_position_limit"),
        _x("realtime_tick", 0, None, None),
        _x("moving", 0, None, None),
        x_series.PRESENT_LOAD,
        _x("present_velocity", 0, None, None),
        _x("present_position", cal.neutral, None, None),
    )
