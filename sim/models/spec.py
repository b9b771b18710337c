"""What the simulator knows about one servo model: its control table and its physics.

The control table is the device-side package's (``dynamixel.models``): one table per
model family, as data citing the e-manual. This module adds what only a simulation needs:
the physical figures and how the registers' units map to ticks and seconds.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from dynamixel import models, x_series
from dynamixel.control_table import ControlTable
from dynamixel.protocols import DeviceProtocol, device_protocol


@dataclass(frozen=True)
class ServoModel:
    """One Dynamixel model: its control table (``dynamixel``) plus physical figures.

    The electrical and speed figures are the e-manual's specification table at the
    recommended voltage. The figures marked *assumption* are not published by ROBOTIS;
    they are chosen so the simulated servo behaves plausibly and are documented in
    ``sim/README.md``.

    ``ticks_per_rev`` is the encoder resolution over a full turn (an AX covers 1024 ticks
    over 300 degrees: 1228.8 a turn); ``velocity_unit_rpm`` the unit of its speed
    registers (Profile Velocity on the X series, Moving Speed on AX/MX).
    """

    name: str
    model_number: int
    source: str
    nominal_voltage_v: float
    no_load_speed_rpm: float
    stall_torque_nm: float
    stall_current_a: float
    # "present_load" (0.1 % of max output) or "present_current" (current_unit_ma units).
    load_register: str
    current_unit_ma: float | None
    aliases: tuple[str, ...] = ()
    ticks_per_rev: float = float(x_series.TICKS_PER_TURN)
    velocity_unit_rpm: float = x_series.VELOCITY_UNIT_RPM
    # assumption: time constant of the position loop at the default P gain.
    position_time_constant_s: float = 0.02
    # assumption: seconds of saturated output before the overload error trips.
    overload_time_s: float = 1.0
    # assumption: first-order thermal model, steady rise at 100 % load and time constant.
    thermal_rise_at_stall_c: float = 90.0
    thermal_time_constant_s: float = 240.0
    # assumption: with torque off the horn settles to its rest position this fast.
    limp_time_constant_s: float = 0.25
    fields: tuple[tuple[object, ...], ...] = field(init=False, repr=False, compare=False)
    protocol: int = field(init=False)
    # The protocol object: baud-rate rules and everything else the protocol decides.
    wire: DeviceProtocol = field(init=False, repr=False, compare=False)
    # Baud Rate register value -> bits per second; computed once (hears() runs per packet).
    baud_rates: dict[int, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        row = models.find(self.name)
        if row is None or row[1] != self.model_number:
            raise ValueError(f"{self.name} ({self.model_number}) is not in dynamixel.models")
        object.__setattr__(self, "fields", models.fields(self.name))
        object.__setattr__(self, "protocol", row[2])
        object.__setattr__(self, "wire", device_protocol(row[2]))
        rates = self.wire.baud_rates(self.model_number)
        object.__setattr__(self, "baud_rates", {v: r for v, r in rates.items() if r})

    @property
    def max_speed_ticks(self) -> float:
        """No-load speed in ticks per second: the fastest the horn can move."""
        return self.no_load_speed_rpm * self.ticks_per_rev / 60.0

    @property
    def velocity_unit_ticks(self) -> float:
        """One count of the speed registers in ticks per second."""
        return self.velocity_unit_rpm * self.ticks_per_rev / 60.0

    @property
    def centre(self) -> float:
        """The middle of the position range, where a fresh servo's horn is assumed."""
        # Goal Position runs 0..1023 over an AX's 300 degrees, 0..4095 over a full turn.
        return 512.0 if self.ticks_per_rev < x_series.TICKS_PER_TURN else 2048.0

    def new_table(self) -> ControlTable:
        """A fresh control table at factory values."""
        return ControlTable(self.fields, **models.table_options(self.name))

    def line_rate(self, register: int) -> int:
        """Bits per second of a Baud Rate register value (0 if the model has none)."""
        return self.baud_rates.get(register, 0)

    def hears(self, register: int, line_bps: int) -> bool:
        """Whether a servo at Baud Rate ``register`` hears a line at ``line_bps``.

        Protocol 1.0 rates are 2 Mbps / (value + 1): a UART hears a line within 3 % of it
        (57600 bps reaches an MX at 57142). The X series' rates are exact.
        """
        rate = self.line_rate(register)
        if not rate:
            return False
        return self.wire.hears(rate, line_bps)

    def baud_register(self, baudrate: int) -> int:
        """The Baud Rate value for ``baudrate``; ValueError naming the supported rates."""
        try:
            return self.wire.baud_value(baudrate, self.model_number, self.baud_rates)
        except ValueError:
            hint = self.wire.baud_hint(self.baud_rates)
            raise ValueError(f"{self.name} does not run at {baudrate} bps; {hint}") from None
