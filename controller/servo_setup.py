"""Setting one servo up at connect, on any :class:`~controller.bus.Bus`: the procedure only.

:func:`setup_servo` pings the servo, checks its model and hardware error status, and writes
its position limits (:func:`write_position_limits`: the registers the bus names,
:meth:`~controller.bus.Bus.limit_registers`; on the X series Operating Mode and Min/Max
Position Limit, EEPROM registers, so torque goes off first; on Protocol 1.0 AX/MX servos
CW/CCW Angle Limit, whose EEPROM only Lock(47) locks, so torque stays as it is), then its
velocity and acceleration limits into its own profile (:func:`write_profile`; after the
limits, because writing Operating Mode resets the X series' profile to 0). A servo
lost during those writes would be left limp: it gets its torque back as it was before,
confirmed by reading it back (:func:`~controller.exit_policy.settle`), and the failure
records the state it is in.

A signal (Ctrl-C, SIGTERM) can end setup between any two statements, inside a transaction
too. What a servo's setup has done so far is therefore kept in a :class:`SetupProgress` the
caller owns, written *before* each step that changes the servo: its Torque Enable as found,
and whether a Torque Enable = 0 went out. Whatever way setup ends, the exit policy puts the
torque of every servo in :attr:`SetupProgress.to_restore` back as it was.
"""

from __future__ import annotations

from dataclasses import dataclass

from controller import control_table as ct
from controller.bus import Bus, ServoError, SetupFailure
from controller.config import ServoConfig
from controller.exit_policy import settle


@dataclass
class SetupProgress:
    """How far one servo's setup got (see the module docstring).

    ``before``: Torque Enable as read before anything was written (None: not read yet).
    ``switched_off``: a Torque Enable = 0 was sent for the EEPROM writes (from the moment it
    is about to go out, acknowledged or not); ``acknowledged_off``: the servo acknowledged it.
    """

    before: bool | None = None
    switched_off: bool = False
    acknowledged_off: bool = False

    @property
    def to_restore(self) -> bool:
        """True if the servo had torque before and setup may have switched it off."""
        return self.before is True and self.switched_off


def write_position_limits(
    bus: Bus,
    name: str,
    low: int,
    high: int,
    retries: int,
    progress: SetupProgress | None = None,
) -> bool:
    """Position control within ``[low, high]``; True if anything was written (read back).

    Where the EEPROM needs it (:attr:`~controller.bus.Bus.eeprom_needs_torque_off`) torque
    goes off first when a write is needed, and stays off (``progress`` records it, before
    the write goes out and once it is acknowledged). A Protocol 1.0 servo whose EEPROM is
    locked (Lock(47) = 1, until power-off) fails with kind ``eeprom_locked``.
    """
    wanted = bus.limit_registers(low, high)
    current = {reg: bus.read_register(name, reg, retries=retries) for reg in wanted}
    if current == wanted:
        return False
    if bus.eeprom_needs_torque_off:
        _torque_off_for_eeprom(bus, name, retries, progress)
    elif bus.read_register(name, "lock", retries=retries):
        raise ServoError(
            name,
            "eeprom_locked",
            "its EEPROM is locked (Lock(47) = 1) and the angle limits cannot be written; "
            "power the servo off and on to unlock it",
        )
    _write_confirmed(bus, name, wanted, retries, ("position limits", "limit_write_failed"), current)
    return True


def _torque_off_for_eeprom(
    bus: Bus, name: str, retries: int, progress: SetupProgress | None
) -> None:
    """Torque off before an EEPROM write, recorded in ``progress`` before it goes out (an
    interrupt may come mid-transaction) and once it is acknowledged."""
    if progress is not None:
        progress.switched_off = True
    bus.write_register(name, "torque_enable", 0, retries=retries)
    if progress is not None:
        progress.acknowledged_off = True


def _write_confirmed(
    bus: Bus,
    name: str,
    wanted: dict[str, int],
    retries: int,
    what: tuple[str, str],
    current: dict[str, int] | None = None,
) -> dict[str, int]:
    """Write ``wanted`` (where ``current`` differs) and read it back; ServoError of kind
    ``what[1]`` naming ``what[0]`` if the servo holds something else."""
    for reg, value in wanted.items():
        if current is None or current[reg] != value:
            bus.write_register(name, reg, value, retries=retries)
    readback = {reg: bus.read_register(name, reg, retries=retries) for reg in wanted}
    if readback != wanted:
        raise ServoError(name, what[1], f"{what[0]} read back {readback}, wrote {wanted}")
    return readback


def write_profile(
    bus: Bus, servo: ServoConfig, retries: int, progress: SetupProgress | None = None
) -> dict[str, int]:
    """Make the servo's own controller hold ``servo``'s velocity and acceleration limits;
    returns the profile registers as read back (ServoError ``profile_write_failed`` if
    they differ from what was written).

    Values: :func:`controller.control_table.profile_registers`. X series: Drive Mode(10)
    bit 2 cleared (velocity-based profile: a time-based one would read the registers as
    milliseconds), an EEPROM write, so torque goes off first where it is needed
    (``progress`` records it); Profile Velocity no higher than the servo's
    Velocity Limit(44), which it may not exceed (e-manual, "Profile Velocity"). The PWM node
    (``firmware_proto``) has no Drive Mode: its profile is velocity-based only, so that
    write is skipped; it caps Profile Velocity by its calibrated Velocity Limit too. The
    profile registers are RAM: written again after a reboot or a rejoin
    (:mod:`controller.recovery`).
    """
    name = servo.name
    family = ct.MODELS[servo.model].family
    wanted = ct.profile_registers(servo.model, servo.velocity_limit, servo.acceleration_limit)
    if family == "x":
        mode = bus.read_register(name, "drive_mode", retries=retries)
        if mode & ct.DRIVE_MODE_TIME_BASED:
            if bus.eeprom_needs_torque_off:
                _torque_off_for_eeprom(bus, name, retries, progress)
            velocity_based = mode & ~ct.DRIVE_MODE_TIME_BASED
            bus.write_register(name, "drive_mode", velocity_based, retries=retries)
            back = bus.read_register(name, "drive_mode", retries=retries)
            if back != velocity_based:
                raise ServoError(
                    name,
                    "profile_write_failed",
                    f"Drive Mode read back {back}, wrote {velocity_based}",
                )
    if "profile_velocity" in wanted:
        cap = bus.read_register(name, "velocity_limit", retries=retries)
        if cap > 0:
            wanted["profile_velocity"] = min(wanted["profile_velocity"], cap)
    return _write_confirmed(bus, name, wanted, retries, ("profile", "profile_write_failed"))


def setup_servo(
    bus: Bus,
    servo: ServoConfig,
    *,
    retries: int,
    deadline_s: float,
    progress: SetupProgress | None = None,
) -> tuple[bool, SetupFailure | None, str]:
    """Set ``servo`` up; ``(limits written, failure or None, fault kind of the failure)``.

    Transaction faults are counted in ``bus.faults`` as they happen; the caller marks a
    failed servo lost. ``progress`` (the caller's, so an interrupt cannot lose it) records
    the torque state found and any change made to it.
    """
    progress = SetupProgress() if progress is None else progress
    name = servo.name
    try:
        number = bus.ping(name, retries=retries)
    except ServoError as exc:
        bus.faults.add(exc.kind, name, str(exc))
        reason = f"no answer at connect ({exc.kind})"
        return False, SetupFailure(name, "ping", reason, "unknown", False), "servo_lost"
    info = ct.MODELS[servo.model]
    if number != info.model_number:
        found = ct.model_name(number, info.protocol)
        reason = f"ID {servo.id} is a {found}, the head says {servo.model}"
        return False, SetupFailure(name, "model", reason, "unknown", False), "model_mismatch"
    try:
        status = bus.read_register(name, "hardware_error_status", retries=retries, alert_ok=True)
    except ServoError as exc:
        bus.faults.add(exc.kind, name, str(exc))
        reason = f"its hardware error status could not be read ({exc.kind})"
        return False, SetupFailure(name, "hardware_error", reason, "unknown", False), "servo_lost"
    errors = ct.hardware_error_names(status)
    if errors:
        failure = SetupFailure(name, "hardware_error", ",".join(errors), "unknown", False)
        return False, failure, "hardware_error"
    try:
        progress.before = bool(bus.read_register(name, "torque_enable", retries=retries))
        written = write_position_limits(bus, name, servo.min, servo.max, retries, progress)
        write_profile(bus, servo, retries, progress)
        return written, None, ""
    except ServoError as exc:
        bus.faults.add(exc.kind, name, str(exc))
        kind = exc.kind
    # Torque may have gone off for the EEPROM writes: put it back as it was, confirmed.
    before = progress.before
    known = "off" if progress.acknowledged_off else "unknown" if before is None else _state(before)
    state = settle(bus, {name: before}, deadline_s=deadline_s, known={name: known})[name]
    if state.confirmed and before is not None and state.torque == _state(before):
        progress.switched_off = False  # back as it was: nothing left to restore
    reason = f"setup failed ({kind}) while writing position limits"
    failure = SetupFailure(name, "limits", reason, state.torque, state.confirmed)
    return False, failure, "servo_lost"


def _state(on: bool) -> str:
    return "on" if on else "off"
