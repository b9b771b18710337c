"""How the bus reads its servos' present state each frame, one reader per kind of bus.

:func:`choose_reader` picks one at connect, from the protocol and the servos' families:

- :class:`PerServoRead`: one READ a servo (Protocol 1.0 with an AX on the bus: 1.0 has no
  sync read, and an AX has no BULK_READ).
- :class:`BulkRead1`: one BULK_READ of every servo (1.0, all MX), sent through
  ``ph.bulkReadTx`` and read back packet by packet (dynamixel-sdk 4.1's ``GroupBulkRead``
  cannot send a 1.0 bulk read).
- :class:`SyncRead`: one SYNC_READ (2.0; the PWM node, or ``fast_read = false``).
- :class:`FastRead`: FAST_SYNC_READ / FAST_BULK_READ of Indirect Data mapped at connect
  (2.0, all X series): one status packet for the whole head. It falls back to the sync
  read when it fails often (:data:`FAST_FAILURES`) and maps a servo again on rejoin.

Every reader ends a frame the same way (:meth:`Reader.read_states`): a servo whose group
reply did not come is asked directly, in turn, while the frame has time.
"""

from __future__ import annotations

import logging
from collections import deque
from typing import TYPE_CHECKING

from controller import control_table as ct
from controller.bus import OUT_OF_TIME, ServoError, ServoState
from controller.dxl import sdk
from controller.dxl.fast_read import FAST_PARTS_AT, fast_outcomes
from controller.dxl.protocol import Protocol
from controller.dxl.transact import Transactor

if TYPE_CHECKING:
    from controller.dxl.bus import DynamixelBus

log = logging.getLogger("controller.dxl.bus")

Replies = dict[str, tuple[int, list[int]]]
"""Servo name → (status error field, data) of the replies a group read got."""

FAST_WINDOW = 10
FAST_FAILURES = 3
FAST_REST = 50
"""A fast read fails whole on one lost part: when :data:`FAST_FAILURES` of the last
:data:`FAST_WINDOW` failed, the next :data:`FAST_REST` frames read by plain sync read
(a reply a servo: one lost costs that servo's reply only), then fast reads are tried again."""


class Reader:
    """The frame's read of the present state: one READ a servo (the 1.0 AX bus)."""

    def __init__(self, bus: DynamixelBus, tx: Transactor) -> None:
        self.bus = bus
        self.tx = tx
        self._turn = 0  # where the direct reads of a frame start (rotating)

    @property
    def mode(self) -> str:
        """How the next frame asks (``DynamixelBus.read_mode``)."""
        return "read"

    def connect(self) -> None:
        """Prepare the servos now set up (nothing to do for most readers)."""

    def rejoin(self, name: str) -> None:
        """Prepare servo ``name`` again after it rejoined."""

    has_group = False
    """Whether a frame starts with one read of every servo (:meth:`group`)."""

    def group(
        self, names: list[str], address: int, length: int, mode: str
    ) -> tuple[Replies, dict[str, str]]:
        """The group phase of a frame read in ``mode``: the replies, and the servos whose
        own reply did not come (or came damaged) by fault kind."""
        del names, address, length, mode
        return {}, {}

    def start_frame(self) -> None:
        """A frame starts (after its :attr:`mode` is taken)."""

    def after_frame(self, lost_some: bool) -> None:
        """A frame is over; ``lost_some``: a servo was lost in it."""

    def read_states(self) -> dict[str, ServoState]:
        """The states of the active servos that answered (``DynamixelBus.read_states``)."""
        bus = self.bus
        names = list(bus.active)  # one that rejoins now is read from the next frame on
        # A lost servo due for its ping goes first in the frame (with a healthy reply's time:
        # after the states there may be none left), then the states of the others.
        recovered = bus.recover()
        address, length = self.tx.protocol.state_block
        replies: Replies = {}
        missed: dict[str, str] = {}  # no reply of its own (or a damaged one) this frame
        mode = self.mode
        sent = bus.watchdog.clock()
        self.start_frame()
        if names and self.has_group:
            with self.tx.attempt(mode.replace("_", " ")):
                replies, missed = self.group(names, address, length, mode)
        states = self._checked(names, replies, sent)
        self._direct(names, replies, missed, address, length, states)
        self.after_frame(len(bus.active) < len(names))
        if not recovered:
            bus.recover()
        return states

    def _checked(self, names: list[str], replies: Replies, sent: float) -> dict[str, ServoState]:
        """The states in a group read's replies, each status error field judged."""
        bus = self.bus
        states: dict[str, ServoState] = {}
        for name in names:
            if name not in replies:
                continue
            error, data = replies[name]
            bus.watchdog.heard(name, sent)
            exc = self.tx.protocol.status_error(error, name, self.mode)
            if exc is not None:
                bus._failed(exc)
                continue
            states[name] = bus._state(name, data)
            bus._ok(name)
        return states

    def _direct(
        self,
        names: list[str],
        replies: Replies,
        missed: dict[str, str],
        address: int,
        length: int,
        states: dict[str, ServoState],
    ) -> None:
        """Ask the servos the group read did not bring directly, in turn from a rotating
        start (so deferrals spread), each leaving the ones after it a healthy reply's time."""
        bus, port = self.bus, self.tx.port
        direct = [n for n in names if n not in replies]
        self._turn = (self._turn + 1) % max(len(direct), 1)
        order = direct[self._turn :] + direct[: self._turn]
        for i, name in enumerate(order):
            if name in bus._lost:
                continue
            port.reserve_ms = (len(order) - 1 - i) * port.following_ms()
            try:
                # No group read (1.0 AX), or its reply did not come (or came damaged): ask
                # it directly, with the configured retries the frame has time for.
                data = self.tx.call(name, "read state", self.tx.reader(name, address, length))
            except ServoError as exc:
                if exc.kind != OUT_OF_TIME:
                    bus._failed(exc)
                elif name in missed:  # its reply did not come in this frame's group read
                    kind = missed[name]
                    bus._failed(ServoError(name, kind, f"read state: {kind} in the frame"))
                else:
                    bus.reads_deferred += 1
                continue
            finally:
                port.reserve_ms = 0.0
            states[name] = bus._state(name, data)
            bus._ok(name)


PerServoRead = Reader


class SyncRead(Reader):
    """One SYNC_READ of every servo (2.0); the packets read back one by one."""

    @property
    def mode(self) -> str:
        return "sync_read"

    has_group = True

    def group(
        self, names: list[str], address: int, length: int, mode: str
    ) -> tuple[Replies, dict[str, str]]:
        del mode
        if not self.bus.has_frame_time():
            return {}, {}
        return self._sync(names, address, length)

    def _sync(self, names: list[str], address: int, length: int) -> tuple[Replies, dict[str, str]]:
        """The group read, leaving two direct reads of who it missed their time."""
        port = self.tx.port
        port.reserve_ms = 2 * port.following_ms()
        try:
            replies = self._group_read(names, address, length)
        finally:
            port.reserve_ms = 0.0
        return replies, {n: "timeout" for n in names if n not in replies}

    def _request(self, ids: list[int], address: int, length: int) -> int:
        return int(self.tx.ph.syncReadTx(self.tx.port, address, length, ids, len(ids), False))

    def _group_read(self, names: list[str], address: int, length: int) -> Replies:
        """Send the group read of ``names``; their replies."""
        ids = [self.tx.sid(n) for n in names]
        result = self._request(ids, address, length)
        return self._replies(names, length) if result == sdk.COMM_SUCCESS else {}

    def _replies(self, names: list[str], length: int) -> Replies:
        """Collect the status packets of one sync (or 1.0 bulk) read; ledger every reply.

        Every status packet of the read is ``overhead + length`` bytes. A damaged length
        field can make the SDK read on into the following packets (one fault, several
        failures): the packet it returns is then longer, and the bytes past its own length
        are handed back to the SDK to parse, so each reply is judged on its own bytes.
        """
        tx = self.tx
        protocol, port = tx.protocol, tx.port
        size = protocol.overhead + length
        wanted = {tx.sid(n): n for n in names}
        got: Replies = {}
        while len(got) < len(names):
            packet, result = protocol.rx(tx.ph, port)
            if result == sdk.COMM_SUCCESS:
                name = wanted.get(int(packet[protocol.pkt_id]))
                data = protocol.data(packet)
                if name is None or name in got or len(data) != length:
                    continue  # a late reply to an earlier request: counted from the bytes
                got[name] = (int(packet[protocol.pkt_error]), data)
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
        marks, late, own = tx.judge_window(lambda pid, n: pid in wanted and n == size)
        ends = [(end, wanted[pid]) for end, pid in marks]
        ledger = self.bus.faults.replies
        ledger.sync_read(names, ends, len(own), size)
        ledger.late_replies += late
        ledger.stray_bytes = port.stray_bytes
        return got


class BulkRead1(SyncRead):
    """One Protocol 1.0 BULK_READ of every servo (all MX); read back packet by packet."""

    @property
    def mode(self) -> str:
        return "bulk_read"

    def _request(self, ids: list[int], address: int, length: int) -> int:
        param = [v for sid in ids for v in (length, sid, address)]
        return int(self.tx.ph.bulkReadTx(self.tx.port, param, len(param)))


class FastRead(SyncRead):
    """FAST_SYNC_READ / FAST_BULK_READ of each servo's Indirect Data (2.0, all X series):
    one status packet for the whole head, falling back to :class:`SyncRead`."""

    def __init__(self, bus: DynamixelBus, tx: Transactor) -> None:
        super().__init__(bus, tx)
        self._indirect = {s.name: ct.indirect_data_address(s.model) for s in bus.servos}
        self._mapped = False
        self._failures: deque[bool] = deque(maxlen=FAST_WINDOW)
        self._rest = 0  # frames to read by plain sync read, the fast read failing

    @property
    def mode(self) -> str:
        if not (self._mapped and self.bus.fast_read_enabled) or self._rest > 0:
            return "sync_read"
        addresses = {self._indirect[n] for n in self.bus.active}
        return "fast_sync_read" if len(addresses) == 1 else "fast_bulk_read"

    def connect(self) -> None:
        self._mapped = all(self._map_indirect(n) for n in self.bus.active)

    def rejoin(self, name: str) -> None:
        if self._mapped:  # a reboot (or a brown-out) reset its RAM: map it again
            self._mapped = self._map_indirect(name)

    def start_frame(self) -> None:
        self._rest = max(self._rest - 1, 0)

    def after_frame(self, lost_some: bool) -> None:
        if lost_some:  # the fast reads failed for a servo now lost
            self._failures.clear()
            self._rest = 0

    def group(
        self, names: list[str], address: int, length: int, mode: str
    ) -> tuple[Replies, dict[str, str]]:
        missed: dict[str, str] = {}
        if mode.startswith("fast"):
            fast, missed = self._fast_replies(names, mode)
            self._failures.append(fast is None)
            if sum(self._failures) >= FAST_FAILURES:
                self._rest = FAST_REST
                self._failures.clear()
            if fast is not None:
                return fast, missed
        # No fast read, or one part of it missing or damaged, which fails the whole read:
        # a plain sync read finds out who.
        if not self.bus.has_frame_time():
            return {}, missed
        return self._sync(names, address, length)

    def _map_indirect(self, name: str) -> bool:
        """Point ``name``'s Indirect Address 1..11 at its load, velocity, position and
        temperature bytes (one WRITE of 22 bytes); False, logged, if it does not take it."""
        tx = self.tx
        data = [b for v in ct.indirect_pointers() for b in (v & 0xFF, v >> 8)]
        sid = tx.sid(name)

        def call() -> tuple[None, int, int]:
            result, error = tx.ph.writeTxRx(tx.port, sid, ct.INDIRECT_ADDRESS_1, len(data), data)
            return None, result, error

        try:
            tx.call(name, "map indirect addresses", call, retries=self.bus.setup_retries)
        except ServoError as exc:
            self.bus._fault(exc)
            log.warning("servo %s: %s; reading the head by plain sync read", name, exc)
            return False
        return True

    def _fast_replies(self, names: list[str], mode: str) -> tuple[Replies | None, dict[str, str]]:
        """One FAST_SYNC_READ / FAST_BULK_READ of the Indirect Data of ``names``: their
        ``(error, data)``, or None if the one status packet did not come whole; and then
        the servos whose part did not come (``"timeout"``) or came damaged (``"corrupt"``).

        The packet (ID 0xFE) holds one part a servo, in request order: error, ID, data,
        CRC (e-manual "Fast Sync Read"). Every part is ledgered as the simulator counts it
        (:meth:`controller.bus.ReplyLedger.fast_read`).
        """
        ids = [self.tx.sid(name) for name in names]
        # The sync read that finds who failed it, and two direct reads, may follow.
        port = self.tx.port
        port.reserve_ms = port.following_ms(len(names) * 21) + 2 * port.following_ms()
        try:
            if self._request_fast(names, ids, mode) != sdk.COMM_SUCCESS:
                return None, {}
            return self._collect_fast(names, ids)
        finally:
            port.reserve_ms = 0.0

    def _request_fast(self, names: list[str], ids: list[int], mode: str) -> int:
        n = ct.FAST_STATE_LENGTH
        tx = self.tx
        if mode == "fast_sync_read":
            address = self._indirect[names[0]]
            return int(tx.ph.syncReadTx(tx.port, address, n, ids, len(ids), True))
        param = []
        for name, sid in zip(names, ids, strict=True):
            address = int(self._indirect[name] or 0)
            param += [sid, address & 0xFF, address >> 8, n & 0xFF, n >> 8]
        return int(tx.ph.bulkReadTx(tx.port, param, len(param), True))

    def _collect_fast(
        self, names: list[str], ids: list[int]
    ) -> tuple[Replies | None, dict[str, str]]:
        tx = self.tx
        port = tx.port
        n = ct.FAST_STATE_LENGTH
        while True:  # a late reply to an earlier request may come first: read on past it
            packet, result = tx.ph.rxPacket(port, True)
            if result != sdk.COMM_SUCCESS or packet[sdk.P2.PKT_ID] == sdk.BROADCAST_ID:
                break
        part = n + 4  # error, ID, data, CRC
        if result != sdk.COMM_SUCCESS:  # all the parts that are coming, before judging them
            port.settle(FAST_PARTS_AT + len(names) * part)
        port.drain()
        ledger = self.bus.faults.replies
        _ends, late, own = tx.judge_window(lambda pid, _size: pid == sdk.BROADCAST_ID)
        ledger.late_replies += late
        if result == sdk.COMM_SUCCESS and packet[sdk.P2.PKT_ID] == sdk.BROADCAST_ID:
            got = {}
            for i, name in enumerate(names):
                o = FAST_PARTS_AT + i * part
                if o + part > len(packet) or packet[o + 1] != ids[i]:
                    break
                got[name] = (int(packet[o]), list(packet[o + 2 : o + 2 + n]))
            if len(got) == len(names):
                port.replied()
                ledger.fast_read(names, {name: "answered" for name in names})
                return got, {}
        outcomes = fast_outcomes(names, ids, own, part)
        ledger.fast_read(names, outcomes)
        ledger.stray_bytes = port.stray_bytes
        kinds = {"no_reply": "timeout", "corrupt": "corrupt"}
        return None, {n: kinds[o] for n, o in outcomes.items() if o in kinds}


def choose_reader(protocol: Protocol, families: set[str], fast_read: bool) -> type[Reader]:
    """The reader of a bus in ``protocol`` whose servos are of ``families`` (``ct.MODELS``'
    ``family``), ``fast_read`` as ``[bus] fast_read``."""
    if not protocol.has_sync_read:
        return BulkRead1 if families == {"mx"} else PerServoRead
    if protocol.has_fast_read and fast_read and families == {"x"}:
        return FastRead
    return SyncRead
