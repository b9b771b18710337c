"""The Dynamixel bus over dynamixel-sdk: the only module that imports ``dynamixel_sdk``.

SDK result codes and status error bytes become :mod:`controller.bus` exceptions in one place
(:func:`_check`); every transaction is retried explicitly (``BusConfig.retries``); a servo
that fails ``BusConfig.lost_after`` frames in a row is marked lost, warned about and skipped.
An I/O error from the port (the OS says the adapter or pty is gone) is
:class:`~controller.bus.PortGone`; a bus where no servo answers any more is
:class:`~controller.bus.BusDisconnected` with the port still open, so the exit policy can
keep trying. The port is opened exclusively (:mod:`controller.serial_port`).

Every bus call is bounded: one attempt waits at most the packet's wire time plus
``2 * latency_timer_ms + 2`` ms (latency at most 255 ms) for its reply and
``serial_port.WRITE_TIMEOUT_S`` for its write, and a call makes at most ``1 + retries``
attempts (retries at most 10).

Each expected status packet is accounted once in the :class:`~controller.bus.ReplyLedger`
(answered, nothing came, or damaged bytes came),
from the bytes the port received: the simulator counts its injected faults in the same unit.

Protocol-specific knowledge (register addresses, packet layout) lives in :data:`REGISTERS`
and the ``_PKT_*`` constants only.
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
from dynamixel_sdk import protocol2_packet_handler as p2

from controller import control_table as ct
from controller.bus import (
    BusDisconnected,
    FoundServo,
    PortGone,
    ServoError,
    ServoState,
)
from controller.config import HeadConfig
from controller.serial_port import WRITE_TIMEOUT_S, gone_reason, io_error_reason, open_exclusive
from controller.servo_bus import ServoBus
from dynamixel import x_series

log = logging.getLogger(__name__)

T = TypeVar("T")

REGISTERS: dict[str, tuple[int, int]] = {
    str(spec[0]): (int(spec[1]), int(spec[2])) for spec in x_series.COMMON
}
"""Register name → (address, size) in Protocol 2.0 X-series servos: every field of the one
X-series table (``dynamixel/x_series.py``, the e-Manual's names), plus ``present_load``
(address 126 is Present Current on current-sensing models, same place)."""
REGISTERS["present_load"] = ct.PRESENT_LOAD

_PKT_ID, _PKT_ERROR, _PKT_DATA = p2.PKT_ID, p2.PKT_ERROR, p2.PKT_PARAMETER0 + 1
_STATUS_OVERHEAD = 11  # header 4, ID, length 2, instruction, error, CRC 2

MISMATCHED_REPLY = -9001
"""Our result code for a reply that parsed but does not fit the request (a read answered
without its data): a late reply to an earlier packet of the same servo. Protocol 2.0 has no
sequence numbers, so this is the one check there is; the SDK would index past its end."""

_RESULT_KINDS: dict[int, str] = {
    MISMATCHED_REPLY: "mismatched_reply",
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
_RETRYABLE = {"timeout", "corrupt", "rx_fail", "port_busy", "mismatched_reply"}
_NOT_SENT = {sdk.COMM_PORT_BUSY, sdk.COMM_TX_FAIL, sdk.COMM_TX_ERROR, sdk.COMM_NOT_AVAILABLE}

DEFAULT_SCAN_BAUDRATES: tuple[int, ...] = (1_000_000, 57_600, 115_200, 2_000_000, 3_000_000)


class _Port(sdk.PortHandler):
    """PortHandler: exclusive open, bounded latency, a receive wait that sleeps, byte counts.

    The SDK adds ``2 * LATENCY_TIMER`` (16 ms, an FTDI adapter's default) to every packet
    timeout and polls the port in a tight loop; a pty needs neither, and on a busy machine
    the spin starves the simulator's thread. Waiting in ``select`` frees the GIL.
    ``rx_bytes`` counts the bytes received since the last packet went out (the SDK clears
    the input before each); ``stray_bytes`` those thrown away then (late replies).
    :meth:`push_back` returns bytes to be read again (see ``DynamixelBus._sync_replies``).
    """

    def __init__(self, port_name: str, latency_ms: float) -> None:
        super().__init__(port_name)
        self.is_open: bool = False
        self.ser: Any = None  # a serial.Serial once open
        self.latency_ms = latency_ms
        self.rx_bytes = 0
        self.stray_bytes = 0
        self._pushback = b""

    @property
    def position(self) -> int:
        """Bytes of the current reply window handed to the SDK so far."""
        return self.rx_bytes - len(self._pushback)

    def pending(self) -> int:
        """Bytes ready to read now: handed back, or waiting in the OS buffer."""
        return len(self._pushback) + int(self.ser.in_waiting)

    def push_back(self, data: Sequence[int]) -> None:
        """Hand ``data`` to the next reads again, before anything new from the port."""
        self._pushback = bytes(data) + self._pushback

    def setupPort(self, cflag_baud: int) -> bool:
        if self.is_open and self.ser is not None:
            self.ser.baudrate = self.baudrate  # keep the descriptor, and with it the lock
        else:
            self.ser = open_exclusive(self.port_name, self.baudrate)
            self.is_open = True
        self.ser.reset_input_buffer()
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True

    def clearPort(self) -> None:
        waiting = self.ser.in_waiting
        if waiting:
            self.stray_bytes += waiting
        self.ser.reset_input_buffer()
        self.rx_bytes = 0
        self._pushback = b""

    def setPacketTimeout(self, packet_length: int) -> None:
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 2.0

    def readPort(self, length: int) -> bytes:
        if self._pushback:
            data, self._pushback = self._pushback[:length], self._pushback[length:]
            return data
        if self.ser.in_waiting == 0:
            select.select([self.ser.fileno()], [], [], 0.0005)
        data = bytes(self.ser.read(length))
        self.rx_bytes += len(data)
        return data

    def drain(self) -> int:
        """Read (and count) whatever has arrived and not been read; returns the count."""
        waiting = self.ser.in_waiting
        if waiting:
            self.rx_bytes += len(self.ser.read(waiting))
        return waiting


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
        raise PortGone(
            f"cannot open port {port} ({exc}); check that the adapter is plugged in, or pass "
            "the right device with --bus / --port"
        ) from None
    if not ok or not handler.setBaudRate(baudrate):
        raise BusDisconnected(f"port {port}: dynamixel-sdk refused baud rate {baudrate}")
    return handler, sdk.PacketHandler(2.0)


def _decode(data: Sequence[int], offset: int, size: int, signed: bool = True) -> int:
    value = 0
    for i in range(size):
        value |= int(data[offset + i]) << (8 * i)
    return ct.to_signed(value, size) if signed else value


class DynamixelBus(ServoBus):
    """The head's servos on one serial port (a USB adapter or the simulator's pty)."""

    def __init__(
        self,
        head: HeadConfig,
        port: str | None = None,
        *,
        torque_off_on_close: bool = True,
        clock: Callable[[], float] | None = None,
    ) -> None:
        super().__init__(head, port, torque_off_on_close=torque_off_on_close, clock=clock)
        self._gone: str | None = None
        self._port, self._ph = _open_port(
            self.port_name, head.bus.baudrate, head.bus.latency_timer_ms
        )
        self._sync_write = sdk.GroupSyncWrite(self._port, self._ph, *REGISTERS["goal_position"])

    def port_gone(self) -> str | None:
        if self._gone is None and not self._closed:
            self._gone = gone_reason(self.port_name, self._port.ser)
        return self._gone

    def _vanished(self, op: str, exc: BaseException) -> BusDisconnected:
        if isinstance(exc, serial.SerialTimeoutException):
            # The port is there but takes no bytes: not gone, yet no transaction can work.
            return BusDisconnected(
                f"port {self.port_name} took no bytes for {WRITE_TIMEOUT_S:g} s during {op}: "
                "is the other end (adapter, simulator) still reading?"
            )
        why = io_error_reason(exc) or gone_reason(self.port_name, self._port.ser) or str(exc)
        self._gone = why
        return PortGone(
            f"port {self.port_name} went away during {op} ({why}): the adapter was unplugged, "
            "lost power, or the simulator closed its pty"
        )

    def _account(self, name: str, result: int) -> None:
        """Ledger one expected reply of ``name`` from the SDK result and the bytes seen."""
        if result in _NOT_SENT:
            return
        ledger = self.faults.replies
        ledger.sent(name, expects_reply=True)
        if result == sdk.COMM_SUCCESS:
            ledger.outcome(name, "answered")
            return
        if result == MISMATCHED_REPLY:
            ledger.late_replies += 1  # someone else's reply; this one's did not come in time
            ledger.outcome(name, "no_reply")
            return
        self._port.drain()
        ledger.stray_bytes = self._port.stray_bytes
        ledger.outcome(name, "corrupt" if self._port.rx_bytes else "no_reply")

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
        if self._gone:
            raise PortGone(f"port {self.port_name} is gone ({self._gone})")
        last: ServoError | None = None
        for _ in range(1 + (self.head.bus.retries if retries is None else retries)):
            self._port.is_using = False  # an earlier exception inside the SDK leaves it set
            value: T | None = None
            try:
                try:
                    value, result, error = call()
                except IndexError:  # the SDK indexed a reply too short for the request
                    result, error = MISMATCHED_REPLY, 0
                self._account(name, result)
            except _PORT_ERRORS as exc:
                raise self._vanished(op, exc) from None
            try:
                _check(result, error, name, op, alert_ok)
                return value  # type: ignore[return-value]  # a success always carries one
            except ServoError as exc:
                last = exc
                if exc.kind not in _RETRYABLE:
                    break
        assert last is not None
        raise last

    # --- registers ------------------------------------------------------------------------

    @staticmethod
    def register(register: str) -> tuple[int, int]:
        """(address, size) of a register name; ValueError names the known ones."""
        try:
            return REGISTERS[register]
        except KeyError:
            raise ValueError(
                f"no register {register!r}; known: {', '.join(sorted(REGISTERS))}"
            ) from None

    def read_register(
        self, name: str, register: str, *, retries: int | None = None, alert_ok: bool = False
    ) -> int:
        address, size = self.register(register)
        data = self._transact(
            name, f"read {register}", self._reader(name, address, size), retries, alert_ok
        )
        return _decode(data, 0, size, signed=False)

    def _reader(self, name: str, address: int, size: int) -> Callable[[], tuple[Any, int, int]]:
        """One read of ``size`` bytes at ``address`` (the SDK's readTx and rxPacket, as its
        readRx does), refusing a reply whose parameters are not ``size`` bytes long."""
        sid = self._id(name)

        def call() -> tuple[Any, int, int]:
            result = self._ph.readTx(self._port, sid, address, size)
            if result != sdk.COMM_SUCCESS:
                return [], result, 0
            while True:
                packet, result = self._ph.rxPacket(self._port, False)
                if result != sdk.COMM_SUCCESS or packet[_PKT_ID] == sid:
                    break
            if result != sdk.COMM_SUCCESS:
                return [], result, 0
            data = packet[_PKT_DATA:-2]  # between the error byte and the CRC
            if len(data) != size:
                return [], MISMATCHED_REPLY, 0
            return data, result, int(packet[_PKT_ERROR])

        return call

    def write_register(
        self,
        name: str,
        register: str,
        value: int,
        *,
        retries: int | None = None,
        alert_ok: bool = False,
    ) -> None:
        address, size = self.register(register)
        sid = self._id(name)
        fn = {1: self._ph.write1ByteTxRx, 2: self._ph.write2ByteTxRx, 4: self._ph.write4ByteTxRx}

        def call() -> tuple[None, int, int]:
            result, error = fn[size](self._port, sid, address, int(value) & (2 ** (8 * size) - 1))
            return None, result, error

        self._transact(name, f"write {register}", call, retries=retries, alert_ok=alert_ok)

    # --- the Bus interface ----------------------------------------------------------------

    def ping(self, name: str, *, retries: int | None = None) -> int:
        call = partial(self._ph.ping, self._port, self._id(name))
        return int(self._transact(name, "ping", call, retries=retries))

    def write_goals(self, goals: Mapping[str, int]) -> None:
        if self._closed:
            raise BusDisconnected(f"bus {self.port_name} is closed")
        self._sync_write.clearParam()
        included = []
        for name, goal in goals.items():
            if name in self._lost:
                continue
            value = int(goal) & 0xFFFFFFFF
            self._sync_write.addParam(self._id(name), list(value.to_bytes(4, "little")))
            included.append(name)
        if not included:
            return
        result = sdk.COMM_TX_FAIL
        for _ in range(1 + self.head.bus.retries):
            self._port.is_using = False
            try:
                result = self._sync_write.txPacket()
            except _PORT_ERRORS as exc:
                raise self._vanished("sync write", exc) from None
            if result == sdk.COMM_SUCCESS:
                for name in included:
                    self.faults.replies.sent(name, expects_reply=False)
                return
        if self.port_gone():
            raise PortGone(f"port {self.port_name} is gone ({self._gone}) during sync write")
        raise BusDisconnected(f"port {self.port_name}: sync write failed (SDK code {result})")

    def read_states(self) -> dict[str, ServoState]:
        names = list(self.active)
        address, length = ct.STATE_BLOCK
        ids = [self._id(n) for n in names]
        self._port.is_using = False
        try:
            result = self._ph.syncReadTx(self._port, address, length, ids, len(ids), False)
            replies = self._sync_replies(names, length) if result == sdk.COMM_SUCCESS else {}
        except _PORT_ERRORS as exc:
            raise self._vanished("sync read", exc) from None
        states: dict[str, ServoState] = {}
        for name in names:
            if name in replies:
                error, data = replies[name]
                try:
                    _check(sdk.COMM_SUCCESS, error, name, "sync read")
                except ServoError as exc:
                    self._failed(exc)
                    continue
                states[name] = self._state(name, data)
                self._ok(name)
                continue
            if name in self._lost:
                continue
            try:
                # Its sync-read reply did not come (or came damaged): ask it directly, with
                # the configured retries.
                data = self._transact(name, "read state", self._reader(name, address, length))
            except ServoError as exc:
                self._failed(exc)
                continue
            states[name] = self._state(name, data)
            self._ok(name)
        return states

    def _sync_replies(self, names: list[str], length: int) -> dict[str, tuple[int, list[int]]]:
        """Collect the status packets of one sync read; ledger every expected reply.

        Every status packet of the read is ``11 + length`` bytes. A damaged length field can
        make the SDK read on into the following packets (one fault, several failures): the
        packet it returns is then longer, and the bytes past its own length are handed back
        to the SDK to parse, so each reply is judged on its own bytes.
        """
        size = _STATUS_OVERHEAD + length
        wanted = {self._id(n): n for n in names}
        got: dict[str, tuple[int, list[int]]] = {}
        ends: list[tuple[int, str]] = []  # (stream position where it ended, servo)
        port = self._port
        late = 0
        while len(got) < len(names):
            packet, result = self._ph.rxPacket(port, False)
            if result == sdk.COMM_SUCCESS:
                name = wanted.get(int(packet[_PKT_ID]))
                data = packet[_PKT_DATA:-2]
                if name is None or name in got or len(data) != length:  # a late reply
                    late += 1
                    port.rx_bytes -= len(packet)  # not one of this read's replies
                    continue
                got[name] = (int(packet[_PKT_ERROR]), data)
                ends.append((port.position, name))
                continue
            if result != sdk.COMM_RX_CORRUPT:
                break
            if len(packet) > size:
                port.push_back(packet[size:])
                continue
            if port.isPacketTimeout() and not port.pending():
                break  # bytes already here are parsed even past the window: they came in time
        port.drain()
        ledger = self.faults.replies
        ledger.sync_read(names, ends, port.rx_bytes, size)
        ledger.late_replies += late
        ledger.stray_bytes = port.stray_bytes
        return got

    def _state(self, name: str, data: Sequence[int]) -> ServoState:
        info = ct.MODELS[self._servos[name].model]
        return ServoState(
            position=float(_decode(data, 6, 4)),
            velocity=_decode(data, 2, 4) * ct.TICKS_PER_S_PER_VELOCITY_UNIT,
            effort=_decode(data, 0, 2) / info.effort_full_scale,
        )

    def _close_port(self) -> None:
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
    firmware = REGISTERS["firmware_version"][0]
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
                            fw, result, _ = ph.read1ByteTxRx(handler, sid, firmware)
                            answers[sid] = (int(number), int(fw) if result == 0 else -1)
            except _PORT_ERRORS as exc:
                why = io_error_reason(exc) or str(exc)
                raise PortGone(f"port {port} went away during scan ({why})") from None
            handler.is_using = False
            for sid, (number, fw) in sorted(answers.items()):
                found.append(FoundServo(sid, baud, number, ct.model_name(number), fw))
    finally:
        with contextlib.suppress(*_PORT_ERRORS):
            handler.closePort()
    return found
