"""The controller on the simulator's own clock, for tests whose result must not depend on how
fast the machine runs.

The head's simulated servos sit on an in-process :class:`sim.bus.SimBus` reached through the
``sim://`` pyserial transport (no pty, no serving thread: a request is answered when it is
written) and run on a :class:`sim.clock.SimClock` that moves only when the player sleeps. A
bus transaction then takes no time on that clock, a frame is never late or skipped, and
the same run gives the same numbers on a loaded machine as on an idle one. The real
``DynamixelBus`` and dynamixel-sdk talk to it, byte for byte as to a pty; what is left out
is the wire's own timing (replies come at once), which the pty tests keep.
"""

from __future__ import annotations

import contextlib
import dataclasses
import threading
from collections.abc import Iterator
from typing import Any

import numpy as np

from controller.config import HeadConfig, load_head
from controller.dxl import DynamixelBus
from controller.safety import SafetyLimiter
from sim.bus import SimBus
from sim.clock import SimClock
from sim.faults import FaultConfig
from sim.serial_port import register_bus, register_url_handler, unregister_bus
from talkinghead.limits import LOOKAHEAD_SENTENCES
from talkinghead.stages.producer import chunks, split_sentences
from talkinghead.stages.say import SayOptions, SayResult, say
from talkinghead.stages.simulator import sim_setup


class SimTime:
    """The simulator's clock as a player's ``clock`` and ``sleep``.

    Synthesis takes no time on it: before time moves on, the synthesis thread of a ``say``
    (its producer) is waited for, so a sentence is never late for the player, however slow
    the machine synthesizes. (A producer waits for room only past three sentences, so a
    text of at most three is synthesized whole before the clock first moves.)
    """

    def __init__(self, start: float = 100.0) -> None:
        self.clock = SimClock(start)
        self._before = set(threading.enumerate())  # other tests' threads are not ours

    def now(self) -> float:
        """Seconds on the simulator's clock."""
        return self.clock.now()

    def sleep(self, seconds: float) -> None:
        """Let ``seconds`` pass on the simulator's clock (at once in real time)."""
        for thread in threading.enumerate():
            if thread.name == "synthesis" and thread not in self._before:
                thread.join()
        if seconds > 0:
            self.clock.advance(seconds)


@contextlib.contextmanager
def sim_time_port(
    head: HeadConfig, *, faults: FaultConfig | None = None, seed: int | None = None
) -> Iterator[tuple[str, SimBus, SimTime]]:
    """``head``'s simulated servos on the simulator's clock (faults and seed laid over the
    head's ``[sim]`` table): the port URL to give ``say`` or a bus, the bus, its clock."""
    register_url_handler()
    time = SimTime()
    setup = sim_setup(head).with_overrides(wire_timing=False, faults=faults, seed=seed)
    sim = SimBus(
        setup.build_servos(time.clock),
        baudrate=setup.baudrate,
        faults=setup.faults,
        seed=setup.seed,
        clock=time.clock,
    )
    sim.start()
    url = register_bus(sim)
    try:
        yield url, sim, time
    finally:
        unregister_bus(url)


@contextlib.contextmanager
def sim_time_bus(
    head: HeadConfig, *, faults: FaultConfig | None = None, seed: int | None = None
) -> Iterator[tuple[DynamixelBus, SimBus, SimTime]]:
    """A :class:`DynamixelBus` for ``head`` on :func:`sim_time_port`; closed at the end."""
    with sim_time_port(head, faults=faults, seed=seed) as (url, sim, time):
        bus = DynamixelBus.for_head(head.with_bus(port=url, latency_timer_ms=1.0), clock=time.now)
        try:
            yield bus, sim, time
        finally:
            bus.close(torque_off=False)


def say_on_sim_time(
    options: SayOptions, *, faults: FaultConfig | None = None, seed: int | None = None
) -> tuple[SayResult, dict[str, Any]]:
    """``say`` on the simulator's clock: the result and the simulator's statistics. The
    head is ``options.head`` (its ``[sim]`` table applies); ``options.bus`` is set here.
    A text has at most three sentences (see :class:`SimTime`)."""
    if options.text is not None:
        pieces = [p for sentence in split_sentences(options.text) for p in chunks(sentence)]
        if len(pieces) > LOOKAHEAD_SENTENCES:  # the producer would wait for the playhead
            raise ValueError("on the simulator's clock a say takes at most three sentences")
    head = load_head(options.head)
    with sim_time_port(head, faults=faults, seed=seed) as (url, sim, time):
        result = say(dataclasses.replace(options, bus=url), clock=time.now, sleep=time.sleep)
        return result, sim.stats()


def bring_up(bus: DynamixelBus, head: HeadConfig) -> SafetyLimiter:
    """Connect, start a limiter at the present positions and turn torque on (as
    ``BusSession`` does)."""
    bus.connect()
    states = bus.read_states()
    limiter = SafetyLimiter(head.servos)
    limiter.reset([states[n].position if n in states else np.nan for n in head.names])
    bus.set_torque(True)
    return limiter
