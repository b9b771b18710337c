"""The head file's ``[bus]`` table: :class:`BusConfig` and the values its keys may take."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from controller.config.base import ConfigError
from controller.config.fields import setting, validate

ExitAction = Literal["hold", "neutral", "torque_off"]
EXIT_ACTIONS: tuple[str, ...] = ("hold", "neutral", "torque_off")

HardwareErrorAction = Literal["limp", "reboot"]
HARDWARE_ERROR_ACTIONS: tuple[str, ...] = ("limp", "reboot")
"""What a servo reporting a hardware error gets: left limp (lost for the run), or rebooted
after ``reboot_cooldown_s`` (Protocol 2.0 REBOOT; 1.0 has none, and writing Torque Limit(34)
back clears an overload alarm), its limits written again and its torque restored."""

PROTOCOLS: tuple[float, ...] = (1.0, 2.0)

SDK_BAUDRATES: tuple[int, ...] = (
    9600,
    19200,
    38400,
    57600,
    115200,
    230400,
    460800,
    500000,
    576000,
    921600,
    1000000,
    1152000,
    2000000,
    2500000,
    3000000,
    3500000,
    4000000,
)
"""Baud rates dynamixel-sdk's PortHandler accepts."""

MAX_LATENCY_TIMER_MS = 255.0
"""An FTDI adapter's latency timer is 1..255 ms; nothing needs a longer receive allowance."""

MIN_WATCHDOG_FRAMES = 5
"""A Bus Watchdog shorter than this many frame periods would trip on a late frame."""


_ACTION = "unknown action {value!r}"
_BOTH = "protocol = 2.0 (X series) or protocol = 1.0 (AX-12A, AX-18A, MX-28)"


@dataclass(frozen=True)
class BusConfig:
    """The serial bus: ``port`` is ``"sim"`` or a device path such as ``/dev/ttyUSB0``.

    ``latency_timer_ms`` is the receive allowance dynamixel-sdk adds to every packet
    timeout (16 ms suits an FTDI adapter at its default latency timer; a pty needs far
    less; at most 255). It bounds every bus call: one attempt waits at most the packet's
    wire time plus ``2 * latency_timer_ms + 2`` ms. ``retries`` is how many times a failed
    transaction is repeated; a servo that fails ``lost_after`` frames in a row is marked
    lost and skipped.

    ``protocol`` is 1.0 (AX-12A, AX-18A, MX-28) or 2.0 (X series, the PWM node): one wire
    runs one protocol, so every servo's model must speak it.

    Recovery (:mod:`controller.recovery`): a servo lost to silence is pinged every
    ``rejoin_interval_s`` (0: never) and rejoins when it answers; one with a hardware error
    is left limp, or with ``on_hardware_error = "reboot"`` rebooted ``reboot_cooldown_s``
    after the error, at most ``max_recoveries`` times a run. A servo rejoins at most
    ``max_rejoins_per_minute`` times in any 60 s; lost again past that, it stays lost.

    ``fast_read``: on a Protocol 2.0 bus of X-series servos, read the state with one
    FAST_SYNC_READ (or FAST_BULK_READ where the models' Indirect Data addresses differ) of
    position, velocity, load and temperature through Indirect Data; false: plain sync read.

    ``exit_deadline_s`` bounds the exit policy (``on_exit``/``on_fault``): each servo is
    retried until it confirms its torque state or the deadline passes. ``allow_degraded``
    lets the head run (exit status 0) when a servo cannot be set up; by default that is
    an error after the run.

    ``bus_watchdog_ms``: the X series' Bus Watchdog(98) (:mod:`controller.bus_watchdog`),
    written at connect and cleared at close: a servo that hears nothing from the controller
    this long stops where it is (0: off). A multiple of 20 ms, at most 2540, and at least
    :data:`MIN_WATCHDOG_FRAMES` frame periods (and 100 ms) so normal traffic never trips it.
    """

    port: str = setting(
        "sim",
        check=lambda v: isinstance(v, str) and bool(v),
        problem="must be 'sim' or a device path, got {value!r}",
        fix='set port = "sim" or port = "/dev/ttyUSB0"',
        allowed='"sim" or a device path',
        doc="the serial port",
    )
    baudrate: int = setting(
        1_000_000,
        kind=int,
        choices=SDK_BAUDRATES,
        problem="{value} is not a rate dynamixel-sdk accepts",
        allowed="a rate dynamixel-sdk accepts (9600 .. 4000000)",
        doc="bits per second",
    )
    protocol: float = setting(
        2.0,
        choices=PROTOCOLS,
        refuse_bool=True,
        typename="float",
        problem="Protocol 1.0 and 2.0 are supported, got {value!r}",
        fix="set " + _BOTH,
        coerce=float,
        doc="2.0: the X series and the PWM node; 1.0: AX-12A, AX-18A, MX-28 (every servo's "
        "model must speak it)",
    )
    update_rate_hz: float = setting(
        50.0,
        kind=float,
        low=1.0,
        high=1000.0,
        fix="use 10 to 200 (50 is the default)",
        doc="servo frames a second",
    )
    # RUF009 cannot tell that setting() is a dataclasses.field (for a Literal annotation).
    on_exit: ExitAction = setting(  # noqa: RUF009
        "neutral", choices=EXIT_ACTIONS, problem=_ACTION, doc="what the servos do at the end"
    )
    on_fault: ExitAction = setting(  # noqa: RUF009
        "hold", choices=EXIT_ACTIONS, problem=_ACTION, doc="what the servos do after a fault"
    )
    latency_timer_ms: float = setting(
        16.0,
        kind=float,
        low=0.0,
        high=MAX_LATENCY_TIMER_MS,
        fix="use the adapter's latency timer: 16 for an FTDI default, 1 after tuning it",
        doc="receive allowance dynamixel-sdk adds to every packet timeout",
    )
    retries: int = setting(1, kind=int, low=0, high=10, doc="repeats of a failed transaction")
    lost_after: int = setting(
        3, kind=int, low=1, high=1000, doc="frames in a row a servo may fail before it is lost"
    )
    exit_deadline_s: float = setting(
        2.0,
        kind=float,
        low=0.1,
        high=30.0,
        doc="how long the exit policy retries each servo",
    )
    allow_degraded: bool = setting(
        False,
        kind=bool,
        fix="set allow_degraded = true to let the head run without a servo that fails setup",
        doc="true: a servo that cannot be set up is a warning; false: exit 1 after the run",
    )
    on_hardware_error: HardwareErrorAction = setting(  # noqa: RUF009
        "limp",
        choices=HARDWARE_ERROR_ACTIONS,
        problem=_ACTION,
        doc="a servo with a hardware error is left limp, or rebooted",
    )
    reboot_cooldown_s: float = setting(
        2.0,
        kind=float,
        low=0.0,
        high=600.0,
        fix="give the servo time to cool: 1 to 30 s",
        doc="seconds from the error to the reboot",
    )
    max_recoveries: int = setting(
        3, kind=int, low=0, high=100, doc="reboots a run (on_hardware_error = reboot)"
    )
    rejoin_interval_s: float = setting(
        0.5,
        kind=float,
        low=0.0,
        high=60.0,
        fix="ping a lost servo every 0.2 to 2 s (0: never)",
        doc="seconds between pings of a lost servo (0: never)",
    )
    max_rejoins_per_minute: int = setting(
        5,
        kind=int,
        low=0,
        high=1000,
        doc="the most times one servo may rejoin in any 60 s; past that it stays lost",
    )
    fast_read: bool = setting(
        True,
        kind=bool,
        fix="set fast_read = false to read the servos by plain sync read",
        doc="one FAST_SYNC_READ of the state through Indirect Data (X series); false: sync read",
    )
    bus_watchdog_ms: int = setting(
        500,
        kind=int,
        low=0,
        high=2540,
        allowed="0 (off), or 100 .. 2540 in 20 ms steps and at least five frame periods",
        doc="the X series' Bus Watchdog: a servo that hears nothing this long stops",
    )

    def __post_init__(self) -> None:
        validate(self)
        self._check_watchdog()

    def _check_watchdog(self) -> None:
        fix = "use 0 (off) or a multiple of 20 ms from 100 to 2540 (500 is the default)"
        value = self.bus_watchdog_ms
        if value % 20:
            raise ConfigError("bus_watchdog_ms", f"{value} is not in 20 ms steps", fix)
        shortest = max(100.0, MIN_WATCHDOG_FRAMES * 1000.0 / self.update_rate_hz)
        if 0 < value < shortest:
            raise ConfigError(
                "bus_watchdog_ms",
                f"{value} ms would trip between frames at {self.update_rate_hz:g} Hz "
                f"(at least {shortest:g} ms)",
                fix,
            )

    @property
    def protocol_number(self) -> int:
        """1 or 2."""
        return int(self.protocol)

    @property
    def period(self) -> float:
        """Seconds between servo frames."""
        return 1.0 / self.update_rate_hz
