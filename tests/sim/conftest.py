"""Shared fixtures: a simulated bus served on a real pty, opened with the real dynamixel_sdk."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

import dynamixel_sdk
import pytest

from sim import PtyServer, SimServo
from sim.faults import FaultConfig

PROTOCOL = 2.0


Opened = tuple[PtyServer, dynamixel_sdk.PortHandler, dynamixel_sdk.Protocol2PacketHandler]


@pytest.fixture
def open_bus() -> Iterator[Callable[..., Opened]]:
    """Factory: ``open_bus(servos, **PtyServer options)`` -> (server, port, packet handler)."""
    opened: list[tuple[PtyServer, dynamixel_sdk.PortHandler]] = []

    def factory(
        servos: list[SimServo] | None = None, faults: FaultConfig | None = None, **kw: object
    ) -> Opened:
        if servos is None:
            servos = [SimServo(1, "XM430"), SimServo(2, "XL430"), SimServo(3, "XL330")]
        server = PtyServer(servos, faults=faults, **kw)  # type: ignore[arg-type]
        path = server.start()
        port = dynamixel_sdk.PortHandler(path)
        assert port.openPort()
        assert port.setBaudRate(1_000_000)
        opened.append((server, port))
        return server, port, dynamixel_sdk.PacketHandler(PROTOCOL)

    yield factory
    for server, port in opened:
        if port.is_open:
            with contextlib.suppress(OSError):
                port.closePort()
        server.stop()
