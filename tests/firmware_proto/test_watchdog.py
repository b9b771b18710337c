"""The watchdog on a simulated clock: it fires after the timeout, each channel takes its safe
action (hold, neutral, release) and the status bit is set; the next valid packet clears it.

Portable: runs under CPython and, through test_micropython.py, under MicroPython.
"""

import pytest

from dynamixel import protocol2 as p
from firmware_proto.calibration import Calibration
from firmware_proto.config import ChannelSpec, NodeConfig
from firmware_proto.simnode import SimNode
from firmware_proto.watchdog import STATUS_LATCHED, STATUS_TRIPPED, Watchdog

TIMEOUT_MS = 200
RATE = 1000.0  # us/s


def make_node(timeout_ms=TIMEOUT_MS):
    channels = [
        ChannelSpec(1, calibration=Calibration(rate_us_per_s=RATE, safe_action="hold")),
        ChannelSpec(2, calibration=Calibration(rate_us_per_s=RATE, safe_action="neutral")),
        ChannelSpec(3, calibration=Calibration(rate_us_per_s=RATE, safe_action="release")),
    ]
    sim = SimNode(NodeConfig(channels, return_delay_us=0, watchdog_ms=timeout_ms))
    for dxl_id in (1, 2, 3):
        sim.write(dxl_id, 64, 1, 1)
        sim.write(dxl_id, 116, 3072, 4)  # towards 2500 us, 1000 us away: a full second
    return sim


def silence(sim, ms):
    """Let time pass with the loop running and no packet on the line, 1 ms at a time."""
    sim.run_ms(ms, step=1)


def test_no_trip_up_to_the_timeout_then_a_trip_just_after_it():
    sim = make_node()
    silence(sim, TIMEOUT_MS)
    assert sim.node.watchdog.status() == 0
    silence(sim, 1)
    assert sim.node.watchdog.status() == STATUS_TRIPPED | STATUS_LATCHED
    assert sim.node.watchdog.trips == 1
    silence(sim, 2000)
    assert sim.node.watchdog.trips == 1  # one trip per silence, not one per tick


def test_each_channel_takes_its_own_safe_action():
    sim = make_node()
    silence(sim, TIMEOUT_MS + 1)
    # 201 ms of a 1000 us/s ramp: every pulse is about 200 us past neutral (1500 us).
    held = sim.logs[1].pulse_us
    assert held == pytest.approx(1700.0, abs=RATE * 0.02)
    assert sim.logs[3].pulse_us is None  # release: no more pulses
    silence(sim, 1000)
    assert sim.logs[1].pulse_us == pytest.approx(held)  # hold: stays put
    assert sim.logs[2].pulse_us == pytest.approx(1500.0)  # neutral: back at the centre
    assert sim.logs[3].pulse_us is None


def test_going_to_neutral_keeps_to_the_rate_limit():
    sim = make_node()
    silence(sim, TIMEOUT_MS + 1)
    start = len(sim.logs[2].entries)
    silence(sim, 500)
    entries = sim.logs[2].entries[start - 1 :]
    for index in range(1, len(entries)):
        (t0, u0), (t1, u1) = entries[index - 1], entries[index]
        assert abs(u1 - u0) <= RATE * (t1 - t0) / 1000.0 + 1e-9
    assert entries[-1][1] < entries[0][1]


def test_the_registers_show_the_safe_state():
    sim = make_node()
    silence(sim, TIMEOUT_MS + 1)
    # Reading is a valid packet: it clears "tripped now" but "tripped since" stays latched.
    assert sim.read(3, 64, 1) == 0  # released channel reads torque off
    assert sim.read(2, 116, 4) == 2048  # neutral goal
    held_goal = sim.read(1, 116, 4)
    assert held_goal == Calibration().ticks_from_us(sim.logs[1].pulse_us)
    assert sim.read(1, 99, 1) == STATUS_LATCHED


def test_the_first_valid_packet_clears_it_and_control_resumes():
    sim = make_node()
    silence(sim, TIMEOUT_MS + 1)
    assert sim.node.watchdog.tripped
    (reply,) = sim.ask(2, p.INST_PING)
    assert reply.error == 0  # no alert bit: a tripped watchdog is not a hardware fault
    assert not sim.node.watchdog.tripped
    assert sim.node.watchdog.status() == STATUS_LATCHED
    # Torque back on for the released channel and new goals work again.
    sim.write(3, 64, 1, 1)
    sim.write(3, 116, 2048 + 512, 4)
    sim.run_ms(100, step=5)  # packets keep coming: no second trip
    sim.write(3, 116, 2048 + 512, 4)
    sim.run_ms(150, step=5)
    assert sim.node.watchdog.trips == 1
    assert sim.logs[3].pulse_us is not None
    # Writing 0 to Watchdog Status clears the latch on every channel; 1 is refused.
    assert sim.write(1, 99, 1, 1)[0].error == p.ERR_DATA_RANGE
    assert sim.write(1, 99, 0, 1)[0].error == 0
    assert sim.read(2, 99, 1) == 0


def test_packets_that_do_not_count_do_not_clear_it():
    sim = make_node()
    silence(sim, TIMEOUT_MS + 1)
    good = p.build_packet(1, p.INST_PING)
    assert sim.send(good[:-1] + bytes([good[-1] ^ 0x55])) == []  # bad CRC
    assert sim.send(p.build_packet(9, p.INST_PING)) == []  # another servo's packet
    assert sim.send(p.build_status(9, 0, b"")) == []  # another servo's reply
    assert sim.node.watchdog.tripped
    assert sim.send(sync_write_foreign()) == []  # a sync write that lists none of ours
    assert sim.node.watchdog.tripped
    sim.ask(p.BROADCAST_ID, p.INST_PING)
    assert not sim.node.watchdog.tripped


def sync_write_foreign():
    params = p.le_bytes(116, 2) + p.le_bytes(4, 2) + bytes([9]) + p.le_bytes(2048, 4)
    return p.build_packet(p.BROADCAST_ID, p.INST_SYNC_WRITE, params)


def test_bus_watchdog_register_sets_the_timeout_for_the_whole_node():
    sim = make_node()
    assert sim.read(2, 98, 1) == TIMEOUT_MS // 20
    assert sim.write(1, 98, 50, 1)[0].error == 0  # 50 x 20 ms = 1 s, node-wide
    assert sim.read(3, 98, 1) == 50
    silence(sim, 999)
    assert not sim.node.watchdog.tripped
    silence(sim, 2)
    assert sim.node.watchdog.tripped
    sim.write(1, 98, 0, 1)  # 0 = off
    silence(sim, 5000)
    assert sim.node.watchdog.trips == 1
    assert sim.write(1, 98, 128, 1)[0].error == p.ERR_DATA_RANGE


def test_disabled_and_not_armed_before_the_first_packet():
    sim = SimNode(NodeConfig([ChannelSpec(1)], watchdog_ms=100))
    silence(sim, 1000)
    assert sim.node.watchdog.trips == 0  # nobody has talked to us yet: nothing to guard
    sim = make_node(timeout_ms=0)
    silence(sim, 3000)
    assert sim.node.watchdog.trips == 0


def test_a_late_poll_still_trips_before_the_packet_that_ends_the_silence():
    # The loop is stalled past the timeout; the packet that ends the silence comes first.
    sim = make_node()
    sim.clock.advance_ms(TIMEOUT_MS + 50)
    sim.ask(1, p.INST_PING)
    assert sim.node.watchdog.trips == 1
    assert not sim.node.watchdog.tripped
    assert sim.logs[3].pulse_us is None  # the release happened


def test_wrapping_millisecond_counter():
    # A board's ticks_ms wraps (2**30 on most ports); ticks_diff handles it.
    period = 1 << 30

    def ticks_diff(a, b):
        return ((a - b + period // 2) % period) - period // 2

    dog = Watchdog(100, ticks_diff)
    dog.feed(period - 30)
    assert not dog.check(50)  # 80 ms later, across the wrap
    assert dog.check(71)  # 101 ms later
    assert dog.feed(80)  # the packet reports that it cleared a trip


@pytest.mark.parametrize("bad", [-1, 1.5, "100", True])
def test_bad_timeouts_are_refused(bad):
    with pytest.raises(ValueError, match="timeout_ms"):
        Watchdog(bad)
