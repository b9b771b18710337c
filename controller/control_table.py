"""Control-table data of the Dynamixel X-series models the head uses (Protocol 2.0).

Source: ROBOTIS e-Manual, "Control Table" sections of XM430-W350-T, XL430-W250-T and
XL330-M288-T (https://emanual.robotis.com/docs/en/dxl/x/), and the project's PWM node
(``firmware_proto/node_table.py``), which copies the X-series layout. They share one layout
for every register used here; the models differ in the unit of register 126 (Present Load
for the XL430, Present Current for the XM430 and XL330) and in model number.
"""

from __future__ import annotations

from dataclasses import dataclass

# --- EEPROM area (write only with Torque Enable = 0) ---------------------------------------
MODEL_NUMBER = (0, 2)
FIRMWARE_VERSION = (6, 1)
OPERATING_MODE = (11, 1)
VELOCITY_LIMIT = (44, 4)
MAX_POSITION_LIMIT = (48, 4)
MIN_POSITION_LIMIT = (52, 4)

# --- RAM area -------------------------------------------------------------------------------
TORQUE_ENABLE = (64, 1)
HARDWARE_ERROR_STATUS = (70, 1)
PROFILE_VELOCITY = (112, 4)
GOAL_POSITION = (116, 4)
PRESENT_LOAD = (126, 2)  # "Present Current" on current-sensing models; same address
PRESENT_VELOCITY = (128, 4)
PRESENT_POSITION = (132, 4)
PRESENT_TEMPERATURE = (146, 1)  # degrees Celsius

# One sync read covers load, velocity and position: addresses 126 .. 135.
STATE_BLOCK = (126, 10)

POSITION_CONTROL_MODE = 3
"""Operating Mode value of (single-turn) position control."""

TICKS_PER_TURN = 4096
POSITION_RANGE = (0, 4095)
"""Valid Goal Position range in position control mode."""

VELOCITY_UNIT_RPM = 0.229
"""Present Velocity unit: 0.229 rev/min per count on every X-series model here."""

TICKS_PER_S_PER_VELOCITY_UNIT = VELOCITY_UNIT_RPM * TICKS_PER_TURN / 60.0

HARDWARE_ERROR_BITS: dict[int, str] = {
    0: "input_voltage",
    2: "overheating",
    3: "motor_encoder",
    4: "electrical_shock",
    5: "overload",
}
"""Bits of Hardware Error Status (address 70) and their names."""


@dataclass(frozen=True)
class ModelInfo:
    """What the controller needs to know about one servo model.

    ``effort_full_scale`` is the raw value of register 126 that counts as full effort
    (1.0): 1000 for Present Load (0.1 % units), the default Current Limit for current
    models.
    """

    name: str
    model_number: int
    effort_register: str  # "load" or "current"
    effort_full_scale: float


MODELS: dict[str, ModelInfo] = {
    "XM430-W350-T": ModelInfo("XM430-W350-T", 1020, "current", 1193.0),
    "XM430-W210-T": ModelInfo("XM430-W210-T", 1030, "current", 1193.0),
    "XL430-W250-T": ModelInfo("XL430-W250-T", 1060, "load", 1000.0),
    "XL330-M288-T": ModelInfo("XL330-M288-T", 1200, "current", 1750.0),
    "XL330-M077-T": ModelInfo("XL330-M077-T", 1190, "current", 1750.0),
    # The project's PWM servo node (firmware_proto/node_table.py): X-series layout, no load
    # sensor (register 126 reads 0).
    "TH-PWM-NODE": ModelInfo("TH-PWM-NODE", 30001, "load", 1000.0),
}
"""Known models by name (the ``model`` key of a head file)."""

MODELS_BY_NUMBER: dict[int, ModelInfo] = {m.model_number: m for m in MODELS.values()}


def model_name(model_number: int) -> str:
    """The model's name for a Model Number register value, or ``"unknown (N)"``."""
    info = MODELS_BY_NUMBER.get(model_number)
    return info.name if info else f"unknown ({model_number})"


def hardware_error_names(status: int) -> list[str]:
    """Names of the bits set in a Hardware Error Status value."""
    return [name for bit, name in HARDWARE_ERROR_BITS.items() if status & (1 << bit)]


def to_signed(value: int, nbytes: int) -> int:
    """Two's-complement interpretation of an unsigned register value."""
    bits = 8 * nbytes
    return value - (1 << bits) if value & (1 << (bits - 1)) else value
