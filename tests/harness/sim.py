"""The simulator behind a real pty for a head, as the app layer starts it, and a bus on it.

The simulator's start-up for a head file (:func:`server_for_head`, :func:`sim_setup`,
:data:`SIM_LATENCY_MS`) and :func:`connected` (a bus without the exit policy) are the app
layer's stages; this module is the one place the hardware-layer tests reach them through.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import pytest

from controller.config import HeadConfig
from controller.dxl import DynamixelBus
from controller.dxl.errors import RETRYABLE
from sim.pty_server import PtyServer
from talkinghead.stages.bus import connected
from talkinghead.stages.simulator import SIM_LATENCY_MS, server_for_head, sim_setup

__all__ = ["SIM_LATENCY_MS", "bus_on_sim", "connected", "pty", "server_for_head", "sim_setup"]

MACHINE_MADE_FAULTS = RETRYABLE | {"servo_lost", "servo_rejoined", "gap", "bus_watchdog"}
"""Fault kinds a loaded machine makes on a healthy simulated bus: replies it is too late for,
and what they lead to (a servo lost and rejoined, a gap between frames, an expired Bus
Watchdog). A test with no injected fault may see these, never a servo's own error (a
hardware error, a reboot, a failed recovery): how many depends on the machine's speed."""


@contextlib.contextmanager
def bus_on_sim(head: HeadConfig) -> Iterator[tuple[DynamixelBus, PtyServer]]:
    """A :class:`DynamixelBus` for ``head`` on a simulator of the same head over a pty, both
    closed at the end (the bus first, so its torque-off reaches a live sim)."""
    server = server_for_head(head)
    path = server.start()
    bus = DynamixelBus.for_head(head.with_bus(port=path, latency_timer_ms=SIM_LATENCY_MS))
    try:
        yield bus, server
    finally:
        bus.close()
        server.stop()


@pytest.fixture
def pty() -> Iterator[tuple[PtyServer, str]]:
    """The default head's simulator on a pty (a fixture): ``(server, device path)``."""
    server = server_for_head(None)
    path = server.start()
    yield server, path
    server.stop()
