"""The controller's view of the Dynamixel control tables: Protocol 2.0 (X series, the
project's PWM node) and Protocol 1.0 (AX-12A, AX-18A, MX-28).

The data is the device-side package's (``dynamixel/x_series.py``, the one X-series table,
``dynamixel/ax_mx.py``, the AX/MX tables, and ``dynamixel/models.py``, the model numbers);
this module only names the registers the driver uses as ``(address, size)`` pairs and adds
what only the controller needs (:class:`ModelInfo`): each model's protocol, position range
and units, which register 126 is on each X model and its full-scale value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dynamixel import ax_mx as _ax
from dynamixel import models as _models
from dynamixel import x_series as _x


def _span(name: str) -> tuple[int, int]:
    spec = _x.spec(name)
    return int(spec[1]), int(spec[2])


# --- EEPROM area (write only with Torque Enable = 0) ---------------------------------------
MODEL_NUMBER = _span("model_number")
FIRMWARE_VERSION = _span("firmware_version")
OPERATING_MODE = _span("operating_mode")
VELOCITY_LIMIT = _span("velocity_limit")
MAX_POSITION_LIMIT = _span("max_position_limit")
MIN_POSITION_LIMIT = _span("min_position_limit")

# --- RAM area -------------------------------------------------------------------------------
TORQUE_ENABLE = _span("torque_enable")
HARDWARE_ERROR_STATUS = _span("hardware_error_status")
PROFILE_VELOCITY = _span("profile_velocity")
GOAL_POSITION = _span("goal_position")
PRESENT_LOAD = (int(_x.PRESENT_LOAD[1]), int(_x.PRESENT_LOAD[2]))  # "Present Current" on
# current-sensing models; same address
PRESENT_VELOCITY = _span("present_velocity")
PRESENT_POSITION = _span("present_position")
PRESENT_TEMPERATURE = _span("present_temperature")  # degrees Celsius

# One sync read covers load, velocity and position: addresses 126 .. 135.
STATE_BLOCK = (PRESENT_LOAD[0], PRESENT_POSITION[0] + PRESENT_POSITION[1] - PRESENT_LOAD[0])

# One fast read gathers the state block and the temperature through Indirect Data: Indirect
# Address n (168 + 2(n - 1) on every X model) points at each byte of these fields in turn.
FAST_STATE_FIELDS: tuple[tuple[int, int], ...] = (
    PRESENT_LOAD,
    PRESENT_VELOCITY,
    PRESENT_POSITION,
    PRESENT_TEMPERATURE,
)
"""Load (2), velocity (4), position (4): the :data:`STATE_BLOCK`'s layout; then temperature (1)."""
FAST_STATE_LENGTH = sum(size for _address, size in FAST_STATE_FIELDS)
INDIRECT_ADDRESS_1 = int(_x.X430_INDIRECT[0][0])
"""Indirect Address 1: 168 on every X-series model (e-manual, "Indirect Address")."""
assert _x.X330_INDIRECT[0][0] == INDIRECT_ADDRESS_1


def indirect_data_address(model: str) -> int | None:
    """Indirect Data 1's address on ``model`` (224 on the X430, 208 on the XL330), or None
    where the model has no Indirect Address block (the PWM node, Protocol 1.0 servos)."""
    info = MODELS[model]
    if info.family != "x":
        return None
    blocks = _x.indirect(info.model_number)
    return int(blocks[0][1]) if blocks else None


def indirect_pointers() -> list[int]:
    """The Indirect Address values (one a byte) that lay out :data:`FAST_STATE_FIELDS`."""
    return [address + i for address, size in FAST_STATE_FIELDS for i in range(size)]


POSITION_CONTROL_MODE = 3
"""Operating Mode value of (single-turn) position control."""

TICKS_PER_TURN = _x.TICKS_PER_TURN
POSITION_RANGE = (0, TICKS_PER_TURN - 1)
"""Valid Goal Position range in position control mode."""

VELOCITY_UNIT_RPM = _x.VELOCITY_UNIT_RPM
"""Present Velocity unit: 0.229 rev/min per count on every X-series model here."""

TICKS_PER_S_PER_VELOCITY_UNIT = VELOCITY_UNIT_RPM * TICKS_PER_TURN / 60.0

TICKS_PER_S2_PER_ACCELERATION_UNIT = _x.ACCELERATION_UNIT_RPM2 * TICKS_PER_TURN / 3600.0
"""Profile Acceleration(108): 214.577 rev/min^2 a count, about 244.1 ticks/s^2."""

DRIVE_MODE_TIME_BASED = 0x04
"""Drive Mode(10) bit 2: 1 = time-based profile (Profile Velocity and Acceleration in ms),
0 = velocity-based (0.229 rev/min and 214.577 rev/min^2 a count; e-manual, "Drive Mode")."""

HARDWARE_ERROR_BITS: dict[int, str] = dict(_x.HARDWARE_ERROR_BITS)
"""Bits of Hardware Error Status (address 70) and their names."""


# --- Protocol 1.0 (AX-12A, AX-18A, MX-28; dynamixel/ax_mx.py) ------------------------------
REGISTERS_1: dict[str, tuple[int, int]] = {
    str(spec[0]): (int(spec[1]), int(spec[2]))
    for number in (_ax.AX_12A, _ax.MX_28)
    for spec in _ax.fields(number)
}
"""Register name -> (address, size) on the Protocol 1.0 models (the AX's and the MX-28's
fields; a field one model lacks is refused by that servo)."""

STATE_BLOCK_1 = (36, 6)
"""Present Position(36), Present Speed(38), Present Load(40): one READ of six bytes."""

ALARM_BITS_1 = 0x01 | 0x04 | 0x20
"""Protocol 1.0 error-byte bits that are hardware alarms (input voltage, overheating,
overload): the same bit positions as the X series' Hardware Error Status(70), so one name
table (:data:`HARDWARE_ERROR_BITS`) serves both."""

DIRECTION_BIT_1 = 0x400
"""Bit 10 of Present Speed and Present Load: set = clockwise (the value is negative)."""


@dataclass(frozen=True)
class ModelInfo:
    """What the controller needs to know about one servo model.

    ``effort_full_scale`` is the raw value of the load register that counts as full effort
    (1.0): 1000 for Present Load (0.1 % units, X series 126 and AX/MX 40), the factory
    Current Limit for current models. ``position_range`` is Goal Position's range in
    position (joint) mode; ``velocity_unit`` is ticks/s per count of Present Velocity (2.0)
    or Present Speed (1.0), which is also the unit of the register that caps the speed
    (Profile Velocity(112), Moving Speed(32)); ``acceleration_unit`` ticks/s^2 per count of
    the one that caps the acceleration (Profile Acceleration(108), the MX's Goal
    Acceleration(73)), None where there is none (the AX).
    """

    name: str
    model_number: int
    effort_register: str  # "load" or "current"
    effort_full_scale: float
    protocol: int = 2
    family: str = "x"  # "x", "node", "ax", "mx"
    position_range: tuple[int, int] = (0, _x.TICKS_PER_TURN - 1)
    velocity_unit: float = _x.VELOCITY_UNIT_RPM * _x.TICKS_PER_TURN / 60.0
    acceleration_unit: float | None = _x.ACCELERATION_UNIT_RPM2 * _x.TICKS_PER_TURN / 3600.0


def _info(name: str, number: int, protocol: int, family: str) -> ModelInfo:
    if family == "node":
        # The PWM servo node: X-series layout, no load sensor (register 126 reads 0).
        return ModelInfo(name, number, "load", 1000.0, family=family)
    if family == "ax":
        # 1024 ticks over 300 degrees: 1228.8 ticks a turn; Moving Speed 0.111 rev/min.
        per_turn = _ax.TICKS_AX * 360.0 / _ax.RANGE_DEG_AX
        unit = _ax.SPEED_UNIT_RPM_AX * per_turn / 60.0
        top = (0, _ax.TICKS_AX - 1)
        return ModelInfo(name, number, "load", 1000.0, 1, family, top, unit, None)
    if family == "mx":
        unit = _ax.SPEED_UNIT_RPM_MX * _ax.TICKS_MX / 60.0
        acceleration = _ax.GOAL_ACCELERATION_UNIT_DEG_S2 * _ax.TICKS_MX / 360.0
        top = (0, _ax.TICKS_MX - 1)
        return ModelInfo(name, number, "load", 1000.0, 1, family, top, unit, acceleration)
    fields = {spec[0]: spec for spec in _x.fields(number)}
    if "present_current" in fields:
        return ModelInfo(name, number, "current", float(fields["current_limit"][5]))
    return ModelInfo(name, number, "load", 1000.0)


MODELS: dict[str, ModelInfo] = {
    name: _info(name, number, protocol, family) for name, number, protocol, family in _models.MODELS
}
"""Known models by canonical name (the ``model`` key of a head file, after
:func:`canonical_model`), both protocols."""


def canonical_model(key: str | int) -> str | None:
    """The canonical name of the model ``key`` names (a name, an alias such as "XL430" or
    "AX12", or a Model Number, in any case; ``dynamixel.models``), or None."""
    row = _models.find(key)
    return None if row is None else str(row[0])


def model_info(key: str | int) -> ModelInfo:
    """The :class:`ModelInfo` of the model ``key`` names (see :func:`canonical_model`);
    ValueError naming the input and the known models."""
    name = canonical_model(key)
    if name is None:
        raise ValueError(f"unknown model {key!r}; use one of {', '.join(MODELS)}")
    return MODELS[name]


MODELS_BY_NUMBER: dict[int, ModelInfo] = {
    m.model_number: m for m in MODELS.values() if m.protocol == 2
}
"""Protocol 2.0 models by Model Number (1.0's numbers are :func:`model_name`'s, by protocol)."""


PROFILE_TOPS: dict[str, int] = {
    "profile_velocity": 32767,
    "profile_acceleration": 32767,
    "moving_speed": 1023,  # joint mode; 1024..2047 is wheel mode's clockwise half
    "goal_acceleration": 254,
}
"""The highest value of each profile register (the control tables' ranges)."""


def profile_registers(
    model: str, velocity_limit: float, acceleration_limit: float
) -> dict[str, int]:
    """The registers, in write order, with which the servo's own controller keeps ``model``
    within ``velocity_limit`` (ticks/s) and ``acceleration_limit`` (ticks/s^2).

    X series and the PWM node: Profile Acceleration(108) and Profile Velocity(112) in the
    velocity-based profile (Drive Mode(10) bit 2 = 0): the servo plans a trapezoid (a
    triangle for a short move) toward each new goal from its present velocity. AX: Moving
    Speed(32) (the AX has no acceleration register); MX-28 (1.0): Moving Speed(32) and Goal
    Acceleration(73). Each value is the limit in the register's unit rounded down, so the
    servo never exceeds it, but at least 1 (0 means "no limit" in every one of them; a limit
    below one count, 15.6 ticks/s on the X series, is then exceeded by less than a count)
    and at most the register's top (a limit above it leaves the servo slower).
    """
    info = MODELS[model]
    wanted: dict[str, int] = {}
    if info.family in ("x", "node"):
        assert info.acceleration_unit is not None
        wanted["profile_acceleration"] = _count(acceleration_limit, info.acceleration_unit)
        wanted["profile_velocity"] = _count(velocity_limit, info.velocity_unit)
    else:
        wanted["moving_speed"] = _count(velocity_limit, info.velocity_unit)
        if info.acceleration_unit is not None:
            wanted["goal_acceleration"] = _count(acceleration_limit, info.acceleration_unit)
    return {reg: min(value, PROFILE_TOPS[reg]) for reg, value in wanted.items()}


def _count(limit: float, unit: float) -> int:
    if not limit > 0:
        raise ValueError(f"a profile limit must be positive, got {limit!r}")
    return max(1, math.floor(limit / unit))


def model_name(model_number: int, protocol: int = 2) -> str:
    """The model's name for a Model Number register value, or ``"unknown (N)"``."""
    return str(_models.name_of(model_number, protocol))


def hardware_error_names(status: int) -> list[str]:
    """Names of the bits set in a Hardware Error Status value (or 1.0 alarm bits)."""
    return [name for bit, name in HARDWARE_ERROR_BITS.items() if status & (1 << bit)]


def to_signed(value: int, nbytes: int) -> int:
    """Two's-complement interpretation of an unsigned register value."""
    bits = 8 * nbytes
    return value - (1 << bits) if value & (1 << (bits - 1)) else value


def from_direction_bit(value: int) -> int:
    """A Protocol 1.0 speed or load (magnitude in bits 0..9, bit 10 clockwise) as signed."""
    magnitude = value & (DIRECTION_BIT_1 - 1)
    return -magnitude if value & DIRECTION_BIT_1 else magnitude
