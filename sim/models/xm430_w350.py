"""ROBOTIS XM430-W350-T (model number 1020), as data.

Source: ROBOTIS e-manual, XM430-W350-T/R, https://emanual.robotis.com/docs/en/dxl/x/xm430-w350/
(control tables: docs/en/dxl/x/xm430-w350.md in github.com/ROBOTIS-GIT/emanual;
specifications: 4.1 N.m stall at 12.0 V and 2.3 A, 46 rev/min no load at 12.0 V).
It reports Present Current(126) in units of 2.69 mA. The e-manual lists the voltage limit
range as 110 ~ 300 yet their initial values as 160 and 95; this table uses 95 ~ 160, the
input voltage range the initial values describe, so the factory values are writable.
"""

from sim.models import x_series
from sim.models.spec import ServoModel

FIELDS = x_series.build(
    1020,
    {
        # a current X-series firmware; the e-manual gives no fixed value
        "firmware_version": (46, None, None),
        "drive_mode": (0, 0, 13),
        "temperature_limit": (80, 0, 100),
        "max_voltage_limit": (160, 95, 160),
        "min_voltage_limit": (95, 95, 160),
        "velocity_limit": (200, 0, 1023),
        "velocity_i_gain": (1920, 0, 16383),
        "velocity_p_gain": (100, 0, 16383),
        "position_d_gain": (0, 0, 16383),
        "position_p_gain": (800, 0, 16383),
        "shutdown": (52, None, None),
    },
    extra=(
        ("current_limit", 38, 2, "RW", "EEPROM", 1193, 0, 1193, False),
        (
            "goal_current",
            102,
            2,
            "RW",
            "RAM",
            "current_limit",
            "-current_limit",
            "current_limit",
            True,
        ),
        ("present_current", 126, 2, "R", "RAM", 0, None, None, True),
    ),
)

MODEL = ServoModel(
    name="XM430-W350-T",
    model_number=1020,
    fields=FIELDS,
    baud_rates=x_series.X_SERIES_BAUD_RATES,
    source="https://emanual.robotis.com/docs/en/dxl/x/xm430-w350/",
    nominal_voltage_v=12.0,
    no_load_speed_rpm=46.0,
    stall_torque_nm=4.1,
    stall_current_a=2.3,
    load_register="present_current",
    current_unit_ma=2.69,
    aliases=("XM430", "XM430-W350", "XM430-W350-T", "XM430-W350-R"),
)
