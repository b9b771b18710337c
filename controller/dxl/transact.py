"""Transactions on the bus: the one retry loop, and the one point replies are ledgered.

:meth:`Transactor.call` runs one request/reply exchange with the configured retries (and
within a frame's budget), turns the SDK's result code and the status packet's error field
into a :class:`~controller.bus.ServoError`, and ledgers each expected reply once in the
:class:`~controller.bus.ReplyLedger` from the bytes the port received (answered, nothing
came, or damaged bytes came): the simulator counts its injected faults in the same unit.
:meth:`Transactor.send` does the same for a packet no servo answers (a sync write).
A port error (the OS says the adapter or pty is gone) ends the bus as
:class:`~controller.bus.PortGone`.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any, TypeVar

from controller import control_table as ct
from controller.bus import OUT_OF_TIME, BusDisconnected, PortGone, ServoError
from controller.dxl import sdk
from controller.dxl.errors import MISMATCHED_REPLY, NOT_SENT, PORT_ERRORS, RETRYABLE, result_error
from controller.dxl.fast_read import FAST_PARTS_AT
from controller.dxl.port import DxlPort, vanished
from controller.dxl.protocol import Protocol

if TYPE_CHECKING:
    from controller.dxl.bus import DynamixelBus

T = TypeVar("T")

FAST_PART_SIZE = ct.FAST_STATE_LENGTH + 4
"""One servo's part of a fast status packet: error, ID, data, CRC."""


class Transactor:
    """The transactions of ``bus`` on ``port`` through the SDK's packet handler ``ph``."""

    def __init__(self, bus: DynamixelBus, port: DxlPort, ph: Any, protocol: Protocol) -> None:
        self.bus = bus
        self.port = port
        self.ph = ph
        self.protocol = protocol
        self.gone: str | None = None
        """Why the port is gone (the OS's words), once it is."""

    def sid(self, name: str) -> int:
        """Servo ``name``'s ID (ValueError naming the servos if none)."""
        return self.bus._id(name)

    def usable(self) -> None:
        """Raise unless a transaction may start: the bus is open and its port there."""
        if self.bus._closed:
            raise BusDisconnected(f"bus {self.port.port_name} is closed")
        if self.gone:
            raise PortGone(f"port {self.port.port_name} is gone ({self.gone})")

    def vanished(self, op: str, exc: BaseException) -> BusDisconnected:
        """The exception a port error during ``op`` stands for (noting the port gone)."""
        error, why = vanished(self.port, op, exc)
        if why is not None:
            self.gone = why
        return error

    @contextlib.contextmanager
    def attempt(self, op: str) -> Iterator[None]:
        """One attempt at ``op``: the port free for the SDK, port errors ending the bus."""
        self.port.unlock()  # an earlier exception inside the SDK leaves it set
        try:
            yield
        except PORT_ERRORS as exc:
            raise self.vanished(op, exc) from None

    def call(
        self,
        name: str,
        op: str,
        call: Callable[[], tuple[T, int, int]],
        retries: int | None = None,
        alert_ok: bool = False,
    ) -> T:
        """Run ``call`` (returning ``(value, result, error)``) with ``retries`` (default
        ``[bus] retries``) while the frame has time; its value, or the last
        :class:`ServoError` (at once for one no retry can fix)."""
        self.usable()
        bus = self.bus
        last: ServoError | None = None
        for _ in range(1 + (bus.config.retries if retries is None else retries)):
            if not bus.has_frame_time():  # the frame's budget is spent: no attempt starts
                if last is not None:
                    break
                raise ServoError(name, OUT_OF_TIME, f"{op}: not sent, the frame's time is spent")
            value: T | None = None
            sent = bus.watchdog.clock()
            with self.attempt(op):
                try:
                    value, result, error = call()
                except IndexError:  # the SDK indexed a reply too short for the request
                    result, error = MISMATCHED_REPLY, 0
                self.account(name, result)
            if result == sdk.COMM_SUCCESS:
                bus.watchdog.heard(name, sent)
            last = result_error(result, name, op) or self.protocol.status_error(
                error, name, op, alert_ok
            )
            if last is None:
                return value  # type: ignore[return-value]  # a success always carries one
            if last.kind not in RETRYABLE:
                break
        assert last is not None
        raise last

    def send(self, op: str, send: Callable[[], int], retries: int) -> int:
        """Send a packet no servo answers, up to ``1 + retries`` times until the SDK says
        it went out; the last result code."""
        result = sdk.COMM_TX_FAIL
        for _ in range(1 + retries):
            with self.attempt(op):
                result = send()
            if result == sdk.COMM_SUCCESS:
                break
        return result

    def reader(self, name: str, address: int, size: int) -> Callable[[], tuple[Any, int, int]]:
        """One read of ``size`` bytes at ``address`` (the SDK's readTx and rxPacket, as its
        readRx does), refusing a reply whose parameters are not ``size`` bytes long."""
        sid = self.sid(name)
        protocol, port, ph = self.protocol, self.port, self.ph

        def call() -> tuple[Any, int, int]:
            result = ph.readTx(port, sid, address, size)
            if result != sdk.COMM_SUCCESS:
                return [], result, 0
            while True:  # a late reply of another servo may come first: read on past it
                packet, result = protocol.rx(ph, port)
                if result != sdk.COMM_SUCCESS or packet[protocol.pkt_id] == sid:
                    break
            if result != sdk.COMM_SUCCESS:
                return [], result, 0
            data = protocol.data(packet)
            if len(data) != size:
                return [], MISMATCHED_REPLY, 0
            return data, result, int(packet[protocol.pkt_error])

        return call

    # --- the reply ledger -----------------------------------------------------------------

    def account(self, name: str, result: int) -> None:
        """Ledger one expected reply of ``name`` from the SDK result and the bytes seen."""
        if result in NOT_SENT:
            return
        port = self.port
        ledger = self.bus.faults.replies
        # Stray bytes are discarded before every packet, not only before a failed one.
        ledger.stray_bytes = port.stray_bytes
        ledger.sent(name, expects_reply=True)
        if result != sdk.COMM_SUCCESS:
            port.drain()
        sid = self.sid(name)
        # Whole replies of other IDs in the window (another servo's, a fast read's) came
        # late to earlier requests: the parser skipped them; they are none of this one's.
        _ends, late, own = self.judge_window(lambda pid, _size: pid == sid)
        ledger.late_replies += late
        ledger.stray_bytes = port.stray_bytes
        if result == sdk.COMM_SUCCESS:
            port.replied()
            ledger.outcome(name, "answered")
            return
        if result == MISMATCHED_REPLY:
            ledger.late_replies += 1  # its own earlier reply; this one's did not come in time
            ledger.outcome(name, "no_reply")
            return
        ledger.outcome(name, "corrupt" if own else "no_reply")

    def judge_window(
        self, mine: Callable[[int, int], bool]
    ) -> tuple[list[tuple[int, int]], int, bytes]:
        """The reply window's whole status packets (:meth:`Protocol.status_packets`) sorted
        into this read's and late ones: ``(ends, late, own)``. ``mine(id, size)`` says
        which may be this read's (the first such a servo); ``ends`` holds each one's ID and
        where it ends among ``own``, the window's bytes without the ``late`` packets
        (replies to earlier requests that came in this read's window)."""
        port = self.port
        window = bytes(port.window)
        ends: list[tuple[int, int]] = []
        seen: set[int] = set()
        late = 0
        own = bytearray()
        start = 0
        for offset, size, pid in self.protocol.status_packets(window):
            if pid not in seen and mine(pid, size):
                seen.add(pid)
                own += window[start : offset + size]
                ends.append((len(own), pid))
            else:
                # A late fast read's packet holds one reply a servo listed in it.
                parts = (size - FAST_PARTS_AT) // FAST_PART_SIZE
                late += max(1, parts) if pid == sdk.BROADCAST_ID else 1
                own += window[start:offset]
                self.alive(window[offset : offset + size], pid)
            start = offset + size
        own += window[start:]
        stale, port.stale = bytes(port.stale), bytearray()
        for offset, size, pid in self.protocol.status_packets(stale):
            self.alive(stale[offset : offset + size], pid)
        return ends, late, bytes(own)

    def alive(self, packet: bytes, pid: int) -> None:
        """A whole late reply came from ``pid`` (or, a fast read's, from the servos whose
        parts it holds): slow, not silent, so its run of failed frames starts again."""
        ids = [pid]
        if pid == sdk.BROADCAST_ID:
            ids = [
                packet[o + 1]
                for o in range(FAST_PARTS_AT, len(packet) - FAST_PART_SIZE + 1, FAST_PART_SIZE)
            ]
        bus = self.bus
        for sid in ids:
            name = bus._by_id.get(int(sid))
            if name is not None and name not in bus._lost:
                bus._ok(name)
