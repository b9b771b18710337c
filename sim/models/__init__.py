"""The servo models the simulator can play: their physical figures, as data.

The control tables are ``dynamixel``'s (``dynamixel/x_series.py``, ``dynamixel/ax_mx.py``);
these entries add the e-manual's specifications (speed, torque, current at the
recommended voltage) that the motor model needs.

``get_model(name)`` accepts a model name as the head file writes it ("XM430-W350-T"), a
short alias ("XM430"), or a model number ("1020"); case does not matter. The names,
aliases and numbers are ``dynamixel.models``'s (the one registry, shared with the
controller and the head file); this table adds only the physics.
"""

from __future__ import annotations

from dynamixel import ax_mx, models
from sim.models.spec import ServoModel

_AX_TICKS_PER_REV = ax_mx.TICKS_AX * 360.0 / ax_mx.RANGE_DEG_AX  # 1024 ticks over 300 deg
_X_UNIT = 0.229  # rev/min a count of the X series' speed registers

# The e-manual's specification table of each model (https://emanual.robotis.com/docs/en/
# dxl/<family>/<model>/, "Specifications"), at the voltage given there:
# name, V, no-load rev/min, stall N.m, stall A, register 126 (0.1 % load or current
# in mA units), ticks a turn, speed unit (rev/min a count)
_SPECIFICATIONS = (
    # XL430-W250-T: 1.4 N.m at 11.1 V, 1.3 A, 57 rev/min; Present Load(126)
    ("XL430-W250-T", 11.1, 57.0, 1.4, 1.3, None, 4096.0, _X_UNIT),
    # XM430-W350-T: 4.1 N.m at 12.0 V, 2.3 A, 46 rev/min; Present Current(126), 2.69 mA
    (
        "XM430-W350-T",
        12.0,
        46.0,
        4.1,
        2.3,
        2.69,
        4096.0,
        _X_UNIT,
    ),
    # XL330-M288-T: 0.52 N.m at 5.0 V, 1.47 A, 103 rev/min; Present Current(126), 1 mA
    ("XL330-M288-T", 5.0, 103.0, 0.52, 1.47, 1.0, 4096.0, _X_UNIT),
    # AX-12A: 1.5 N.m at 12 V, 1.5 A, 59 rev/min (recommended supply 11.1 V); 0.29 deg a tick
    (
        "AX-12A",
        11.1,
        59.0,
        1.5,
        1.5,
        None,
        _AX_TICKS_PER_REV,
        ax_mx.SPEED_UNIT_RPM_AX,
    ),
    # AX-18A: 1.8 N.m at 12 V, 2.2 A, 97 rev/min; the AX-12A's table and range
    (
        "AX-18A",
        11.1,
        97.0,
        1.8,
        2.2,
        None,
        _AX_TICKS_PER_REV,
        ax_mx.SPEED_UNIT_RPM_AX,
    ),
    # MX-28 (Protocol 1.0, model 29): 2.5 N.m at 12 V, 1.4 A, 55 rev/min; 4096 ticks a turn
    (
        "MX-28",
        12.0,
        55.0,
        2.5,
        1.4,
        None,
        4096.0,
        ax_mx.SPEED_UNIT_RPM_MX,
    ),
)


def _from_spec(row: tuple) -> ServoModel:
    name, volts, rpm, torque, amps, current_unit, ticks, unit = row
    family = {"X": "x", "A": "ax", "M": "mx"}[name[0]]
    page = name.lower().rsplit("-", 1)[0] if family == "x" else name.lower()
    return ServoModel(
        name,
        models.find(name)[1],  # type: ignore[index]
        f"https://emanual.robotis.com/docs/en/dxl/{family}/{page}/",
        nominal_voltage_v=volts,
        no_load_speed_rpm=rpm,
        stall_torque_nm=torque,
        stall_current_a=amps,
        load_register="present_load" if current_unit is None else "present_current",
        current_unit_ma=current_unit,
        aliases=models.aliases(name),
        ticks_per_rev=ticks,
        velocity_unit_rpm=unit,
    )


MODELS: tuple[ServoModel, ...] = tuple(_from_spec(row) for row in _SPECIFICATIONS)

_BY_NAME: dict[str, ServoModel] = {m.name: m for m in MODELS}


def get_model(name: str | int | ServoModel) -> ServoModel:
    """The model called ``name``; ValueError naming the input and the known models."""
    if isinstance(name, ServoModel):
        return name
    row = models.find(name if isinstance(name, int) else str(name))
    if row is None or row[0] not in _BY_NAME:
        known = ", ".join(m.name for m in MODELS)
        raise ValueError(
            f"unknown servo model {name!r}; the simulator knows {known} "
            "(or short names such as XL430, XM430, XL330, AX12, MX28, or model numbers)"
        )
    return _BY_NAME[row[0]]


def model_names() -> tuple[str, ...]:
    """The full names of every simulated model."""
    return tuple(m.name for m in MODELS)


__all__ = ["MODELS", "ServoModel", "get_model", "model_names"]
