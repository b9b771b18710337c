"""The Dynamixel bus over dynamixel-sdk: :class:`DynamixelBus`, Protocol 1.0 and 2.0.

The driver's parts, each in its module of :mod:`controller.dxl`:

- :mod:`~controller.dxl.sdk`: the one import of ``dynamixel_sdk``.
- :mod:`~controller.dxl.port`: the port (exclusive open, reply waits that sleep, the frame's
  reply budget, the byte window the ledger judges).
- :mod:`~controller.dxl.errors` and :mod:`~controller.dxl.transact`: SDK result codes become
  :mod:`controller.bus` exceptions in one place; every transaction is retried explicitly
  (``BusConfig.retries``) and its reply ledgered once, in one loop.
- :mod:`~controller.dxl.protocol` (:mod:`~controller.dxl.protocol1`,
  :mod:`~controller.dxl.protocol2`): what differs between the protocols.
- :mod:`~controller.dxl.reads`: how the present state is read each frame (chosen once,
  at construction, from the protocol and the servos' families).

A servo that fails ``BusConfig.lost_after`` frames in a row is marked lost, warned about
and skipped (:class:`~controller.servo_bus.ServoBus`). An I/O error from the port (the OS
says the adapter or pty is gone) is :class:`~controller.bus.PortGone`; a bus where no servo
answers any more is :class:`~controller.bus.BusDisconnected` with the port still open, so
the exit policy can keep trying.

Every bus call is bounded: one attempt waits at most the packet's wire time plus
``2 * latency_timer_ms + 2`` ms (latency at most 255 ms) for its reply and
``serial_port.WRITE_TIMEOUT_S`` for its write, and a call makes at most ``1 + retries``
attempts (retries at most 10). Goals go out by ``GroupSyncWrite`` in both protocols.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

from controller import control_table as ct
from controller.bus import BusDisconnected, PortGone, ServoState
from controller.bus_watchdog import GOAL_REGISTERS, BusWatchdog
from controller.config import BusConfig, HeadConfig, ServoConfig
from controller.dxl import sdk
from controller.dxl.errors import PORT_ERRORS
from controller.dxl.port import open_port
from controller.dxl.protocol import decode, protocol
from controller.dxl.reads import Reader, choose_reader
from controller.dxl.serial_port import gone_reason
from controller.dxl.transact import Transactor
from controller.servo_bus import ServoBus


class DynamixelBus(ServoBus):
    """Servos on one serial port (a USB adapter or the simulator's pty), run by the
    ``[bus]`` table ``config``; the other arguments as :class:`ServoBus`'s. Callers
    build a head's by :meth:`for_head`."""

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
        super().__init__(
            config,
            servos,
            port=port,
            label=label,
            torque_off_on_close=torque_off_on_close,
            clock=clock,
        )
        self.protocol = protocol(config.protocol_number)
        # Late replies thrown away as stray bytes are counted in this protocol's shortest one.
        self.faults.replies.min_reply_bytes = self.protocol.overhead
        self._port = open_port(self.port_name, config.baudrate, config.latency_timer_ms)
        self.tx = Transactor(self, self._port, self.protocol.packet_handler(), self.protocol)
        """The bus's transactions (:mod:`controller.dxl.transact`)."""
        self._sync_write = sdk.GroupSyncWrite(
            self._port, self.tx.ph, *self.protocol.register("goal_position")
        )
        families = {ct.MODELS[s.model].family for s in self.servos}
        reader = choose_reader(self.protocol, families, config.fast_read)
        self._reader: Reader = reader(self, self.tx)
        self._by_id = {s.id: s.name for s in self.servos}
        self.fast_read_enabled = True
        """False: plain sync reads even where fast reads are set up (the benchmark's switch)."""
        self.watchdog = BusWatchdog(self, clock=self._now)
        """The X series' Bus Watchdog(98): armed at connect, turned off at close."""

    @classmethod
    def for_head(cls, head: HeadConfig, port: str | None = None, **kw: Any) -> DynamixelBus:
        """The bus of ``head``'s servos on ``port`` (default: its ``[bus] port``); ``kw`` as
        the constructor's (``torque_off_on_close``, ``clock``)."""
        return cls(head.bus, head.servos, port=port, label=head.name, **kw)

    @property
    def read_mode(self) -> str:
        """How :meth:`read_states` asks now: ``fast_sync_read`` / ``fast_bulk_read`` (2.0,
        X series, Indirect Data mapped; bulk where the servos' Indirect Data addresses
        differ), ``sync_read`` (2.0 otherwise, and for a while after fast reads failed
        often: :data:`controller.dxl.reads.FAST_FAILURES`), ``bulk_read`` (1.0, all MX) or
        ``read`` (1.0, one READ a servo)."""
        return self._reader.mode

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
        self._reader.connect()
        self.watchdog.arm(self.active, self.setup_retries)

    def rejoin(self, name: str) -> None:
        super().rejoin(name)
        self._reader.rejoin(name)
        self.watchdog.arm([name], self.setup_retries)

    def close(self, torque_off: bool | None = None) -> None:
        if not self._closed and self.tx.gone is None and self.port_gone() is None:
            self.watchdog.disarm()  # a head left powered must not stop on its own later
        super().close(torque_off)

    # --- what differs between the protocols (the protocol object's) -----------------------

    @property
    def eeprom_needs_torque_off(self) -> bool:
        return self.protocol.eeprom_needs_torque_off

    def limit_registers(self, low: int, high: int) -> dict[str, int]:
        return self.protocol.limit_registers(low, high)

    def clear_hardware_error(self, name: str) -> str:
        """Clear a servo's hardware error; returns what was done.

        Protocol 2.0: REBOOT (RAM back to factory values: torque off, goal = present). 1.0
        has no REBOOT: Torque Limit(34) is written back to Max Torque(14), which clears an
        overload alarm (an overheating one stays until the motor has cooled).
        """
        return self.protocol.clear_hardware_error(self, name)

    def limp_reason(self, name: str, *, retries: int | None = None) -> str:
        why = super().limp_reason(name, retries=retries)
        return why or self.protocol.limp_reason(self, name, retries)

    def port_gone(self) -> str | None:
        if self.tx.gone is None and not self._closed:
            self.tx.gone = gone_reason(self.port_name, self._port.ser)
        return self.tx.gone

    # --- registers ------------------------------------------------------------------------

    def register(self, register: str) -> tuple[int, int]:
        """(address, size) of a register name; ValueError names the known ones."""
        return self.protocol.register(register)

    def read_register(
        self, name: str, register: str, *, retries: int | None = None, alert_ok: bool = False
    ) -> int:
        if register == "hardware_error_status":  # 1.0 keeps it in the error byte
            return self.protocol.read_alarms(self, name, retries, alert_ok)
        return self.read_address(name, register, retries, alert_ok)

    def read_address(
        self, name: str, register: str, retries: int | None = None, alert_ok: bool = False
    ) -> int:
        """Read register ``register`` of servo ``name`` at its address (no protocol's
        special case): its unsigned value."""
        address, size = self.register(register)
        reader = self.tx.reader(name, address, size)
        data = self.tx.call(name, f"read {register}", reader, retries, alert_ok)
        return decode(data, 0, size, signed=False)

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
        ph, port = self.tx.ph, self._port
        fn = {1: ph.write1ByteTxRx, 2: ph.write2ByteTxRx, 4: ph.write4ByteTxRx}[size]
        if register in GOAL_REGISTERS:
            self.watchdog.before_goal(name)

        def call() -> tuple[None, int, int]:
            result, error = fn(port, sid, address, int(value) & (2 ** (8 * size) - 1))
            return None, result, error

        self.tx.call(name, f"write {register}", call, retries=retries, alert_ok=alert_ok)

    # --- the Bus interface ----------------------------------------------------------------

    def ping(self, name: str, *, retries: int | None = None) -> int:
        return self.protocol.ping(self, name, retries)

    def write_goals(self, goals: Mapping[str, int]) -> None:
        if self._closed:
            raise BusDisconnected(f"bus {self.port_name} is closed")
        for name in goals:
            if name not in self._lost:
                self.watchdog.before_goal(name)
        self._sync_write.clearParam()
        size = self.register("goal_position")[1]
        included = []
        for name, goal in goals.items():
            if name in self._lost:
                continue
            value = int(goal) & (2 ** (8 * size) - 1)
            self._sync_write.addParam(self._id(name), list(value.to_bytes(size, "little")))
            included.append(name)
        if not included:
            return
        result = self.tx.send("sync write", self._sync_write.txPacket, self.config.retries)
        if result == sdk.COMM_SUCCESS:
            for name in included:
                self.faults.replies.sent(name, expects_reply=False)
            return
        if self.port_gone():
            raise PortGone(f"port {self.port_name} is gone ({self.tx.gone}) during sync write")
        raise BusDisconnected(f"port {self.port_name}: sync write failed (SDK code {result})")

    def read_states(self) -> dict[str, ServoState]:
        """The states of the active servos that answered (:mod:`controller.dxl.reads`).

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
        return self._reader.read_states()

    def _state(self, name: str, data: Sequence[int]) -> ServoState:
        return self.protocol.decode_state(data, ct.MODELS[self._servos[name].model])

    def _close_port(self) -> None:
        if self.tx.gone is None and self._port.ser is not None:
            with contextlib.suppress(*PORT_ERRORS, AttributeError):
                # Replies that came after the last window are stray bytes too (the ledger's
                # late_max must cover them: the simulator counts them as sent).
                self._port.clearPort()
                self.faults.replies.stray_bytes = self._port.stray_bytes
        with contextlib.suppress(*PORT_ERRORS):
            self._port.closePort()
