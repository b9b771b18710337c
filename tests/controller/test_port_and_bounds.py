"""One controller per port (issue 14 item 6) and bounded bus calls (item 7), against the
simulator's real pty with the real dynamixel-sdk. The command line's side (a second ``say``
process, ``scan --ids``, SIGTERM) is tests/talkinghead/test_cli_port.py."""

from __future__ import annotations

import os
import time

import pytest

from controller.bus import BusDisconnected, PortGone, PortInUse
from controller.config import load_head
from controller.dxl import DynamixelBus
from controller.dxl.serial_port import lock_holder
from sim import PtyServer


def test_a_second_bus_on_the_same_port_is_refused(pty: tuple[PtyServer, str]) -> None:
    server, path = pty
    head = load_head().with_bus(port=path, latency_timer_ms=8.0)
    first = DynamixelBus.for_head(head, torque_off_on_close=False)
    try:
        assert lock_holder(path) == os.getpid()
        packets = server.bus.packets_received
        with pytest.raises(PortInUse) as info:
            DynamixelBus.for_head(head, torque_off_on_close=False)
        assert path in str(info.value) and f"pid {os.getpid()}" in str(info.value)
        assert info.value.holder == os.getpid()
        assert server.bus.packets_received == packets  # the refused one sent nothing
        assert first.ping("jaw") == 1020  # the first one is undisturbed
    finally:
        first.close()
    second = DynamixelBus.for_head(head, torque_off_on_close=False)  # free again once closed
    second.close()


def test_a_closed_port_is_port_gone_not_silence(pty: tuple[PtyServer, str]) -> None:
    server, path = pty
    bus = DynamixelBus.for_head(load_head().with_bus(port=path, latency_timer_ms=8.0))
    try:
        assert bus.port_gone() is None
        server.stop()  # the pty closes: the OS now says EIO, and the device node goes
        with pytest.raises(PortGone):
            bus.ping("jaw")
        assert bus.port_gone() is not None
    finally:
        bus.close()


@pytest.mark.slow
def test_a_port_nobody_reads_cannot_hang_the_controller() -> None:
    # A pty whose other end is open but never read (a hung simulator or adapter): the
    # kernel buffer fills and a plain write would block for ever. The write timeout turns
    # that into BusDisconnected, not PortGone (the OS still has the port), and the exit
    # policy then gives up at once instead of blocking.
    import tty

    from controller.dxl.serial_port import WRITE_TIMEOUT_S
    from controller.exit_policy import apply_exit_policy

    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        head = load_head().with_bus(port=os.ttyname(slave), latency_timer_ms=1.0)
        bus = DynamixelBus.for_head(head)
        goals = {s.name: s.neutral for s in head.servos}
        with pytest.raises(BusDisconnected) as info:
            for _ in range(100_000):  # ~60 bytes each: the buffer is full long before
                bus.write_goals(goals)
        assert not isinstance(info.value, PortGone) and "took no bytes" in str(info.value)
        start = time.monotonic()
        out = apply_exit_policy(bus, "torque_off", player=None, port_gone=False, deadline_s=2.0)
        assert set(out.unconfirmed) == set(head.names)
        assert time.monotonic() - start < 2 * WRITE_TIMEOUT_S + 1.0  # a hang check
    finally:
        os.close(master)
        os.close(slave)
