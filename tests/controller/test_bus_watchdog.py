"""The X series' Bus Watchdog(98) from the controller's side, with the real dynamixel-sdk:
armed at connect, off at close, and a watchdog that expired while the controller was
quiet (a pause, a servo silent for a while) never makes it lose a goal. The pauses run on
the simulator's own clock (``tests/sim_time.py``), the line watched to their end, so the
servos have expired however slow the machine is; nothing is timed."""

from __future__ import annotations

import dataclasses

import pytest

from controller.bus_watchdog import EXPIRED, watched_servos
from controller.config import ConfigError, default_head_path, load_head
from controller.dynamixel import DynamixelBus
from sim.bus import SimBus
from sim.faults import ServoFaults
from tests.controller.conftest import bus_on_sim
from tests.sim_time import SimTime, sim_time_bus

HEAD = load_head()
AX_HEAD = load_head(default_head_path().parent / "ax12-mouth.toml")
FAST = HEAD.with_bus(bus_watchdog_ms=100)


def sim_value(servos: dict, dxl_id: int) -> int:
    return int(servos[dxl_id].read_field("bus_watchdog"))


def pause(sim: SimBus, time: SimTime, seconds: float) -> None:
    """The controller says nothing for ``seconds``; the bus watches the silent line."""
    time.sleep(seconds)
    sim.poll()


def test_connect_arms_it_and_close_turns_it_off() -> None:
    with bus_on_sim(HEAD) as (bus, server):  # over a real pty
        bus.connect()
        units = HEAD.bus.bus_watchdog_ms // 20
        assert {s.id: sim_value(server.servos, s.id) for s in HEAD.servos} == {
            s.id: units for s in HEAD.servos
        }
        assert bus.watchdog.as_dict()["servos"] == sorted(HEAD.names)
        bus.close()
        assert {sim_value(server.servos, s.id) for s in HEAD.servos} == {0}


def test_an_expiry_left_by_a_dead_controller_is_cleared_at_connect() -> None:
    with sim_time_bus(FAST) as (bus, sim, time):
        jaw = sim.servos[1]
        assert jaw.write_field("torque_enable", 1) == 0
        assert jaw.write_field("bus_watchdog", 5) == 0
        pause(sim, time, 0.25)
        assert sim_value(sim.servos, 1) == EXPIRED  # as a controller killed mid-run leaves it
        bus.connect()
        assert sim_value(sim.servos, 1) == 5
        bus.write_goals({"jaw": 2100})
        assert jaw.read_field("goal_position") == 2100


def _quiet(bus: DynamixelBus, sim: SimBus, time: SimTime) -> None:
    bus.connect()
    bus.set_torque(True)
    bus.read_states()
    pause(sim, time, 0.3)  # three times the watchdog: every servo stopped, goals refused
    assert {sim_value(sim.servos, s.id) for s in FAST.servos} == {EXPIRED}


@pytest.mark.parametrize("bridged", [False, True])
def test_goals_after_a_pause_longer_than_the_watchdog_are_not_lost(bridged: bool) -> None:
    """``bridged``: reads answered after the pause (they feed the watchdog, they do not
    clear it) come before the goal, as the pings of a rejoining servo do."""
    with sim_time_bus(FAST) as (bus, sim, time):
        _quiet(bus, sim, time)
        if bridged:
            bus.read_states()
            assert {sim_value(sim.servos, s.id) for s in FAST.servos} == {EXPIRED}
        goals = {s.name: s.neutral + 20 for s in FAST.servos}
        bus.write_goals(goals)
        assert {s.name: sim.servos[s.id].read_field("goal_position") for s in FAST.servos} == (
            goals
        )
        assert {sim_value(sim.servos, s.id) for s in FAST.servos} == {5}
        events = [e for e in bus.faults.events if e["kind"] == "bus_watchdog"]
        assert sorted(str(e["servo"]) for e in events) == sorted(FAST.names)
        assert bus.watchdog.expired == dict.fromkeys(FAST.names, 1)


def test_without_the_check_those_goals_would_be_refused() -> None:
    """The same pause, the goal written straight past the driver's check: refused."""
    with sim_time_bus(FAST) as (bus, sim, time):
        _quiet(bus, sim, time)
        bus.watchdog.armed.clear()  # the driver no longer knows it armed them
        bus.write_goals({s.name: s.neutral + 20 for s in FAST.servos})
        assert {sim.servos[s.id].read_field("goal_position") for s in FAST.servos} == {2048}


def test_a_servo_silent_past_its_watchdog_rejoins_and_takes_goals() -> None:
    """The jaw hears nothing for 0.4 s (four watchdog times): it stops, is lost, is pinged,
    and rejoins; its rejoin writes a goal, which an expired watchdog would refuse."""
    head = FAST.with_bus(rejoin_interval_s=0.1)
    with sim_time_bus(head) as (bus, sim, time):
        bus.connect()
        bus.set_torque(True)
        jaw = sim.servos[1]
        with jaw.lock:
            jaw.set_faults(ServoFaults(silent_at=jaw.clock.now() - jaw.epoch, silent_for=0.4))
        goals = {s.name: s.neutral for s in head.servos}
        rejoined: dict[str, float] = {}
        for _ in range(100):  # 2 s on the simulator's clock
            bus.write_goals(goals)
            bus.read_states()
            rejoined.update(bus.take_rejoined())
            if "jaw" in rejoined:
                break
            time.sleep(0.02)
        assert "jaw" in rejoined
        kinds = [e["kind"] for e in bus.faults.events if e["servo"] == "jaw"]
        assert "servo_lost" in kinds and "bus_watchdog" in kinds and "servo_rejoined" in kinds
        assert [k for k in kinds if k == "bus_watchdog"] == ["bus_watchdog"]  # the jaw alone
        bus.write_goals({**goals, "jaw": 2150})
        assert jaw.read_field("goal_position") == 2150
        assert sim_value(sim.servos, 1) == 5


def test_only_x_series_servos_on_protocol_2_have_it() -> None:
    assert watched_servos(HEAD) == HEAD.names
    assert watched_servos(HEAD.with_bus(bus_watchdog_ms=0)) == ()
    assert watched_servos(AX_HEAD) == ()
    # A PWM node channel keeps its own watchdog, as the node is configured (firmware_proto).
    node = dataclasses.replace(HEAD.servos[1], model="TH-PWM-NODE")
    mixed = dataclasses.replace(HEAD, servos=(HEAD.servos[0], node, *HEAD.servos[2:]))
    assert watched_servos(mixed) == tuple(n for n in HEAD.names if n != node.name)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (30, "20 ms steps"),
        (60, "would trip between frames at 50 Hz"),
        (2560, "between 0 and 2540"),
        (True, "must be an integer"),
    ],
)
def test_bad_watchdog_times_are_refused(value: object, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        HEAD.with_bus(bus_watchdog_ms=value)
