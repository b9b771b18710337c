"""The servo models the simulator can play: their physical figures, as data.

The control tables are ``dynamixel``'s (``dynamixel/x_series.py``, ``dynamixel/ax_mx.py``);
these entries add the e-manual's specifications (speed, torque, current at the
recommended voltage) that the motor model needs.

``get_model(name)`` accepts a model name as the head file writes it ("XM430-W350-T"), a
short alias ("XM430"), or a model number ("1020"); case does not matter.
"""

from __future__ import annotations

from dynamixel import ax_mx
from sim.models.spec import ServoModel

MODELS: tuple[ServoModel, ...] = (
    # https://emanual.robotis.com/docs/en/dxl/x/xl430-w250/: 1.4 N.m stall at 11.1 V and
    # 1.3 A, 57 rev/min no load; Present Load(126) in 0.1 % of the maximum output.
    ServoModel(
        "XL430-W250-T",
        1060,
        "https://emanual.robotis.com/docs/en/dxl/x/xl430-w250/",
        nominal_voltage_v=11.1,
        no_load_speed_rpm=57.0,
        stall_torque_nm=1.4,
        stall_current_a=1.3,
        load_register="present_load",
        current_unit_ma=None,
        aliases=("XL430", "XL430-W250"),
    ),
    # https://emanual.robotis.com/docs/en/dxl/x/xm430-w350/: 4.1 N.m stall at 12.0 V and
    # 2.3 A, 46 rev/min no load; Present Current(126) in 2.69 mA units.
    ServoModel(
        "XM430-W350-T",
        1020,
        "https://emanual.robotis.com/docs/en/dxl/x/xm430-w350/",
        nominal_voltage_v=12.0,
        no_load_speed_rpm=46.0,
        stall_torque_nm=4.1,
        stall_current_a=2.3,
        load_register="present_current",
        current_unit_ma=2.69,
        aliases=("XM430", "XM430-W350", "XM430-W350-R"),
    ),
    # https://emanual.robotis.com/docs/en/dxl/x/xl330-m288/: 0.52 N.m stall at 5.0 V and
    # 1.47 A, 103 rev/min no load; Present Current(126) in 1 mA units.
    ServoModel(
        "XL330-M288-T",
        1200,
        "https://emanual.robotis.com/docs/en/dxl/x/xl330-m288/",
        nominal_voltage_v=5.0,
        no_load_speed_rpm=103.0,
        stall_torque_nm=0.52,
        stall_current_a=1.47,
        load_register="present_current",
        current_unit_ma=1.0,
        aliases=("XL330", "XL330-M288"),
    ),
    # https://emanual.robotis.com/docs/en/dxl/ax/ax-12a/: 0.29 deg a tick, 0..300 deg,
    # 1.5 N.m stall at 12 V and 1.5 A, 59 rev/min no load at 12 V (recommended 11.1 V).
    ServoModel(
        "AX-12A",
        ax_mx.AX_12A,
        "https://emanual.robotis.com/docs/en/dxl/ax/ax-12a/",
        nominal_voltage_v=11.1,
        no_load_speed_rpm=59.0,
        stall_torque_nm=1.5,
        stall_current_a=1.5,
        load_register="present_load",
        current_unit_ma=None,
        aliases=("AX12", "AX-12", "AX12A", "AX-12+"),
        ticks_per_rev=ax_mx.TICKS_AX * 360.0 / ax_mx.RANGE_DEG_AX,
        velocity_unit_rpm=ax_mx.SPEED_UNIT_RPM_AX,
    ),
    # https://emanual.robotis.com/docs/en/dxl/ax/ax-18a/: the AX-12A's table and range,
    # 1.8 N.m stall at 12 V and 2.2 A, 97 rev/min no load at 12 V.
    ServoModel(
        "AX-18A",
        ax_mx.AX_18A,
        "https://emanual.robotis.com/docs/en/dxl/ax/ax-18a/",
        nominal_voltage_v=11.1,
        no_load_speed_rpm=97.0,
        stall_torque_nm=1.8,
        stall_current_a=2.2,
        load_register="present_load",
        current_unit_ma=None,
        aliases=("AX18", "AX-18", "AX18A", "AX-18F"),
        ticks_per_rev=ax_mx.TICKS_AX * 360.0 / ax_mx.RANGE_DEG_AX,
        velocity_unit_rpm=ax_mx.SPEED_UNIT_RPM_AX,
    ),
    # https://emanual.robotis.com/docs/en/dxl/mx/mx-28/ (Protocol 1.0, model 29): 4096
    # ticks a turn, 2.5 N.m stall at 12 V and 1.4 A, 55 rev/min no load at 12 V.
    ServoModel(
        "MX-28",
        ax_mx.MX_28,
        "https://emanual.robotis.com/docs/en/dxl/mx/mx-28/",
        nominal_voltage_v=12.0,
        no_load_speed_rpm=55.0,
        stall_torque_nm=2.5,
        stall_current_a=1.4,
        load_register="present_load",
        current_unit_ma=None,
        aliases=("MX28", "MX-28T", "MX-28AT", "MX-28R", "MX-28AR"),
        velocity_unit_rpm=ax_mx.SPEED_UNIT_RPM_MX,
    ),
)

_BY_KEY: dict[str, ServoModel] = {}
for _model in MODELS:
    for _key in (_model.name, str(_model.model_number), *_model.aliases):
        _BY_KEY[_key.upper()] = _model


def get_model(name: str | int | ServoModel) -> ServoModel:
    """The model called ``name``; ValueError naming the input and the known models."""
    if isinstance(name, ServoModel):
        return name
    try:
        return _BY_KEY[str(name).strip().upper()]
    except KeyError:
        known = ", ".join(m.name for m in MODELS)
        raise ValueError(
            f"unknown servo model {name!r}; the simulator knows {known} "
            "(or short names such as XL430, XM430, XL330, AX12, MX28, or model numbers)"
        ) from None


def model_names() -> tuple[str, ...]:
    """The full names of every simulated model."""
    return tuple(m.name for m in MODELS)


__all__ = ["MODELS", "ServoModel", "get_model", "model_names"]
