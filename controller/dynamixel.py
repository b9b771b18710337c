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

Both protocols run through the same code: ``[bus] protocol`` picks ``PacketHandler(1.0)``
or ``(2.0)``, the register names' addresses (:data:`REGISTERS`, or
:data:`controller.control_table.REGISTERS_1`) and the packet layout (:class:`_Wire`). Goals
go out by ``GroupSyncWrite`` in both. Present state comes back by one sync read (2.0); in
1.0, which has no sync read, by one BULK_READ where every servo is an MX (sent through
``ph.bulkReadTx`` and read back packet by packet: dynamixel-sdk 4.1's ``GroupBulkRead``
cannot send a 1.0 bulk read), otherwise by one READ per servo. Protocol 1.0 has no
Hardware Error Status register: its alarms ride on every status packet's error byte, in
the same bit positions, and ``hardware_error_status`` names that byte's alarm bits.
"""

from __future__ import annotations

import contextlib
import logging
import os
import select
import termios
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any, TypeVar

import dynamixel_sdk as sdk
import serial
from dynamixel_sdk import protocol1_packet_handler as p1
from dynamixel_sdk import protocol2_packet_handler as p2

from controller import control_table as ct
from controller.bus import (
    OUT_OF_TIME,
    BusDisconnected,
    FoundServo,
    PortGone,
    ServoError,
    ServoState,
)
from controller.bus_watchdog import GOAL_REGISTERS, BusWatchdog
from controller.config import HeadConfig
from controller.fast_read import FAST_PARTS_AT, fast_outcomes, status_packets
from controller.serial_port import (
    WRITE_TIMEOUT_S,
    gone_reason,
    io_error_reason,
    is_url,
    open_exclusive,
    write_all,
)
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


@dataclass(frozen=True)
class _Wire:
    """Where a status packet's fields are, per protocol (dynamixel-sdk's PKT_* offsets)."""

    protocol: int
    pkt_id: int
    pkt_error: int
    pkt_data: int  # the first parameter byte of a status packet
    overhead: int  # bytes of a status packet besides its parameters
    tail: int  # checksum / CRC bytes at the end
    registers: Mapping[str, tuple[int, int]]


_WIRES = {
    # header 4, ID, length 2, instruction, error, CRC 2
    2: _Wire(2, p2.PKT_ID, p2.PKT_ERROR, p2.PKT_PARAMETER0 + 1, 11, 2, REGISTERS),
    # header 2, ID, length, error, checksum
    1: _Wire(1, p1.PKT_ID, p1.PKT_ERROR, p1.PKT_PARAMETER0, 6, 1, ct.REGISTERS_1),
}
_PKT_ID = p2.PKT_ID
_FAST_PARTS = p2.PKT_PARAMETER0  # a fast status packet's parts start after its INST byte
assert _FAST_PARTS == FAST_PARTS_AT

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
_STATUS_ERRORS_1: dict[int, str] = {
    0x02: "data_limit_error",  # Angle Limit Error: a goal outside CW..CCW Angle Limit
    0x08: "data_range_error",  # Range Error (also a locked EEPROM, a read-only field)
    0x10: "crc_error",  # Checksum Error
    0x40: "instruction_error",
}
"""Protocol 1.0 error-byte bits that are not alarms (those are ``ct.ALARM_BITS_1``)."""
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

FAST_WINDOW = 10
FAST_FAILURES = 3
FAST_REST = 50
"""A fast read fails whole on one lost part: when :data:`FAST_FAILURES` of the last
:data:`FAST_WINDOW` failed, the next :data:`FAST_REST` frames read by plain sync read
(a reply a servo: one lost costs that servo's reply only), then fast reads are tried again."""

REPLY_SAMPLES = 64
"""How many of the latest reply times say what a healthy reply needs."""

DEFAULT_SCAN_BAUDRATES: tuple[int, ...] = (1_000_000, 57_600, 115_200, 2_000_000, 3_000_000)


class _Port(sdk.PortHandler):
    """PortHandler: exclusive open, bounded latency, a receive wait that sleeps, byte counts.

    The SDK adds ``2 * LATENCY_TIMER`` (16 ms, an FTDI adapter's default) to every packet
    timeout and polls the port in a tight loop; a pty needs neither, and on a busy machine
    the spin starves the simulator's thread. Waiting in ``select`` frees the GIL.
    ``rx_bytes`` counts the bytes received since the last packet went out (the SDK clears
    the input before each); ``stray_bytes`` those thrown away then (late replies).
    :meth:`push_back` returns bytes to be read again (see ``DynamixelBus._sync_replies``).
    Within a frame's budget (:attr:`deadline`) a reply wait lasts what a healthy reply
    needs (:meth:`needed_ms`) and ends by the deadline (the frame's first one excepted).
    """

    def __init__(self, port_name: str, latency_ms: float) -> None:
        super().__init__(port_name)
        self.is_open: bool = False
        self.ser: Any = None  # a serial.Serial once open
        self.latency_ms = latency_ms
        self.rx_bytes = 0
        self.stray_bytes = 0
        self.window = bytearray()  # every byte received since the last packet went out
        self._pushback = b""
        self._fd: int | None = None
        self.deadline: float | None = None
        """:meth:`getCurrentTime` (ms) by which every reply wait ends: the frame's budget
        (:meth:`DynamixelBus.frame_budget`), or None: waits as long as the latency allows."""
        self.fresh = False
        """True in a frame whose budget no wait has used yet: its first read always starts,
        and waits at least what a healthy reply needs (:meth:`needed_ms`)."""
        self.reserved = False
        """True while every wait may take what a healthy reply needs (a rejoin's ping)."""
        self.reserve_ms = 0.0
        """Of the frame's budget, what the reads that may follow the next wait need (ms):
        that wait may use the rest (but at least what a healthy reply needs)."""
        self.reply_ms: deque[float] = deque(maxlen=REPLY_SAMPLES)
        """How long the last reads' replies took to come whole, beyond their wire time (ms)."""
        self.stale = bytearray()  # bytes thrown away before a packet went out, unjudged
        self._last_byte = -1e9  # getCurrentTime() when a byte last came
        self._grace = False

    def getCurrentTime(self) -> float:
        # Monotonic milliseconds (the SDK's wall clock would jump with the system time).
        return time.monotonic() * 1000.0

    def left_ms(self) -> float | None:
        """Milliseconds left of the frame's budget for replies, or None without one."""
        return None if self.deadline is None else self.deadline - self.getCurrentTime()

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
            self._fd = None if is_url(self.port_name) else self.ser.fileno()
        self.ser.reset_input_buffer()
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True

    def clearPort(self) -> None:
        # Read what is waiting rather than flush it: every late byte is counted (a flush
        # would drop bytes arriving meanwhile uncounted), and kept for who sent it.
        while waiting := self.ser.in_waiting:
            data = bytes(self.ser.read(waiting))
            self.stray_bytes += len(data)
            self.stale += data  # late replies: who sent them is alive
        self.rx_bytes = 0
        self.window.clear()
        self._pushback = b""

    def setPacketTimeout(self, packet_length: int) -> None:
        self.packet_start_time = self.getCurrentTime()
        timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 2.0
        left = self.left_ms()
        if left is not None:
            # In a frame a wait takes what is left of the budget after the time the reads
            # that may follow it need (so a lost reply leaves them theirs), at least what a
            # healthy reply needs, and never past the frame's end (the frame's first read
            # and a rejoin's ping excepted): a lost reply costs at most the rest of its
            # frame, and the frame has time to ask again. Waiting long, not just long
            # enough, keeps replies slowed by a loaded machine from coming late.
            wait = max(self.needed_ms(packet_length), left - self.reserve_ms)
            if not (self.fresh or self.reserved):
                wait = min(wait, max(left, 0.0))
            timeout = min(timeout, wait)
            self.fresh = False
        self.packet_timeout = timeout
        self._grace = left is not None

    def needed_ms(self, packet_length: int = 64) -> float:
        """What a healthy reply of ``packet_length`` bytes may take to come whole: its wire
        time and a millisecond, plus one latency timer of the adapter until replies have
        been timed, then three times the median delay beyond their wire time of the last
        ones, within the allowance (two latency timers and a millisecond).
        A pty or a tuned adapter answers in well under a millisecond, so a lost reply
        costs little and the frame can ask again; a slow reply now and then on a loaded
        machine does not shut the frame; a bus slower than the frame (replies 30 ms late)
        makes the frame's first read wait for them, as before the budget, rather than
        count every servo silent."""
        wait = self.latency_ms
        if len(self.reply_ms) >= REPLY_SAMPLES // 4:
            delays = sorted(self.reply_ms)
            wait = min(2.0 * self.latency_ms + 1.0, 3.0 * delays[len(delays) // 2])
        return 1.0 + packet_length * self.tx_time_per_byte + wait

    def following_ms(self, packet_length: int = 64) -> float:
        """What to keep for a read that may follow: what its reply needs, and a
        millisecond for the work between two reads."""
        return self.needed_ms(packet_length) + 1.0

    def replied(self) -> None:
        """A read's replies have all come: how long they took beyond their wire time."""
        took = self.getCurrentTime() - self.packet_start_time
        self.reply_ms.append(max(took - len(self.window) * self.tx_time_per_byte, 0.0))

    def grace_ms(self) -> float:
        """How long a reply already arriving may take to finish: a long status packet's
        wire time and a millisecond."""
        return 1.0 + 128 * self.tx_time_per_byte

    def isPacketTimeout(self) -> bool:
        if self.getTimeSinceStart() <= self.packet_timeout:
            return False
        if self._grace and self.getCurrentTime() - self._last_byte < self.grace_ms():
            # Bytes were still coming when the frame's time ran out: a reply on its way,
            # not a lost one. Once a wait, it may finish instead of being cut and judged
            # damaged (its rest would come as stray bytes).
            self._grace = False
            self.packet_timeout += self.grace_ms()
            return False
        self.packet_timeout = 0
        return True

    def writePort(self, packet: Sequence[int]) -> int:
        # Not pyserial's write: it times out a write that went through after a pause.
        return write_all(self.ser, bytes(packet))

    def readPort(self, length: int) -> bytes:
        if self._pushback:
            data, self._pushback = self._pushback[:length], self._pushback[length:]
            return data
        if self.ser.in_waiting == 0:
            self._wait_readable()
        data = bytes(self.ser.read(length))
        if data:
            self._last_byte = self.getCurrentTime()
        self.rx_bytes += len(data)
        self.window += data
        return data

    def settle(self, expected: int) -> None:
        """Read on until the window holds ``expected`` bytes or the wait times out: a reply
        the parser gave up on early (a damaged length field) is judged on all its bytes."""
        while len(self.window) < expected and not self.isPacketTimeout():
            if self.ser.in_waiting == 0:
                self._wait_readable()
            self.drain()

    def _wait_readable(self) -> None:
        """Wait up to half a millisecond for a byte (the SDK polls in a busy loop)."""
        if self._fd is not None:
            select.select([self._fd], [], [], 0.0005)
        else:  # a pyserial URL has no descriptor to wait on
            time.sleep(0.0002)

    def drain(self) -> int:
        """Read (and count) whatever has arrived and not been read; returns the count."""
        waiting = self.ser.in_waiting
        if waiting:
            data = bytes(self.ser.read(waiting))
            self.rx_bytes += len(data)
            self.window += data
        return waiting


def _check(
    result: int, error: int, servo: str, op: str, alert_ok: bool = False, protocol: int = 2
) -> None:
    """Raise the :class:`ServoError` an SDK result code and status error byte stand for.

    The alert bit (0x80; in Protocol 1.0 the alarm bits) says the servo has a hardware
    error; the packet itself is good, so ``alert_ok`` lets a caller that reads the error
    status take the data.
    """
    if result != sdk.COMM_SUCCESS:
        kind = _RESULT_KINDS.get(result, f"result_{result}")
        raise ServoError(servo, kind, f"{op}: {kind.replace('_', ' ')} (SDK code {result})")
    if protocol == 1:
        if error & ct.ALARM_BITS_1 and not alert_ok:
            names = ",".join(ct.hardware_error_names(error & ct.ALARM_BITS_1))
            raise ServoError(servo, "hardware_alert", f"{op}: the servo reports an alarm ({names})")
        for bit, kind in _STATUS_ERRORS_1.items():
            if error & bit:
                raise ServoError(servo, kind, f"{op}: status packet error {kind}")
        return
    if error & 0x80 and not alert_ok:
        raise ServoError(servo, "hardware_alert", f"{op}: the servo reports a hardware error")
    if error & 0x7F:
        kind = _STATUS_ERRORS.get(error & 0x7F, f"status_error_{error & 0x7F}")
        raise ServoError(servo, kind, f"{op}: status packet error {kind}")


def _open_port(port: str, baudrate: int, latency_ms: float, protocol: int = 2) -> tuple[_Port, Any]:
    handler = _Port(port, latency_ms)
    try:
        ok = handler.openPort()
    except _PORT_ERRORS as exc:
        # pyserial nests the OS error in its text ("could not open port X: [Errno 2] ..."):
        # the OS's own words are enough.
        code = getattr(exc, "errno", None)
        why = os.strerror(code) if isinstance(code, int) else str(exc)
        raise PortGone(
            f"cannot open port {port} ({why}); check that the adapter is plugged in and "
            f"that {port} is its device (ls /dev/serial/by-id/)"
        ) from None
    if not ok or not handler.setBaudRate(baudrate):
        raise BusDisconnected(f"port {port}: dynamixel-sdk refused baud rate {baudrate}")
    return handler, sdk.PacketHandler(float(protocol))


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
        self.protocol = head.bus.protocol_number
        self._wire = _WIRES[self.protocol]
        # Late replies thrown away as stray bytes are counted in this protocol's shortest one.
        self.faults.replies.min_reply_bytes = self._wire.overhead
        self._port, self._ph = _open_port(
            self.port_name, head.bus.baudrate, head.bus.latency_timer_ms, self.protocol
        )
        self._sync_write = sdk.GroupSyncWrite(
            self._port, self._ph, *self._wire.registers["goal_position"]
        )
        families = {ct.MODELS[s.model].family for s in head.servos}
        self._bulk_1 = self.protocol == 1 and families == {"mx"}
        self._indirect = {s.name: ct.indirect_data_address(s.model) for s in head.servos}
        self._fast_possible = self.protocol == 2 and head.bus.fast_read and families == {"x"}
        self._fast_mapped = False
        self._turn = 0  # where the direct reads of a frame start (rotating)
        self._fast_failed: deque[bool] = deque(maxlen=FAST_WINDOW)
        self._fast_rest = 0  # frames to read by plain sync read, the fast read failing
        self._by_id = {s.id: s.name for s in head.servos}
        self.fast_read_enabled = True
        """False: plain sync reads even where fast reads are set up (the benchmark's switch)."""
        self.watchdog = BusWatchdog(self, head, clock=self._now)
        """The X series' Bus Watchdog(98): armed at connect, turned off at close."""

    @property
    def read_mode(self) -> str:
        """How :meth:`read_states` asks now: ``fast_sync_read`` / ``fast_bulk_read`` (2.0,
        X series, Indirect Data mapped; bulk where the servos' Indirect Data addresses
        differ), ``sync_read`` (2.0 otherwise, and for a while after fast reads failed
        often: :data:`FAST_FAILURES`), ``bulk_read`` (1.0, all MX) or ``read`` (1.0, one
        READ a servo)."""
        if self.protocol == 1:
            return "bulk_read" if self._bulk_1 else "read"
        if not (self._fast_mapped and self.fast_read_enabled) or self._fast_rest > 0:
            return "sync_read"
        addresses = {self._indirect[n] for n in self.active}
        return "fast_sync_read" if len(addresses) == 1 else "fast_bulk_read"

    @contextlib.contextmanager
    def frame_budget(self, seconds: float | None) -> Iterator[None]:
        port = self._port
        before = port.deadline, port.fresh
        port.deadline = None if seconds is None else port.getCurrentTime() + 1e3 * max(seconds, 0)
        port.fresh = seconds is not None
        try:
            yield
        finally:
            port.deadline, port.fresh = before

    def has_frame_time(self) -> bool:
        """No budget, the frame's first read, or time left for a healthy reply."""
        port = self._port
        left = port.left_ms()
        return left is None or port.fresh or port.reserved or left >= port.needed_ms()

    def recover(self) -> bool:
        # A rejoin's ping (two transactions in 1.0) waits what a healthy reply needs even
        # past the frame's end: a lost servo costs at most that, once a ping interval.
        port = self._port
        if not self.has_frame_time():
            return False
        before, port.reserved = port.reserved, True
        try:
            return super().recover()
        finally:
            port.reserved = before

    def connect(self) -> None:
        super().connect()
        if self._fast_possible:
            self._fast_mapped = all(self._map_indirect(n) for n in self.active)
        self.watchdog.arm(self.active, self.setup_retries)

    def rejoin(self, name: str) -> None:
        super().rejoin(name)
        if self._fast_mapped:  # a reboot (or a brown-out) reset its RAM: map it again
            self._fast_mapped = self._map_indirect(name)
        self.watchdog.arm([name], self.setup_retries)

    def close(self, torque_off: bool | None = None) -> None:
        if not self._closed and self._gone is None and self.port_gone() is None:
            self.watchdog.disarm()  # a head left powered must not stop on its own later
        super().close(torque_off)

    def _map_indirect(self, name: str) -> bool:
        """Point ``name``'s Indirect Address 1..11 at its load, velocity, position and
        temperature bytes (one WRITE of 22 bytes); False, logged, if it does not take it."""
        data = [b for v in ct.indirect_pointers() for b in (v & 0xFF, v >> 8)]
        sid = self._id(name)

        def call() -> tuple[None, int, int]:
            result, error = self._ph.writeTxRx(
                self._port, sid, ct.INDIRECT_ADDRESS_1, len(data), data
            )
            return None, result, error

        try:
            self._transact(name, "map indirect addresses", call, retries=self.setup_retries)
        except ServoError as exc:
            self._fault(exc)
            log.warning("servo %s: %s; reading the head by plain sync read", name, exc)
            return False
        return True

    # --- what differs between the protocols -----------------------------------------------

    @property
    def eeprom_needs_torque_off(self) -> bool:
        # X series: EEPROM writes need Torque Enable = 0. AX/MX: only Lock(47) locks it.
        return self.protocol == 2

    def limit_registers(self, low: int, high: int) -> dict[str, int]:
        if self.protocol == 2:
            return super().limit_registers(low, high)
        # Joint mode is CW/CCW Angle Limit not both 0 (min < max makes sure of it).
        return {"cw_angle_limit": int(low), "ccw_angle_limit": int(high)}

    def clear_hardware_error(self, name: str) -> str:
        """Clear a servo's hardware error; returns what was done.

        Protocol 2.0: REBOOT (RAM back to factory values: torque off, goal = present). 1.0
        has no REBOOT: Torque Limit(34) is written back to Max Torque(14), which clears an
        overload alarm (an overheating one stays until the motor has cooled).
        """
        if self.protocol == 2:
            sid = self._id(name)

            def call() -> tuple[None, int, int]:
                result, error = self._ph.reboot(self._port, sid)
                return None, result, error

            self._transact(name, "reboot", call, retries=self.setup_retries, alert_ok=True)
            return "rebooted"
        retries = self.setup_retries
        # Torque off first: with Torque Enable still 1 the horn would drive to the goal it
        # had before the alarm the moment Torque Limit is back (recovery sets the goal to
        # where the horn is, then turns torque on).
        self.write_register(name, "torque_enable", 0, retries=retries, alert_ok=True)
        top = self.read_register(name, "max_torque", retries=retries, alert_ok=True)
        self.write_register(name, "torque_limit", top, retries=retries, alert_ok=True)
        return f"torque off, torque limit written back to {top}"

    def limp_reason(self, name: str, *, retries: int | None = None) -> str:
        why = super().limp_reason(name, retries=retries)
        if why or self.protocol != 1:
            return why
        # 1.0: an alarm shutdown sets Torque Limit(34) to 0 and leaves Torque Enable at 1.
        if self.read_register(name, "torque_limit", retries=retries, alert_ok=True) == 0:
            return "Torque Limit(34) is 0"
        return ""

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
        # Stray bytes are discarded before every packet, not only before a failed one.
        ledger.stray_bytes = self._port.stray_bytes
        ledger.sent(name, expects_reply=True)
        if result != sdk.COMM_SUCCESS:
            self._port.drain()
        sid = self._id(name)
        # Whole replies of other IDs in the window (another servo's, a fast read's) came
        # late to earlier requests: the parser skipped them; they are none of this one's.
        _ends, late, own = self._judge_window(lambda pid, _size: pid == sid)
        ledger.late_replies += late
        ledger.stray_bytes = self._port.stray_bytes
        if result == sdk.COMM_SUCCESS:
            self._port.replied()
            ledger.outcome(name, "answered")
            return
        if result == MISMATCHED_REPLY:
            ledger.late_replies += 1  # its own earlier reply; this one's did not come in time
            ledger.outcome(name, "no_reply")
            return
        ledger.outcome(name, "corrupt" if own else "no_reply")

    def _judge_window(
        self, mine: Callable[[int, int], bool]
    ) -> tuple[list[tuple[int, int]], int, bytes]:
        """The reply window's whole status packets (:func:`status_packets`) sorted into this
        read's and late ones: ``(ends, late, own)``. ``mine(id, size)`` says which may be
        this read's (the first such a servo); ``ends`` holds each one's ID and where it
        ends among ``own``, the window's bytes without the ``late`` packets (replies to
        earlier requests that came in this read's window)."""
        port = self._port
        window = bytes(port.window)
        ends: list[tuple[int, int]] = []
        seen: set[int] = set()
        late = 0
        own = bytearray()
        start = 0
        for offset, size, pid in status_packets(window, self.protocol):
            if pid not in seen and mine(pid, size):
                seen.add(pid)
                own += window[start : offset + size]
                ends.append((len(own), pid))
            else:
                # A late fast read's packet holds one reply a servo listed in it.
                parts = (size - _FAST_PARTS) // (ct.FAST_STATE_LENGTH + 4)
                late += max(1, parts) if pid == sdk.BROADCAST_ID else 1
                own += window[start:offset]
                self._alive(window[offset : offset + size], pid)
            start = offset + size
        own += window[start:]
        stale, port.stale = bytes(port.stale), bytearray()
        for offset, size, pid in status_packets(stale, self.protocol):
            self._alive(stale[offset : offset + size], pid)
        return ends, late, bytes(own)

    def _alive(self, packet: bytes, pid: int) -> None:
        """A whole late reply came from ``pid`` (or, a fast read's, from the servos whose
        parts it holds): slow, not silent, so its run of failed frames starts again."""
        ids = [pid]
        if pid == sdk.BROADCAST_ID:
            part = ct.FAST_STATE_LENGTH + 4
            ids = [packet[o + 1] for o in range(_FAST_PARTS, len(packet) - part + 1, part)]
        for sid in ids:
            name = self._by_id.get(int(sid))
            if name is not None and name not in self._lost:
                self._ok(name)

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
            if not self.has_frame_time():  # the frame's budget is spent: no attempt starts
                if last is not None:
                    break
                raise ServoError(name, OUT_OF_TIME, f"{op}: not sent, the frame's time is spent")
            self._port.is_using = False  # an earlier exception inside the SDK leaves it set
            value: T | None = None
            sent = self.watchdog.clock()
            try:
                try:
                    value, result, error = call()
                except IndexError:  # the SDK indexed a reply too short for the request
                    result, error = MISMATCHED_REPLY, 0
                self._account(name, result)
            except _PORT_ERRORS as exc:
                raise self._vanished(op, exc) from None
            if result == sdk.COMM_SUCCESS:
                self.watchdog.heard(name, sent)
            try:
                _check(result, error, name, op, alert_ok, self.protocol)
                return value  # type: ignore[return-value]  # a success always carries one
            except ServoError as exc:
                last = exc
                if exc.kind not in _RETRYABLE:
                    break
        assert last is not None
        raise last

    def _rx(self) -> tuple[list[int], int]:
        """One status packet from the port (the SDK's parser of this protocol)."""
        if self.protocol == 1:
            return self._ph.rxPacket(self._port)
        return self._ph.rxPacket(self._port, False)

    # --- registers ------------------------------------------------------------------------

    def register(self, register: str) -> tuple[int, int]:
        """(address, size) of a register name; ValueError names the known ones."""
        table = self._wire.registers
        try:
            return table[register]
        except KeyError:
            raise ValueError(
                f"no register {register!r} in Protocol {self.protocol}.0 servos; known: "
                f"{', '.join(sorted(table))}"
            ) from None

    def read_register(
        self, name: str, register: str, *, retries: int | None = None, alert_ok: bool = False
    ) -> int:
        if self.protocol == 1 and register == "hardware_error_status":
            return self._alarms(name, retries)
        address, size = self.register(register)
        data = self._transact(
            name, f"read {register}", self._reader(name, address, size), retries, alert_ok
        )
        return _decode(data, 0, size, signed=False)

    def _alarms(self, name: str, retries: int | None) -> int:
        """A Protocol 1.0 servo's alarm bits: the error byte of a one-byte READ."""
        address, size = self.register("present_temperature")
        reader = self._reader(name, address, size)

        def call() -> tuple[int, int, int]:
            _data, result, error = reader()
            return error & ct.ALARM_BITS_1, result, error

        return int(self._transact(name, "read alarms", call, retries, alert_ok=True))

    def _reader(self, name: str, address: int, size: int) -> Callable[[], tuple[Any, int, int]]:
        """One read of ``size`` bytes at ``address`` (the SDK's readTx and rxPacket, as its
        readRx does), refusing a reply whose parameters are not ``size`` bytes long."""
        sid = self._id(name)
        wire = self._wire

        def call() -> tuple[Any, int, int]:
            result = self._ph.readTx(self._port, sid, address, size)
            if result != sdk.COMM_SUCCESS:
                return [], result, 0
            while True:
                packet, result = self._rx()
                if result != sdk.COMM_SUCCESS or packet[wire.pkt_id] == sid:
                    break
            if result != sdk.COMM_SUCCESS:
                return [], result, 0
            data = packet[wire.pkt_data : -wire.tail]  # between the error byte and the CRC
            if len(data) != size:
                return [], MISMATCHED_REPLY, 0
            return data, result, int(packet[wire.pkt_error])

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
        if register in GOAL_REGISTERS:
            self.watchdog.before_goal(name)

        def call() -> tuple[None, int, int]:
            result, error = fn[size](self._port, sid, address, int(value) & (2 ** (8 * size) - 1))
            return None, result, error

        self._transact(name, f"write {register}", call, retries=retries, alert_ok=alert_ok)

    # --- the Bus interface ----------------------------------------------------------------

    def ping(self, name: str, *, retries: int | None = None) -> int:
        if self.protocol == 1:
            return self._ping_1(name, retries)
        call = partial(self._ph.ping, self._port, self._id(name))
        return int(self._transact(name, "ping", call, retries=retries))

    def _ping_1(self, name: str, retries: int | None) -> int:
        """Protocol 1.0: PING (its status has no data), then READ Model Number(0).

        The SDK's ``ping`` makes both in one call, two expected replies; made one by one,
        each is ledgered as the simulator counts it. Alarm bits are still an answer.
        """
        packet = [0] * 6
        packet[p1.PKT_ID] = self._id(name)
        packet[p1.PKT_LENGTH] = 2
        packet[p1.PKT_INSTRUCTION] = sdk.INST_PING

        def call() -> tuple[None, int, int]:
            _, result, error = self._ph.txRxPacket(self._port, list(packet))
            return None, result, error

        self._transact(name, "ping", call, retries=retries, alert_ok=True)
        return self.read_register(name, "model_number", retries=retries, alert_ok=True)

    def write_goals(self, goals: Mapping[str, int]) -> None:
        if self._closed:
            raise BusDisconnected(f"bus {self.port_name} is closed")
        for name in goals:
            if name not in self._lost:
                self.watchdog.before_goal(name)
        self._sync_write.clearParam()
        size = self._wire.registers["goal_position"][1]
        included = []
        for name, goal in goals.items():
            if name in self._lost:
                continue
            value = int(goal) & (2 ** (8 * size) - 1)
            self._sync_write.addParam(self._id(name), list(value.to_bytes(size, "little")))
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
        """The states of the active servos that answered.

        Within a frame's budget (:meth:`frame_budget`) each wait lasts what a healthy
        reply needs and ends by the frame's deadline; after the frame's first read, a read
        starts only with that much time left (:meth:`has_frame_time`). A fast read that
        failed is judged from its bytes; with time left a sync read finds who, and direct
        reads ask who it missed. A servo whose own reply did not come in the frame fails
        the frame (unless a late reply of its shows it alive); one not asked for lack of
        time is deferred to the next (:attr:`reads_deferred`), not failed.
        Direct reads take the servos in turn from a rotating start, so deferrals spread.
        A lost servo due for another try (:mod:`controller.recovery`) is tried first.
        """
        names = list(self.active)  # one that rejoins now is read from the next frame on
        # A lost servo due for its ping goes first in the frame (with a healthy reply's time:
        # after the states there may be none left), then the states of the others.
        recovered = self.recover()
        address, length = ct.STATE_BLOCK if self.protocol == 2 else ct.STATE_BLOCK_1
        replies: dict[str, tuple[int, list[int]]] = {}
        missed: dict[str, str] = {}  # no reply of its own (or a damaged one) this frame
        mode = self.read_mode
        sent = self.watchdog.clock()
        self._fast_rest = max(self._fast_rest - 1, 0)
        if names and mode != "read":
            self._port.is_using = False
            try:
                fast = None
                if mode.startswith("fast"):
                    fast, missed = self._fast_replies(names, mode)
                    self._fast_failed.append(fast is None)
                    if sum(self._fast_failed) >= FAST_FAILURES:
                        self._fast_rest = FAST_REST
                        self._fast_failed.clear()
                # No fast read, or one part of it missing or damaged, which fails the whole
                # read: a plain sync read finds out who.
                if fast is not None:
                    replies = fast
                elif self.has_frame_time():
                    # two direct reads of who it missed may follow
                    self._port.reserve_ms = 2 * self._port.following_ms()
                    try:
                        replies = self._group_read(names, address, length)
                    finally:
                        self._port.reserve_ms = 0.0
                    missed = {n: "timeout" for n in names if n not in replies}
            except _PORT_ERRORS as exc:
                raise self._vanished(mode.replace("_", " "), exc) from None
        states: dict[str, ServoState] = {}
        for name in names:
            if name not in replies:
                continue
            error, data = replies[name]
            self.watchdog.heard(name, sent)
            try:
                _check(sdk.COMM_SUCCESS, error, name, self.read_mode, False, self.protocol)
            except ServoError as exc:
                self._failed(exc)
                continue
            states[name] = self._state(name, data)
            self._ok(name)
        direct = [n for n in names if n not in replies]
        self._turn = (self._turn + 1) % max(len(direct), 1)
        order = direct[self._turn :] + direct[: self._turn]
        for i, name in enumerate(order):
            if name in self._lost:
                continue
            # Each read leaves the ones after it what a healthy reply needs.
            self._port.reserve_ms = (len(order) - 1 - i) * self._port.following_ms()
            try:
                # No group read (1.0 AX), or its reply did not come (or came damaged): ask
                # it directly, with the configured retries the frame has time for.
                data = self._transact(name, "read state", self._reader(name, address, length))
            except ServoError as exc:
                if exc.kind != OUT_OF_TIME:
                    self._failed(exc)
                elif name in missed:  # its reply did not come in this frame's group read
                    kind = missed[name]
                    self._failed(ServoError(name, kind, f"read state: {kind} in the frame"))
                else:
                    self.reads_deferred += 1
                continue
            finally:
                self._port.reserve_ms = 0.0
            states[name] = self._state(name, data)
            self._ok(name)
        if len(self.active) < len(names):  # the fast reads failed for a servo now lost
            self._fast_failed.clear()
            self._fast_rest = 0
        if not recovered:
            self.recover()
        return states

    def _group_read(
        self, names: list[str], address: int, length: int
    ) -> dict[str, tuple[int, list[int]]]:
        """Send one sync read (2.0) or bulk read (1.0, MX) of ``names``; their replies."""
        ids = [self._id(n) for n in names]
        if self.protocol == 2:
            result = self._ph.syncReadTx(self._port, address, length, ids, len(ids), False)
        else:
            param = [v for sid in ids for v in (length, sid, address)]
            result = self._ph.bulkReadTx(self._port, param, len(param))
        return self._sync_replies(names, length) if result == sdk.COMM_SUCCESS else {}

    def _fast_replies(
        self, names: list[str], mode: str
    ) -> tuple[dict[str, tuple[int, list[int]]] | None, dict[str, str]]:
        """One FAST_SYNC_READ / FAST_BULK_READ of the Indirect Data of ``names``: their
        ``(error, data)``, or None if the one status packet did not come whole; and then
        the servos whose part did not come (``"timeout"``) or came damaged (``"corrupt"``).

        The packet (ID 0xFE) holds one part a servo, in request order: error, ID, data,
        CRC (e-manual "Fast Sync Read"). Every part is ledgered as the simulator counts it
        (:meth:`controller.bus.ReplyLedger.fast_read`).
        """
        n = ct.FAST_STATE_LENGTH
        ids = [self._id(name) for name in names]
        # The sync read that finds who failed it, and two direct reads, may follow.
        port = self._port
        port.reserve_ms = port.following_ms(len(names) * 21) + 2 * port.following_ms()
        try:
            return self._fast_read(names, ids, mode, n)
        finally:
            port.reserve_ms = 0.0

    def _fast_read(
        self, names: list[str], ids: list[int], mode: str, n: int
    ) -> tuple[dict[str, tuple[int, list[int]]] | None, dict[str, str]]:
        if mode == "fast_sync_read":
            address = self._indirect[names[0]]
            result = self._ph.syncReadTx(self._port, address, n, ids, len(ids), True)
        else:
            param = []
            for name, sid in zip(names, ids, strict=True):
                address = int(self._indirect[name] or 0)
                param += [sid, address & 0xFF, address >> 8, n & 0xFF, n >> 8]
            result = self._ph.bulkReadTx(self._port, param, len(param), True)
        if result != sdk.COMM_SUCCESS:
            return None, {}
        while True:  # a late reply to an earlier request may come first: read on past it
            packet, result = self._ph.rxPacket(self._port, True)
            if result != sdk.COMM_SUCCESS or packet[_PKT_ID] == sdk.BROADCAST_ID:
                break
        part = n + 4  # error, ID, data, CRC
        if result != sdk.COMM_SUCCESS:  # all the parts that are coming, before judging them
            self._port.settle(_FAST_PARTS + len(names) * part)
        self._port.drain()
        ledger = self.faults.replies
        _ends, late, own = self._judge_window(lambda pid, _size: pid == sdk.BROADCAST_ID)
        ledger.late_replies += late
        if result == sdk.COMM_SUCCESS and packet[_PKT_ID] == sdk.BROADCAST_ID:
            got = {}
            for i, name in enumerate(names):
                o = _FAST_PARTS + i * part
                if o + part > len(packet) or packet[o + 1] != ids[i]:
                    break
                got[name] = (int(packet[o]), list(packet[o + 2 : o + 2 + n]))
            if len(got) == len(names):
                self._port.replied()
                ledger.fast_read(names, {name: "answered" for name in names})
                return got, {}
        outcomes = fast_outcomes(names, ids, own, part)
        ledger.fast_read(names, outcomes)
        ledger.stray_bytes = self._port.stray_bytes
        kinds = {"no_reply": "timeout", "corrupt": "corrupt"}
        return None, {n: kinds[o] for n, o in outcomes.items() if o in kinds}

    def _sync_replies(self, names: list[str], length: int) -> dict[str, tuple[int, list[int]]]:
        """Collect the status packets of one sync (or 1.0 bulk) read; ledger every reply.

        Every status packet of the read is ``overhead + length`` bytes. A damaged length
        field can make the SDK read on into the following packets (one fault, several
        failures): the packet it returns is then longer, and the bytes past its own length
        are handed back to the SDK to parse, so each reply is judged on its own bytes.
        """
        wire = self._wire
        size = wire.overhead + length
        wanted = {self._id(n): n for n in names}
        got: dict[str, tuple[int, list[int]]] = {}
        port = self._port
        while len(got) < len(names):
            packet, result = self._rx()
            if result == sdk.COMM_SUCCESS:
                name = wanted.get(int(packet[wire.pkt_id]))
                data = packet[wire.pkt_data : -wire.tail]
                if name is None or name in got or len(data) != length:
                    continue  # a late reply to an earlier request: counted from the bytes
                got[name] = (int(packet[wire.pkt_error]), data)
                continue
            if result != sdk.COMM_RX_CORRUPT:
                break
            if len(packet) > size:
                port.push_back(packet[size:])
                continue
            if port.isPacketTimeout() and not port.pending():
                break  # bytes already here are parsed even past the window: they came in time
        if len(got) == len(names):
            port.replied()
        port.drain()
        # Judged from the bytes: each reply of this read where it ended, without the late
        # replies to earlier requests (a fast read's too, which this parser cannot see).
        marks, late, own = self._judge_window(lambda pid, n: pid in wanted and n == size)
        ends = [(end, wanted[pid]) for end, pid in marks]
        ledger = self.faults.replies
        ledger.sync_read(names, ends, len(own), size)
        ledger.late_replies += late
        ledger.stray_bytes = port.stray_bytes
        return got

    def _state(self, name: str, data: Sequence[int]) -> ServoState:
        info = ct.MODELS[self._servos[name].model]
        temperature = float(data[10]) if len(data) > 10 else None  # a fast read's 11th byte
        if self.protocol == 1:  # position 2, speed 2, load 2; direction in bit 10
            return ServoState(
                position=float(_decode(data, 0, 2, signed=False)),
                velocity=ct.from_direction_bit(_decode(data, 2, 2, False)) * info.velocity_unit,
                effort=ct.from_direction_bit(_decode(data, 4, 2, False)) / info.effort_full_scale,
            )
        return ServoState(
            position=float(_decode(data, 6, 4)),
            velocity=_decode(data, 2, 4) * ct.TICKS_PER_S_PER_VELOCITY_UNIT,
            effort=_decode(data, 0, 2) / info.effort_full_scale,
            temperature=temperature,
        )

    def _close_port(self) -> None:
        if self._gone is None and self._port.ser is not None:
            with contextlib.suppress(*_PORT_ERRORS, AttributeError):
                # Replies that came after the last window are stray bytes too (the ledger's
                # late_max must cover them: the simulator counts them as sent).
                self._port.clearPort()
                self.faults.replies.stray_bytes = self._port.stray_bytes
        with contextlib.suppress(*_PORT_ERRORS):
            self._port.closePort()


PROTOCOLS: tuple[int, ...] = (2, 1)
"""The protocols :func:`scan` tries, in order."""

ALL_IDS_1 = tuple(range(0, 253))
"""Protocol 1.0 has no broadcast ping: without ``ids`` a scan pings each of these."""


def scan(
    port: str,
    baudrates: Iterable[int] = DEFAULT_SCAN_BAUDRATES,
    ids: Iterable[int] | None = None,
    latency_ms: float = 16.0,
    protocols: Iterable[int] = PROTOCOLS,
    progress: Callable[[int, int, str], None] | None = None,
) -> list[FoundServo]:
    """Servos answering on ``port`` at each baud rate in each protocol.

    Protocol 2.0: broadcast ping, or ping ``ids``; Protocol 1.0 (no broadcast ping): ping
    ``ids``, or every ID 0..252 (about 253 receive timeouts a rate), except at a rate where
    2.0 servos answered a broadcast ping already: one wire runs one protocol. Each servo
    found is reported with its protocol. ``progress(done, total, what)`` is called as IDs
    are checked (a broadcast ping checks all of them at once; a skipped pass counts as done).
    """
    found: list[FoundServo] = []
    handler, _ = _open_port(port, 1_000_000, latency_ms)
    wanted = None if ids is None else list(ids)
    bauds, protos = list(baudrates), list(protocols)
    per_pass = len(ALL_IDS_1) if wanted is None else len(wanted)
    total, done = per_pass * len(bauds) * len(protos), 0

    def checked(n: int, what: str) -> None:
        nonlocal done
        done += n
        if progress is not None:
            progress(done, total, what)

    try:
        for baud in bauds:
            if not handler.setBaudRate(baud):
                raise ValueError(f"baud rate {baud} is not one dynamixel-sdk accepts")
            answered_2 = False
            for protocol in protos:
                what = f"{baud} baud, protocol {protocol}.0"
                if protocol == 1 and wanted is None and answered_2:
                    checked(per_pass, what)
                    continue  # a 2.0 bus at this rate: no 1.0 servo shares its wire
                ph = sdk.PacketHandler(float(protocol))
                firmware = _WIRES[protocol].registers["firmware_version"][0]
                try:
                    answers = _scan_one(
                        handler, ph, protocol, wanted, firmware, partial(checked, what=what)
                    )
                except _PORT_ERRORS as exc:
                    why = io_error_reason(exc) or str(exc)
                    raise PortGone(f"port {port} went away during scan ({why})") from None
                answered_2 = answered_2 or (protocol == 2 and bool(answers))
                for sid, (number, fw) in sorted(answers.items()):
                    name = ct.model_name(number, protocol)
                    found.append(FoundServo(sid, baud, number, name, fw, protocol))
    finally:
        with contextlib.suppress(*_PORT_ERRORS):
            handler.closePort()
    return found


def _scan_one(
    handler: _Port,
    ph: Any,
    protocol: int,
    ids: list[int] | None,
    firmware: int,
    checked: Callable[[int], None] = lambda n: None,
) -> dict[int, tuple[int, int]]:
    """``{id: (model number, firmware or -1)}`` answering in one protocol at one rate;
    ``checked(n)`` after each ``n`` IDs checked."""
    answers: dict[int, tuple[int, int]] = {}
    handler.is_using = False
    if ids is None and protocol == 2:
        data, result = ph.broadcastPing(handler)
        handler.is_using = False
        if result == sdk.COMM_SUCCESS:
            answers = {int(i): (int(v[0]), int(v[1])) for i, v in data.items()}
        checked(len(ALL_IDS_1))
        return answers
    for sid in ALL_IDS_1 if ids is None else ids:
        handler.is_using = False
        number, result, _ = ph.ping(handler, sid)
        if result == sdk.COMM_SUCCESS:
            handler.is_using = False
            fw, result, _ = ph.read1ByteTxRx(handler, sid, firmware)
            answers[sid] = (int(number), int(fw) if result == 0 else -1)
        checked(1)
    handler.is_using = False
    return answers
