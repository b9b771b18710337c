"""The serial port as dynamixel-sdk sees it: :class:`DxlPort`, and opening one.

:class:`DxlPort` is the SDK's ``PortHandler`` with an exclusive open
(:mod:`controller.dxl.serial_port`), a receive wait that sleeps in ``select`` instead of
spinning, a frame's reply budget, the window of every byte received since the last packet
went out (the reply ledger judges replies from it), and :meth:`DxlPort.push_back`.
"""

from __future__ import annotations

import os
import select
import time
from collections import deque
from collections.abc import Sequence
from typing import Any

import serial

from controller.bus import BusDisconnected, PortGone
from controller.dxl import sdk
from controller.dxl.errors import PORT_ERRORS
from controller.dxl.serial_port import (
    WRITE_TIMEOUT_S,
    gone_reason,
    io_error_reason,
    is_url,
    open_exclusive,
    write_all,
)

REPLY_SAMPLES = 64
"""How many of the latest reply times say what a healthy reply needs."""


class DxlPort(sdk.PortHandler):
    """PortHandler: exclusive open, bounded latency, a receive wait that sleeps, byte counts.

    The SDK adds ``2 * LATENCY_TIMER`` (16 ms, an FTDI adapter's default) to every packet
    timeout and polls the port in a tight loop; a pty needs neither, and on a busy machine
    the spin starves the simulator's thread. Waiting in ``select`` frees the GIL.
    ``rx_bytes`` counts the bytes received since the last packet went out (the SDK clears
    the input before each); ``stray_bytes`` those thrown away then (late replies).
    :meth:`push_back` returns bytes to be read again (see :class:`controller.dxl.reads.GroupRead`).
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

    def unlock(self) -> None:
        """Let the SDK start a transaction: the one place ``is_using`` is written.

        The SDK sets ``is_using`` while a transaction runs and clears it on the paths it
        expects; an exception inside the SDK (a vanished port) or a packet sent without
        its reply read (a sync write, a group read's request) leaves it set, and the next
        call would fail as "port busy". Every attempt starts here instead."""
        self.is_using = False


def open_port(port: str, baudrate: int, latency_ms: float) -> DxlPort:
    """``port`` opened exclusively at ``baudrate``; :class:`PortGone` naming the fix if the
    OS cannot open it, :class:`BusDisconnected` if the SDK refuses the rate."""
    handler = DxlPort(port, latency_ms)
    try:
        ok = handler.openPort()
    except PORT_ERRORS as exc:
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
    return handler


def vanished(port: DxlPort, op: str, exc: BaseException) -> tuple[BusDisconnected, str | None]:
    """The exception a port error during ``op`` stands for, and why the port is gone
    (None: it is there but takes no bytes)."""
    name = port.port_name
    if isinstance(exc, serial.SerialTimeoutException):
        # The port is there but takes no bytes: not gone, yet no transaction can work.
        return BusDisconnected(
            f"port {name} took no bytes for {WRITE_TIMEOUT_S:g} s during {op}: "
            "is the other end (adapter, simulator) still reading?"
        ), None
    why = io_error_reason(exc) or gone_reason(name, port.ser) or str(exc)
    return PortGone(
        f"port {name} went away during {op} ({why}): the adapter was unplugged, "
        "lost power, or the simulator closed its pty"
    ), why
