"""The controller's view of the Dynamixel control tables (Protocol 2.0 X series and the
project's PWM node).

The data is the device-side package's (``dynamixel/x_series.py``, the one X-series table,
and ``dynamixel/models.py``, the model numbers); this module only names the registers the
driver uses as ``(address, size)`` pairs and adds what only the controller needs: which
register 126 is on each model and its full-scale value (:class:`ModelInfo`).
"""

from __future__ import annotations

from dataclasses import dataclass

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

POSITION_CONTROL_MODE = 3
"""Operating Mode value of (single-turn) position control."""

TICKS_PER_TURN = _x.TICKS_PER_TURN
POSITION_RANGE = (0, TICKS_PER_TURN - 1)
"""Valid Goal Position range in position control mode."""

VELOCITY_UNIT_RPM = _x.VELOCITY_UNIT_RPM
"""Present Velocity unit: 0.229 rev/min per count on every X-series model here."""

TICKS_PER_S_PER_VELOCITY_UNIT = VELOCITY_UNIT_RPM * TICKS_PER_TURN / 60.0

HARDWARE_ERROR_BITS: dict[int, str] = dict(_x.HARDWARE_ERROR_BITS)
"""Bits of Hardware Error Status (address 70) and their names."""


@dataclass(frozen=True)
class ModelInfo:
    """What the controller needs to know about one servo model.

    ``effort_full_scale`` is the raw value of register 126 that counts as full effort
    (1.0): 1000 for Present Load (0.1 % units), the factory Current Limit for current
    models.
    """

    name: str
    model_number: int
    effort_register: str  # "load" or "current"
    effort_full_scale: float


def _info(name: str, number: int, family: str) -> ModelInfo:
    if family == "node":
        # The PWM servo node: X-series layout, no load sensor (register 126 reads 0).
        return ModelInfo(name, number, "load", 1000.0)
    fields = {spec[0]: spec for spec in _x.fields(number)}
    if "present_current" in fields:
        return ModelInfo(name, number, "current", float(fields["current_limit"][5]))
    return ModelInfo(name, number, "load", 1000.0)


MODELS: dict[str, ModelInfo] = {
    name: _info(name, number, family)
    for name, number, protocol, family in _models.MODELS
    if protocol == 2
}
"""Known Protocol 2.0 models by name (the ``model`` key of a head file)."""

MODELS_BY_NUMBER: dict[int, ModelInfo] = {m.model_number: m for m in MODELS.values()}


def model_name(model_number: int) -> str:
    """The model's name for a Model Number register value, or ``"unknown (N)"``."""
    return str(_models.name_of(model_number, 2))


def hardware_error_names(status: int) -> list[str]:
    """Names of the bits set in a Hardware Error Status value."""
    return [name for bit, name in HARDWARE_ERROR_BITS.items() if status & (1 << bit)]


def to_signed(value: int, nbytes: int) -> int:
    """Two's-complement interpretation of an unsigned register value."""
    bits = 8 * nbytes
    return value - (1 << bits) if value & (1 << (bits - 1)) else value
