"""The Dynamixel bus over dynamixel-sdk: the only module that imports ``dynamixel_sdk``.

SDK result codes and status error bytes become :mod:`controller.bus` exceptions in one place
(:func:`_check`); every transaction is retried explicitly (``BusConfig.retries``); a servo
that fails ``BusConfig.lost_after`` frames in a row is marked lost, warned about and skipped;
a port that raises (pty closed, adapter unplugged) or a bus where no servo answers any more
is :class:`~controller.bus.BusDisconnected`.
"""

from __future__ import annotations

import contextlib
import logging
import select
import termios
from collections.abc import Callable, Iterable, Mapping, Sequence
from functools import partial
from typing import Any, TypeVar

import dynamixel_sdk as sdk
import serial

from controller import control_table as ct
from controller.bus import Bus, BusDisconnected, FaultLog, FoundServo, ServoError, ServoState
from controller.config import HeadConfig, ServoConfig

log = logging.getLogger(__name__)

T = TypeVar("T")

_RESULT_KINDS: dict[int, str] = {
    sdk.COMM_PORT_BUSY: "port_busy",
    sdk.COMM_TX_FAIL: "tx_fail",
    sdk.COMM_RX_FAIL: "rx_fail",
    sdk.COMM_TX_ERROR: "tx_error",
    sdk.COMM_RX_WAITING: "rx_waiting",
    sdk.COMM_RX_TIMEOUT: "timeout",
    sdk.COMM_RX_CORRUPT: "corrupt",
    sdk.COMM_NOT_AVAILABLE: "not_available",
}
_STATUS_ERRORS: dict[int, str] = {
    1: "result_fail",
    2: "instruction_error",
    3: "crc_error",
    4: "data_range_error",
    5: "data_length_error",
    6: "data_limit_error",
    7: "access_error",
}
# What a vanished port raises inside pyserial and the SDK: termios.error comes from flushing
# a closed pty, TypeError from the SDK reading a port pyserial has already closed.
_PORT_ERRORS = (serial.SerialException, OSError, termios.error, TypeError)
_RETRYABLE = {"timeout", "corrupt", "rx_fail", "port_busy"}

DEFAULT_SCAN_BAUDRATES: tuple[int, ...] = (1_000_000, 57_600, 115_200, 2_000_000, 3_000_000)


class _Port(sdk.PortHandler):
    """PortHandler with a configurable latency allowance and a receive wait that sleeps.

    The SDK adds ``2 * LATENCY_TIMER`` (16 ms, an FTDI adapter's default) to every packet
    timeout and polls the port in a tight loop; a pty needs neither, and on a busy machine
    the spin starves the simulator's thread. Waiting in ``select`` frees the GIL.
    """

    def __init__(self, port_name: str, latency_ms: float) -> None:
        super().__init__(port_name)
        self.latency_ms = latency_ms

    def setPacketTimeout(self, packet_length: int) -> None:
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 2.0

    def readPort(self, length: int) -> bytes:
        if self.ser.in_waiting == 0:
            select.select([self.ser.fileno()], [], [], 0.0005)
        return bytes(self.ser.read(length))


def _vanished(port: str, op: str, exc: BaseException) -> BusDisconnected:
    why = exc.args[-1] if isinstance(exc, OSError | termios.error) and exc.args else exc
    return BusDisconnected(
        f"port {port} went away during {op} ({why}): the adapter was unplugged, lost power, "
        "or the simulator closed its pty"
    )


def _check(result: int, error: int, servo: str, op: str, alert_ok: bool = False) -> None:
    """Raise the :class:`ServoError` an SDK result code and status error byte stand for.

    The alert bit (0x80) says the servo has a hardware error; the packet itself is good,
    so ``alert_ok`` lets a caller that reads the error status take the data.
    """
    if result != sdk.COMM_SUCCESS:
        kind = _RESULT_KINDS.get(result, f"result_{result}")
        raise ServoError(servo, kind, f"{op}: {kind.replace('_', ' ')} (SDK code {result})")
    if error & 0x80 and not alert_ok:
        raise ServoError(servo, "hardware_alert", f"{op}: the servo reports a hardware error")
    if error & 0x7F:
        kind = _STATUS_ERRORS.get(error & 0x7F, f"status_error_{error & 0x7F}")
        raise ServoError(servo, kind, f"{op}: status packet error {kind}")


def _open_port(port: str, baudrate: int, latency_ms: float) -> tuple[_Port, Any]:
    handler = _Port(port, latency_ms)
    try:
        ok = handler.openPort()
    except _PORT_ERRORS as exc:
        raise BusDisconnected(
            f"cannot open port {port} ({exc}); check that the adapter is plugged in, or pass "
            "the right device with --bus / --port"
        ) from None
    if not ok or not handler.setBaudRate(baudrate):
        raise BusDisconnected(f"port {port}: dynamixel-sdk refused baud rate {baudrate}")
    return handler, sdk.PacketHandler(2.0)


def _decode(data: Sequence[int], offset: int, size: int) -> int:
    value = 0
    for i in range(size):
        value |= int(data[offset + i]) << (8 * i)
    return ct.to_signed(value, size)


class DynamixelBus(Bus):
    """The head's servos on one serial port (a USB adapter or the simulator's pty)."""

    def __init__(
        self,
        head: HeadConfig,
        port: str | None = None,
        *,
        torque_off_on_close: bool = True,
        clock: Callable[[], float] | None = None,
    ) -> None:
        self.head = head
        self.port_name = port or head.bus.port
        self.torque_off_on_close = torque_off_on_close
        self.faults = FaultLog()
        self._clock = clock
        self._servos: dict[str, ServoConfig] = {s.name: s for s in head.servos}
        self._lost: set[str] = set()
        self._streak: dict[str, int] = {s.name: 0 for s in head.servos}
        self._port, self._ph = _open_port(
            self.port_name, head.bus.baudrate, head.bus.latency_timer_ms
        )
        self._closed = False
        self._sync_write = sdk.GroupSyncWrite(self._port, self._ph, *ct.GOAL_POSITION)
        self.limits_written: list[str] = []

    # --- bookkeeping --------------------------------------------------------------------

    @property
    def names(self) -> tuple[str, ...]:
        return self.head.names

    @property
    def active(self) -> tuple[str, ...]:
        return tuple(n for n in self.head.names if n not in self._lost)

    @property
    def lost(self) -> tuple[str, ...]:
        """Servos marked lost (silent, faulty or wrong model), in head order."""
        return tuple(n for n in self.head.names if n in self._lost)

    def _now(self) -> float | None:
        return self._clock() if self._clock else None

    def _fault(self, exc: ServoError) -> None:
        self.faults.add(exc.kind, exc.servo, str(exc), self._now())

    def mark_lost(self, name: str, reason: str) -> None:
        """Stop using servo ``name`` (warned about and counted as a ``servo_lost`` fault)."""
        if name in self._lost:
            return
        self._lost.add(name)
        log.warning("servo %s lost (%s); the rest of the head carries on", name, reason)
        self.faults.add("servo_lost", name, reason, self._now())
        if not self.active:
            raise BusDisconnected(
                f"no servo answers on {self.port_name} any more (last: {name}, {reason}); "
                "is the bus unplugged or unpowered?"
            )

    def _failed(self, exc: ServoError) -> None:
        self._fault(exc)
        if exc.kind == "hardware_alert":
            try:
                bits = self.read_hardware_error(exc.servo)
            except ServoError:
                bits = []
            self.faults.add("hardware_error", exc.servo, ",".join(bits) or "unknown")
            self.mark_lost(exc.servo, f"hardware error {','.join(bits) or 'unknown'}")
            return
        self._streak[exc.servo] += 1
        if self._streak[exc.servo] >= self.head.bus.lost_after:
            self.mark_lost(exc.servo, f"{self._streak[exc.servo]} failures in a row ({exc.kind})")

    def _ok(self, name: str) -> None:
        self._streak[name] = 0

    def _transact(
        self,
        name: str,
        op: str,
        call: Callable[[], tuple[T, int, int]],
        retries: int | None = None,
        alert_ok: bool = False,
    ) -> T:
        """Run one SDK call with the configured retries; port errors end the bus."""
        if self._closed:
            raise BusDisconnected(f"bus {self.port_name} is closed")
        last: ServoError | None = None
        for _ in range(1 + (self.head.bus.retries if retries is None else retries)):
            self._port.is_using = False  # an earlier exception inside the SDK leaves it set
            try:
                value, result, error = call()
            except _PORT_ERRORS as exc:
                raise _vanished(self.port_name, op, exc) from None
            try:
                _check(result, error, name, op, alert_ok)
                return value
            except ServoError as exc:
                last = exc
                if exc.kind not in _RETRYABLE:
                    break
        assert last is not None
        raise last

    def _id(self, name: str) -> int:
        try:
            return self._servos[name].id
        except KeyError:
            raise ValueError(f"no servo {name!r}; the head has {self.names}") from None

    # --- registers ------------------------------------------------------------------------

    def read_register(self, name: str, register: tuple[int, int], *, alert_ok: bool = False) -> int:
        """Read an unsigned register ``(address, size)`` of servo ``name``."""
        address, size = register
        sid = self._id(name)
        fn = {1: self._ph.read1ByteTxRx, 2: self._ph.read2ByteTxRx, 4: self._ph.read4ByteTxRx}
        call = partial(fn[size], self._port, sid, address)
        return int(self._transact(name, f"read {address}", call, alert_ok=alert_ok))

    def write_register(
        self, name: str, register: tuple[int, int], value: int, *, retries: int | None = None
    ) -> None:
        """Write a register ``(address, size)`` of servo ``name`` and wait for its status."""
        address, size = register
        sid = self._id(name)
        fn = {1: self._ph.write1ByteTxRx, 2: self._ph.write2ByteTxRx, 4: self._ph.write4ByteTxRx}

        def call() -> tuple[None, int, int]:
            result, error = fn[size](self._port, sid, address, int(value) & (2 ** (8 * size) - 1))
            return None, result, error

        self._transact(name, f"write {address}", call, retries=retries)

    # --- the Bus interface ----------------------------------------------------------------

    def ping(self, name: str) -> int:
        sid = self._id(name)
        return int(self._transact(name, "ping", partial(self._ph.ping, self._port, sid)))

    def read_hardware_error(self, name: str) -> list[str]:
        status = self.read_register(name, ct.HARDWARE_ERROR_STATUS, alert_ok=True)
        return ct.hardware_error_names(status)

    def connect(self) -> None:
        """Check every servo (ping, model, hardware error) and write its position limits.

        A silent, faulty or mismatched servo is marked lost; the rest go on. The Min/Max
        Position Limit registers (EEPROM, so torque goes off first) are set to the
        calibrated range wherever they differ, and Operating Mode to position control.
        """
        for servo in self.head.servos:
            try:
                # Setup is not time critical: a servo gets more tries than in a frame.
                sid = servo.id
                number = int(
                    self._transact(
                        servo.name,
                        "ping",
                        partial(self._ph.ping, self._port, sid),
                        retries=max(3, self.head.bus.retries),
                    )
                )
            except ServoError as exc:
                self._fault(exc)
                self._lost.add(servo.name)
                self.faults.add("servo_lost", servo.name, f"no answer at connect ({exc.kind})")
                log.warning("servo %s (ID %d) does not answer; skipped", servo.name, servo.id)
                continue
            expected = ct.MODELS[servo.model].model_number
            if number != expected:
                self._lost.add(servo.name)
                self.faults.add(
                    "model_mismatch",
                    servo.name,
                    f"ID {servo.id} is a {ct.model_name(number)}, the head file says {servo.model}",
                )
                log.warning("servo %s: model mismatch; skipped", servo.name)
                continue
            try:
                errors = self.read_hardware_error(servo.name)
                if errors:
                    self._lost.add(servo.name)
                    self.faults.add("hardware_error", servo.name, ",".join(errors))
                    log.warning("servo %s reports %s; left alone", servo.name, errors)
                    continue
                self._write_limits(servo)
            except ServoError as exc:
                self._fault(exc)
                self._lost.add(servo.name)
                self.faults.add("servo_lost", servo.name, f"setup failed ({exc.kind})")
        if not self.active:
            raise BusDisconnected(
                f"no servo of head {self.head.name!r} answers on {self.port_name} at "
                f"{self.head.bus.baudrate} baud; check power and wiring, or run "
                f"'talkinghead scan --port {self.port_name}'"
            )

    def _write_limits(self, servo: ServoConfig) -> None:
        if self.set_position_limits(servo.name, servo.min, servo.max):
            self.limits_written.append(servo.name)

    def set_position_limits(self, name: str, low: int, high: int) -> bool:
        """Set Operating Mode to position control and the Min/Max Position Limit registers.

        They are EEPROM registers, so torque goes off first when a write is needed (and
        stays off). Returns True if anything was written; the values are read back.
        """
        wanted = {
            ct.OPERATING_MODE: ct.POSITION_CONTROL_MODE,
            ct.MAX_POSITION_LIMIT: int(high),
            ct.MIN_POSITION_LIMIT: int(low),
        }
        current = {reg: self.read_register(name, reg) for reg in wanted}
        if current == wanted:
            return False
        self.write_register(name, ct.TORQUE_ENABLE, 0)
        for reg, value in wanted.items():
            if current[reg] != value:
                self.write_register(name, reg, value)
        readback = {reg: self.read_register(name, reg) for reg in wanted}
        if readback != wanted:
            raise ServoError(
                name, "limit_write_failed", f"position limits read back {readback}, wrote {wanted}"
            )
        return True

    def write_goals(self, goals: Mapping[str, int]) -> None:
        if self._closed:
            raise BusDisconnected(f"bus {self.port_name} is closed")
        self._sync_write.clearParam()
        for name, goal in goals.items():
            if name in self._lost:
                continue
            value = int(goal) & 0xFFFFFFFF
            self._sync_write.addParam(self._id(name), list(value.to_bytes(4, "little")))
        if not self._sync_write.data_dict:
            return
        for _ in range(1 + self.head.bus.retries):
            self._port.is_using = False
            try:
                result = self._sync_write.txPacket()
            except _PORT_ERRORS as exc:
                raise _vanished(self.port_name, "sync write", exc) from None
            if result == sdk.COMM_SUCCESS:
                return
        raise BusDisconnected(f"port {self.port_name}: sync write failed (SDK code {result})")

    def read_states(self) -> dict[str, ServoState]:
        names = list(self.active)
        address, length = ct.STATE_BLOCK
        ids = [self._id(n) for n in names]
        self._port.is_using = False
        try:
            result = self._ph.syncReadTx(self._port, address, length, ids, len(ids), False)
        except _PORT_ERRORS as exc:
            raise _vanished(self.port_name, "sync read", exc) from None
        states: dict[str, ServoState] = {}
        pending = names  # servos still to ask one by one
        if result == sdk.COMM_SUCCESS:
            pending = []
            for i, (name, sid) in enumerate(zip(names, ids, strict=True)):
                try:
                    data = self._transact(
                        name,
                        "sync read",
                        partial(self._ph.readRx, self._port, sid, length),
                        retries=0,
                    )
                except ServoError as exc:
                    self._failed(exc)
                    # The answers after a missing one are out of step: ask those directly.
                    pending = names[i + 1 :]
                    break
                states[name] = self._state(name, data)
                self._ok(name)
        for name in pending:
            if name in self._lost:
                continue
            try:
                data = self._transact(
                    name,
                    "read state",
                    partial(self._ph.readTxRx, self._port, self._id(name), address, length),
                )
            except ServoError as exc:
                self._failed(exc)
                continue
            states[name] = self._state(name, data)
            self._ok(name)
        return states

    def _state(self, name: str, data: Sequence[int]) -> ServoState:
        info = ct.MODELS[self._servos[name].model]
        return ServoState(
            position=float(_decode(data, 6, 4)),
            velocity=_decode(data, 2, 4) * ct.TICKS_PER_S_PER_VELOCITY_UNIT,
            effort=_decode(data, 0, 2) / info.effort_full_scale,
        )

    def set_torque(self, enabled: bool, names: Sequence[str] | None = None) -> None:
        for name in self.active if names is None else names:
            try:
                # Torque changes are rare and matter: more tries than a frame gets.
                self.write_register(
                    name,
                    ct.TORQUE_ENABLE,
                    1 if enabled else 0,
                    retries=max(3, self.head.bus.retries),
                )
            except ServoError as exc:
                self._failed(exc)

    def read_torque(self, names: Sequence[str] | None = None) -> dict[str, bool]:
        out = {}
        for name in self.active if names is None else names:
            try:
                out[name] = bool(self.read_register(name, ct.TORQUE_ENABLE))
            except ServoError as exc:
                self._fault(exc)
        return out

    def close(self, torque_off: bool | None = None) -> None:
        if self._closed:
            return
        off = self.torque_off_on_close if torque_off is None else torque_off
        try:
            if off:
                self.set_torque(False)
        except BusDisconnected as exc:
            log.warning("could not turn torque off: %s", exc)
        finally:
            self._closed = True
            with contextlib.suppress(*_PORT_ERRORS):
                self._port.closePort()


def scan(
    port: str,
    baudrates: Iterable[int] = DEFAULT_SCAN_BAUDRATES,
    ids: Iterable[int] | None = None,
    latency_ms: float = 16.0,
) -> list[FoundServo]:
    """Servos answering on ``port`` at each baud rate: broadcast ping, or ping ``ids``."""
    found: list[FoundServo] = []
    handler, ph = _open_port(port, 1_000_000, latency_ms)
    try:
        for baud in baudrates:
            if not handler.setBaudRate(baud):
                raise ValueError(f"baud rate {baud} is not one dynamixel-sdk accepts")
            answers: dict[int, tuple[int, int]] = {}
            try:
                if ids is None:
                    data, result = ph.broadcastPing(handler)
                    if result == sdk.COMM_SUCCESS:
                        answers = {int(i): (int(v[0]), int(v[1])) for i, v in data.items()}
                else:
                    for sid in ids:
                        handler.is_using = False
                        number, result, _ = ph.ping(handler, sid)
                        if result == sdk.COMM_SUCCESS:
                            fw, result, _ = ph.read1ByteTxRx(handler, sid, ct.FIRMWARE_VERSION[0])
                            answers[sid] = (int(number), int(fw) if result == 0 else -1)
            except _PORT_ERRORS as exc:
                raise _vanished(port, "scan", exc) from None
            handler.is_using = False
            for sid, (number, fw) in sorted(answers.items()):
                found.append(FoundServo(sid, baud, number, ct.model_name(number), fw))
    finally:
        with contextlib.suppress(*_PORT_ERRORS):
            handler.closePort()
    return found
