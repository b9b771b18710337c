"""The X series' Bus Watchdog(98) in the simulator, on its own clock (stepped by hand), as
the e-manual describes it: 20 ms units, watched while torque is on, the servo stops and its
goals become read-only when it expires, and only writing 0 clears it."""

from __future__ import annotations

import pytest

from dynamixel import protocol2 as p
from sim.bus import SimBus
from sim.clock import SimClock
from sim.servo import SimServo
from sim.watchdog import ERROR_VALUE, UNIT_S

WATCHDOG = 98
GOAL = 116
TORQUE = 64
PROFILE_VELOCITY = 112


def write(dxl_id: int, address: int, value: int, size: int) -> bytes:
    return p.build_packet(dxl_id, p.INST_WRITE, p.le_bytes(address, 2) + p.le_bytes(value, size))


def sync_write_goal(ids: list[int], goal: int) -> bytes:
    body = p.le_bytes(GOAL, 2) + p.le_bytes(4, 2)
    for dxl_id in ids:
        body += bytes([dxl_id]) + p.le_bytes(goal, 4)
    return p.build_packet(p.BROADCAST_ID, p.INST_SYNC_WRITE, body)


def status_error(replies: list) -> int:
    (reply,) = replies
    return reply.data[8]  # FF FF FD 00 ID LEN LEN 55 ERR


@pytest.fixture
def bus() -> tuple[SimBus, SimClock]:
    clock = SimClock()
    servos = [SimServo(1, "XM430", clock=clock, position=2048.0), SimServo(2, "XL330", clock=clock)]
    sim = SimBus(servos, clock=clock)
    sim.start()
    return sim, clock


def send(sim: SimBus, packet: bytes) -> list:
    return sim.receive(packet)


def wait(sim: SimBus, clock: SimClock, seconds: float) -> None:
    """Let ``seconds`` pass with the bus watching the line (an idle poll at the end)."""
    clock.advance(seconds)
    sim.poll()


def expired(servo: SimServo) -> bool:
    """The error as a client reads it (reading brings the servo up to the clock)."""
    return servo.read_field("bus_watchdog") == ERROR_VALUE


def arm(sim: SimBus, units: int) -> None:
    assert status_error(send(sim, write(1, TORQUE, 1, 1))) == 0
    assert status_error(send(sim, write(1, WATCHDOG, units, 1))) == 0


def test_it_expires_after_its_time_and_then_holds_the_horn(bus: tuple[SimBus, SimClock]) -> None:
    sim, clock = bus
    servo = sim.servos[1]
    arm(sim, 5)  # 100 ms
    # A slow move under way (Profile Velocity 20 units), so a stop is visible.
    assert status_error(send(sim, write(1, PROFILE_VELOCITY, 20, 4))) == 0
    assert status_error(send(sim, write(1, GOAL, 3000, 4))) == 0
    wait(sim, clock, 5 * UNIT_S - 0.001)
    assert servo.read_field("bus_watchdog") == 5  # not yet: 99 ms of silence
    assert not expired(servo)
    wait(sim, clock, 0.002)
    moving_at_trip = servo.position
    assert expired(servo) and servo.watchdog.trips == 1
    assert servo.read_field("bus_watchdog") == ERROR_VALUE  # -1 as a signed byte
    wait(sim, clock, 1.0)
    # Stopped where it was at the expiry (within the last integration step), torque on.
    assert servo.position == pytest.approx(moving_at_trip, abs=2.0)
    assert 2048 < servo.position < 2900
    assert servo.torque_enabled
    stats = sim.stats()["servos"]["1"]["bus_watchdog"]  # type: ignore[index]
    assert stats == {"value": ERROR_VALUE, "expired": True, "trips": 1}


def test_its_error_makes_goals_read_only_until_zero_is_written(
    bus: tuple[SimBus, SimClock],
) -> None:
    sim, clock = bus
    servo = sim.servos[1]
    arm(sim, 1)
    wait(sim, clock, 0.5)
    assert expired(servo)
    held = servo.position
    assert status_error(send(sim, write(1, GOAL, 2500, 4))) == p.ERR_DATA_RANGE
    send(sim, sync_write_goal([1], 2500))  # no status; refused all the same
    assert servo.read_field("goal_position") != 2500
    # Only 0 clears it: re-arming over the error is refused.
    assert status_error(send(sim, write(1, WATCHDOG, 5, 1))) == p.ERR_DATA_RANGE
    assert servo.read_field("bus_watchdog") == ERROR_VALUE
    assert status_error(send(sim, write(1, WATCHDOG, 0, 1))) == 0
    assert servo.read_field("bus_watchdog") == 0 and not servo.watchdog.tripped
    assert status_error(send(sim, write(1, GOAL, 2500, 4))) == 0
    wait(sim, clock, 1.0)
    assert servo.position == pytest.approx(2500, abs=2.0)
    assert held == pytest.approx(2048, abs=2.0)


def test_any_packet_addressed_to_it_feeds_it_and_others_do_not(
    bus: tuple[SimBus, SimClock],
) -> None:
    sim, clock = bus
    servo = sim.servos[1]
    arm(sim, 5)
    read = p.build_packet(1, p.INST_READ, p.le_bytes(132, 2) + p.le_bytes(4, 2))
    for packet in (read, sync_write_goal([1, 2], 2048), p.build_packet(1, p.INST_PING)):
        wait(sim, clock, 0.09)
        send(sim, packet)
        assert not expired(servo)
    for _ in range(3):  # servo 2's packets, and a sync write that leaves servo 1 out
        wait(sim, clock, 0.04)
        send(sim, p.build_packet(2, p.INST_PING))
        send(sim, sync_write_goal([2], 2048))
    assert expired(servo)


def test_it_watches_only_while_torque_is_on(bus: tuple[SimBus, SimClock]) -> None:
    sim, clock = bus
    servo = sim.servos[1]
    arm(sim, 1)
    assert status_error(send(sim, write(1, TORQUE, 0, 1))) == 0
    wait(sim, clock, 10.0)
    assert not expired(servo)
    assert status_error(send(sim, write(1, TORQUE, 1, 1))) == 0  # the write itself feeds it
    wait(sim, clock, 0.019)
    assert not expired(servo)
    wait(sim, clock, 0.002)
    assert expired(servo)


def test_it_expires_only_over_a_silence_the_bus_watched(bus: tuple[SimBus, SimClock]) -> None:
    """A simulator thread starved by a busy machine reads the queued packets late, all at
    once: they were sent in time, so they feed the watchdog, as a real servo's line would."""
    sim, clock = bus
    servo = sim.servos[1]
    arm(sim, 1)
    clock.advance(0.5)  # nobody read the line meanwhile
    send(sim, p.build_packet(1, p.INST_PING))
    assert not expired(servo)
    wait(sim, clock, 0.021)  # watched, and silent past the deadline
    assert expired(servo)


def test_zero_turns_it_off_and_reboot_resets_it(bus: tuple[SimBus, SimClock]) -> None:
    sim, clock = bus
    servo = sim.servos[1]
    arm(sim, 2)
    assert status_error(send(sim, write(1, WATCHDOG, 0, 1))) == 0
    wait(sim, clock, 5.0)
    assert not expired(servo)
    arm(sim, 2)
    wait(sim, clock, 0.1)
    assert expired(servo)
    assert status_error(send(sim, p.build_packet(1, p.INST_REBOOT))) == 0
    assert servo.read_field("bus_watchdog") == 0 and not servo.watchdog.tripped
    assert not servo.torque_enabled  # a reboot also turns torque off
