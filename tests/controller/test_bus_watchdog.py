"""The X series' Bus Watchdog(98) from the controller's side, on the simulator over a real pty
with the real dynamixel-sdk: armed at connect, off at close, and a watchdog that expired
while the controller was quiet (a pause, a servo silent for a while) never makes it lose a
goal. The silences here are sleeps at least twice the watchdog's time, so the servo has
expired however slow the machine is; nothing is timed."""

from __future__ import annotations

import time

import pytest

from controller.bus_watchdog import EXPIRED, watched_servos
from controller.config import ConfigError, default_head_path, load_head
from sim.faults import ServoFaults
from tests.controller.conftest import bus_on_sim

HEAD = load_head()
AX_HEAD = load_head(default_head_path().parent / "ax12-mouth.toml")


def sim_value(server: object, dxl_id: int) -> int:
    return int(server.servos[dxl_id].read_field("bus_watchdog"))  # type: ignore[attr-defined]


def test_connect_arms_it_and_close_turns_it_off() -> None:
    with bus_on_sim(HEAD) as (bus, server):
        bus.connect()
        units = HEAD.bus.bus_watchdog_ms // 20
        assert {s.id: sim_value(server, s.id) for s in HEAD.servos} == {
            s.id: units for s in HEAD.servos
        }
        assert bus.watchdog.as_dict()["servos"] == sorted(HEAD.names)
        bus.close()
        assert {sim_value(server, s.id) for s in HEAD.servos} == {0}


def test_an_expiry_left_by_a_dead_controller_is_cleared_at_connect() -> None:
    head = HEAD.with_bus(bus_watchdog_ms=100)
    with bus_on_sim(head) as (bus, server):
        jaw = server.servos[1]
        assert jaw.write_field("torque_enable", 1) == 0
        assert jaw.write_field("bus_watchdog", 5) == 0
        time.sleep(0.25)
        assert sim_value(server, 1) == EXPIRED  # as a controller killed mid-run leaves it
        bus.connect()
        assert sim_value(server, 1) == 5
        bus.write_goals({"jaw": 2100})
        bus.read_states()  # a round trip: the sim has handled the sync write before it
        assert jaw.read_field("goal_position") == 2100


@pytest.mark.parametrize("bridged", [False, True])
def test_goals_after_a_pause_longer_than_the_watchdog_are_not_lost(bridged: bool) -> None:
    """``bridged``: reads answered after the pause (they feed the watchdog, they do not
    clear it) come before the goal, as the pings of a rejoining servo do."""
    head = HEAD.with_bus(bus_watchdog_ms=100)
    with bus_on_sim(head) as (bus, server):
        bus.connect()
        bus.set_torque(True)
        bus.read_states()
        time.sleep(0.3)  # three times the watchdog: every servo stopped, goals refused
        assert {sim_value(server, s.id) for s in head.servos} == {EXPIRED}
        if bridged:
            bus.read_states()
            assert {sim_value(server, s.id) for s in head.servos} == {EXPIRED}
        goals = {s.name: s.neutral + 20 for s in head.servos}
        bus.write_goals(goals)
        bus.read_states()
        assert {s.name: server.servos[s.id].read_field("goal_position") for s in head.servos} == (
            goals
        )
        assert {sim_value(server, s.id) for s in head.servos} == {5}
        events = [e for e in bus.faults.events if e["kind"] == "bus_watchdog"]
        assert sorted(str(e["servo"]) for e in events) == sorted(head.names)
        assert bus.watchdog.expired == dict.fromkeys(head.names, 1)


def test_a_servo_silent_past_its_watchdog_rejoins_and_takes_goals() -> None:
    """The jaw hears nothing for 0.4 s (four watchdog times): it stops, is lost, is pinged,
    and rejoins; its rejoin writes a goal, which an expired watchdog would refuse."""
    head = HEAD.with_bus(bus_watchdog_ms=100, rejoin_interval_s=0.1)
    with bus_on_sim(head) as (bus, server):
        bus.connect()
        bus.set_torque(True)
        jaw = server.servos[1]
        with jaw.lock:
            jaw.set_faults(ServoFaults(silent_at=jaw.clock.now() - jaw.epoch, silent_for=0.4))
        goals = {s.name: s.neutral for s in head.servos}
        rejoined: dict[str, float] = {}
        deadline = time.monotonic() + 60.0  # a hang guard, not a timing
        while "jaw" not in rejoined and time.monotonic() < deadline:
            bus.write_goals(goals)
            bus.read_states()
            rejoined.update(bus.take_rejoined())
            time.sleep(0.02)
        assert "jaw" in rejoined
        kinds = [e["kind"] for e in bus.faults.events if e["servo"] == "jaw"]
        assert "servo_lost" in kinds and "bus_watchdog" in kinds and "servo_rejoined" in kinds
        bus.write_goals({**goals, "jaw": 2150})
        bus.read_states()
        assert jaw.read_field("goal_position") == 2150
        assert sim_value(server, 1) == 5


def test_only_x_series_servos_on_protocol_2_have_it() -> None:
    assert watched_servos(HEAD) == HEAD.names
    assert watched_servos(HEAD.with_bus(bus_watchdog_ms=0)) == ()
    assert watched_servos(AX_HEAD) == ()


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
