"""ROBOTIS XL430-W250-T (model number 1060), as data.

Source: ROBOTIS e-manual, XL430-W250-T, https://emanual.robotis.com/docs/en/dxl/x/xl430-w250/
(control tables: docs/en/dxl/x/xl430-w250.md in github.com/ROBOTIS-GIT/emanual;
specifications: 1.4 N.m stall at 11.1 V and 1.3 A, 57 rev/min no load at 11.1 V).
It reports Present Load(126) in 0.1 % of the maximum output, not a current.
"""

from sim.models import x_series
from sim.models.spec import ServoModel

FIELDS = x_series.build(
    1060,
    {
        # a current X-series firmware; the e-manual gives no fixed value
        "firmware_version": (46, None, None),
        "temperature_limit": (72, 0, 100),
        "max_voltage_limit": (140, 60, 140),
        "min_voltage_limit": (60, 60, 140),
        "velocity_limit": (265, 0, 1023),
        "velocity_i_gain": (1000, 0, 16383),
        "velocity_p_gain": (100, 0, 16383),
        "position_d_gain": (4000, 0, 16383),
        "position_p_gain": (640, 0, 16383),
        "shutdown": (52, None, None),
    },
    extra=(
        ("startup_configuration", 60, 1, "RW", "EEPROM", 0, 0, 3, False),
        ("present_load", 126, 2, "R", "RAM", 0, None, None, True),
        ("backup_ready", 147, 1, "R", "RAM", 0, None, None, False),
    ),
)

MODEL = ServoModel(
    name="XL430-W250-T",
    model_number=1060,
    fields=FIELDS,
    baud_rates=x_series.X_SERIES_BAUD_RATES,
    source="https://emanual.robotis.com/docs/en/dxl/x/xl430-w250/",
    nominal_voltage_v=11.1,
    no_load_speed_rpm=57.0,
    stall_torque_nm=1.4,
    stall_current_a=1.3,
    load_register="present_load",
    current_unit_ma=None,
    aliases=("XL430", "XL430-W250", "XL430-W250-T"),
)
