"""What the simulator knows about one servo model: its control table and its physics."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from sim.models.x_series import FieldSpec

# Unit conversions of the X-series registers (e-manual, Profile Velocity(112) and
# Profile Acceleration(108)): 4096 ticks a revolution.
TICKS_PER_REV = 4096
VELOCITY_UNIT_RPM = 0.229
ACCELERATION_UNIT_RPM2 = 214.577
TICKS_PER_S_PER_VELOCITY_UNIT = VELOCITY_UNIT_RPM * TICKS_PER_REV / 60.0
TICKS_PER_S2_PER_ACCELERATION_UNIT = ACCELERATION_UNIT_RPM2 * TICKS_PER_REV / 3600.0


@dataclass(frozen=True)
class ServoModel:
    """One Dynamixel model: control table (data from the e-manual) plus physical figures.

    The electrical and speed figures are the e-manual's specification table at the
    recommended voltage. The figures marked *assumption* are not published by ROBOTIS;
    they are chosen so the simulated servo behaves plausibly and are documented in
    ``sim/README.md``.
    """

    name: str
    model_number: int
    fields: tuple[FieldSpec, ...]
    baud_rates: Mapping[int, int]  # Baud Rate(8) register value -> bits per second
    source: str
    nominal_voltage_v: float
    no_load_speed_rpm: float
    stall_torque_nm: float
    stall_current_a: float
    # "present_load" (0.1 % of max output) or "present_current" (current_unit_ma units).
    load_register: str
    current_unit_ma: float | None
    aliases: tuple[str, ...] = ()
    # assumption: time constant of the position loop at the default Position P Gain.
    position_time_constant_s: float = 0.02
    # assumption: position error (ticks) at which the position loop saturates (100 % load).
    saturation_error_ticks: float = 60.0
    # assumption: seconds of saturated output before the overload error trips.
    overload_time_s: float = 1.0
    # assumption: first-order thermal model, steady rise at 100 % load and time constant.
    thermal_rise_at_stall_c: float = 90.0
    thermal_time_constant_s: float = 240.0
    # assumption: with torque off the horn settles to its rest position this fast.
    limp_time_constant_s: float = 0.25
    extra: Mapping[str, float] = field(default_factory=dict)

    @property
    def max_speed_ticks(self) -> float:
        """No-load speed in ticks per second: the fastest the horn can move."""
        return self.no_load_speed_rpm * TICKS_PER_REV / 60.0

    def baud_register(self, baudrate: int) -> int:
        """The Baud Rate(8) value for ``baudrate``; ValueError naming the supported rates."""
        for value, rate in self.baud_rates.items():
            if rate == baudrate:
                return value
        rates = ", ".join(str(r) for r in sorted(self.baud_rates.values()))
        raise ValueError(f"{self.name} does not support {baudrate} bps; it supports {rates}")
