"""What every servo-bus driver shares, whatever its protocol: names, lost servos, setup, torque.

:class:`ServoBus` keeps the head's bookkeeping (which servos are active or lost, failure
streaks, setup failures, the fault log) and implements the parts of :class:`~controller.bus.Bus`
that are sequences of register transactions (setup at connect, torque, hardware errors,
recovery of lost servos: :mod:`controller.recovery`). A driver
(:class:`controller.dxl.DynamixelBus`, Protocol 1.0 and 2.0) subclasses it and supplies
the transactions themselves: ``read_register``, ``write_register``, ``ping``,
``write_goals``, ``read_states`` (which calls :meth:`ServoBus.recover` with each read) and
``_close_port``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence

from controller import control_table as ct
from controller.bus import Bus, BusDisconnected, FaultLog, ServoError, SetupFailure
from controller.config import BusConfig, ServoConfig
from controller.recovery import Recovery
from controller.servo_setup import (
    SetupProgress,
    setup_servo,
    write_position_limits,
    write_profile,
)

log = logging.getLogger(__name__)

SETUP_RETRIES = 8
"""Setup and torque changes are rare and matter: at least this many retries (a frame gets
``BusConfig.retries``), so a bus losing half its replies still sets a servo up."""


class ServoBus(Bus):
    """The protocol-independent half of a driver for ``servos`` on the bus ``config``
    describes (on ``port``, default its ``port``); ``label`` names them in messages (the
    head's name)."""

    def __init__(
        self,
        config: BusConfig,
        servos: Sequence[ServoConfig],
        *,
        port: str | None = None,
        label: str = "head",
        torque_off_on_close: bool = True,
        clock: Callable[[], float] | None = None,
    ) -> None:
        self._config = config
        self._servo_list = tuple(servos)
        self._names = tuple(s.name for s in self._servo_list)
        self.label = label
        self.port_name = port or config.port
        self.torque_off_on_close = torque_off_on_close
        self.faults = FaultLog()
        self.limits_written: list[str] = []
        self._clock = clock
        self._servos: dict[str, ServoConfig] = {s.name: s for s in self._servo_list}
        self._lost: set[str] = set()
        self._streak: dict[str, int] = {s.name: 0 for s in self._servo_list}
        self._setup_failures: list[SetupFailure] = []
        # Each servo's setup so far (its torque found, a torque-off sent), until the run
        # sets its torque itself: an interrupted setup is undone from these.
        self._setup_progress: dict[str, SetupProgress] = {}
        self._closed = False
        self.reads_deferred = 0
        """Servo reads not made for lack of the frame's time (:meth:`frame_budget`)."""
        self.recovery = Recovery(self, clock or time.monotonic)

    @property
    def config(self) -> BusConfig:
        """The ``[bus]`` table this bus runs by (callers read it here, not on a head)."""
        return self._config

    @property
    def servos(self) -> tuple[ServoConfig, ...]:
        """The servos' configs, in the head's order."""
        return self._servo_list

    def servo(self, name: str) -> ServoConfig:
        """The config of the servo called ``name`` (ValueError naming the servos if none)."""
        try:
            return self._servos[name]
        except KeyError:
            raise ValueError(
                f"head {self.label!r} has no servo {name!r}; it has {self.names}"
            ) from None

    @property
    def names(self) -> tuple[str, ...]:
        return self._names

    @property
    def active(self) -> tuple[str, ...]:
        return tuple(n for n in self.names if n not in self._lost)

    @property
    def lost(self) -> tuple[str, ...]:
        return tuple(n for n in self.names if n in self._lost)

    @property
    def setup_failures(self) -> tuple[SetupFailure, ...]:
        return tuple(self._setup_failures)

    @property
    def setup_retries(self) -> int:
        """Retries of setup and torque transactions."""
        return max(SETUP_RETRIES, self.config.retries)

    def _now(self) -> float:
        return self._clock() if self._clock else time.monotonic()

    def _id(self, name: str) -> int:
        try:
            return self._servos[name].id
        except KeyError:
            raise ValueError(f"no servo {name!r}; the head has {self.names}") from None

    def _fault(self, exc: ServoError) -> None:
        self.faults.add(exc.kind, exc.servo, str(exc), self._now())

    def mark_lost(self, name: str, reason: str, *, silent: bool = False) -> None:
        """Stop using servo ``name`` (warned about and counted as a ``servo_lost`` fault).

        A servo lost to ``silent`` failures is pinged again (:mod:`controller.recovery`).
        """
        if name in self._lost:
            return
        self._lost.add(name)
        log.warning("servo %s lost (%s); the rest of the head carries on", name, reason)
        now = self._now()
        self.faults.add("servo_lost", name, reason, now)
        self.recovery.note("servo_lost", name, reason, now)
        if silent:
            self.recovery.lost_to_silence(name)
        if not self.active:
            raise BusDisconnected(
                f"no servo answers on {self.port_name} any more (last: {name}, {reason}); "
                "is the bus unpowered? (the port itself is still there)"
            )

    def _failed(self, exc: ServoError) -> None:
        """Count a servo's failed transaction; lose it after a hardware error or a streak."""
        self._fault(exc)
        if exc.kind == "hardware_alert":
            try:
                bits = self.read_hardware_error(exc.servo)
            except ServoError:
                bits = []
            text = ",".join(bits) or "unknown"
            now = self._now()
            self.faults.add("hardware_error", exc.servo, text, now)
            self.recovery.note("hardware_error", exc.servo, text, now)
            self.recovery.hardware_error(exc.servo, text)
            self.mark_lost(exc.servo, f"hardware error {text}")
            return
        self._streak[exc.servo] += 1
        if self._streak[exc.servo] >= self.config.lost_after:
            self.mark_lost(
                exc.servo,
                f"{self._streak[exc.servo]} failures in a row ({exc.kind})",
                silent=exc.kind in ("timeout", "corrupt", "rx_fail", "mismatched_reply"),
            )

    def _ok(self, name: str) -> None:
        self._streak[name] = 0

    def rejoin(self, name: str) -> None:
        """Use servo ``name`` again (:mod:`controller.recovery` has restored it)."""
        self._lost.discard(name)
        self._streak[name] = 0

    def recover(self) -> bool:
        """Give lost servos whose time has come their try at rejoining; True if any was due.

        In a frame, only while its budget leaves time for a reply (otherwise the driver
        makes it the next frame's first transaction, before the states)."""
        if self._closed or not self.has_frame_time() or not self.recovery.due():
            return False
        self.recovery.step()
        return True

    def take_rejoined(self) -> dict[str, float]:
        """Servos that rejoined since the last call, with their measured positions."""
        return self.recovery.take_rejoined()

    def read_hardware_error(self, name: str) -> list[str]:
        status = self.read_register(name, "hardware_error_status", alert_ok=True)
        return ct.hardware_error_names(status)

    def limp_reason(self, name: str, *, retries: int | None = None) -> str:
        status = self.read_register(name, "hardware_error_status", retries=retries, alert_ok=True)
        errors = ct.hardware_error_names(status)
        return f"hardware error {','.join(errors)}" if errors else ""

    def connect(self) -> None:
        """Set every servo up (:func:`controller.servo_setup.setup_servo`).

        A silent, faulty or mismatched servo, or one lost while its position limits were
        written, is marked lost, warned about and recorded in :attr:`setup_failures` with
        the torque state it was left in; the rest go on. No servo at all is
        :class:`BusDisconnected`.
        """
        for servo in self._servo_list:
            progress = self._setup_progress[servo.name] = SetupProgress()
            written, failure, kind = setup_servo(
                self,
                servo,
                retries=self.setup_retries,
                deadline_s=self.config.exit_deadline_s,
                progress=progress,
            )
            if written:
                self.limits_written.append(servo.name)
            if failure is None:
                continue
            self._lost.add(servo.name)
            self._setup_failures.append(failure)
            state = f"torque {failure.torque}" + ("" if failure.confirmed else " (not confirmed)")
            self.faults.add(kind, servo.name, f"{failure.reason}; {state}", self._now())
            log.warning(
                "servo %s (ID %d) could not be set up: %s; %s; the rest of the head goes on",
                servo.name,
                servo.id,
                failure.reason,
                state,
            )
        if not self.active:
            raise BusDisconnected(
                f"no servo of head {self.label!r} answers on {self.port_name} at "
                f"{self.config.baudrate} baud; check power and wiring, or run "
                f"'talkinghead scan --port {self.port_name}'"
            )

    def set_position_limits(self, name: str, low: int, high: int) -> bool:
        return write_position_limits(self, name, low, high, self.setup_retries)

    def set_profile(self, name: str) -> dict[str, int]:
        """Write servo ``name``'s velocity and acceleration limits into its own profile
        registers (:func:`controller.servo_setup.write_profile`); what it holds, read back."""
        return write_profile(self, self._servos[name], self.setup_retries)

    def set_torque(self, enabled: bool, names: Sequence[str] | None = None) -> None:
        for name in self.active if names is None else names:
            try:
                value = 1 if enabled else 0
                self.write_register(name, "torque_enable", value, retries=self.setup_retries)
            except ServoError as exc:
                self._failed(exc)
                continue
            self._setup_progress.pop(name, None)  # the run has set it: nothing to undo

    def torque_to_restore(self) -> dict[str, bool]:
        """Servos whose torque setup switched off and the run has not set since, with the
        state to put back (on: they had it before the run)."""
        return {n: True for n, p in self._setup_progress.items() if p.to_restore}

    def read_torque(self, names: Sequence[str] | None = None) -> dict[str, bool]:
        out = {}
        for name in self.active if names is None else names:
            try:
                value = self.read_register(name, "torque_enable", retries=self.setup_retries)
                out[name] = bool(value)
            except ServoError as exc:
                self._fault(exc)
        return out

    def _close_port(self) -> None:
        """Release the port (the driver's part of :meth:`close`)."""

    def close(self, torque_off: bool | None = None) -> None:
        if self._closed:
            return
        off = self.torque_off_on_close if torque_off is None else torque_off
        try:
            if off and self.port_gone() is None:
                self.set_torque(False)
        except BusDisconnected as exc:
            log.warning("could not turn torque off: %s", exc)
        finally:
            self._closed = True
            self._close_port()
