"""ROBOTIS XL330-M288-T (model number 1200), as data.

Source: ROBOTIS e-manual, XL330-M288-T, https://emanual.robotis.com/docs/en/dxl/x/xl330-m288/
(control tables: docs/en/dxl/x/xl330-m288.md in github.com/ROBOTIS-GIT/emanual;
specifications: 0.52 N.m stall at 5.0 V and 1.47 A, 103 rev/min no load at 5.0 V).
It reports Present Current(126) in 1 mA units, has PWM Slope(62), baud rates only up to
4 Mbps, and Input Voltage Error in its default Shutdown(63) (53 rather than 52).
"""

from sim.models import x_series
from sim.models.spec import ServoModel

FIELDS = x_series.build(
    1200,
    {
        # a current X-series firmware; the e-manual gives no fixed value
        "firmware_version": (46, None, None),
        "baud_rate": (1, 0, 6),
        "protocol_type": (2, 2, 22),
        "temperature_limit": (70, 0, 100),
        "max_voltage_limit": (70, 31, 70),
        "min_voltage_limit": (35, 31, 70),
        "velocity_limit": (445, 0, 2047),
        "velocity_i_gain": (1600, 0, 16383),
        "velocity_p_gain": (180, 0, 16383),
        "position_d_gain": (0, 0, 16383),
        "position_p_gain": (400, 0, 16383),
        "shutdown": (53, None, None),
    },
    extra=(
        ("current_limit", 38, 2, "RW", "EEPROM", 1750, 0, 1750, False),
        ("startup_configuration", 60, 1, "RW", "EEPROM", 0, 0, 3, False),
        ("pwm_slope", 62, 1, "RW", "EEPROM", 140, 1, 255, False),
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
        ("backup_ready", 147, 1, "R", "RAM", 0, None, None, False),
    ),
)

MODEL = ServoModel(
    name="XL330-M288-T",
    model_number=1200,
    fields=FIELDS,
    # The XL330 has no 4.5 Mbps (Baud Rate 7).
    baud_rates={k: v for k, v in x_series.X_SERIES_BAUD_RATES.items() if k <= 6},
    source="https://emanual.robotis.com/docs/en/dxl/x/xl330-m288/",
    nominal_voltage_v=5.0,
    no_load_speed_rpm=103.0,
    stall_torque_nm=0.52,
    stall_current_a=1.47,
    load_register="present_current",
    current_unit_ma=1.0,
    aliases=("XL330", "XL330-M288", "XL330-M288-T"),
)
