"""The servo node on a byte-buffer UART and a simulated clock: the bytes a client would send,
the status packets a real X-series servo would give back, and the pulses on the PWM pins.

Portable: runs under CPython and, through test_micropython.py, under MicroPython. Packets are
built and decoded with the shared codec, whose own tests check it against the e-manual.
"""
# ruff: noqa: B905, RUF007 - MicroPython has neither zip(strict=) nor itertools.pairwise

import pytest

from dynamixel import protocol2 as p
from firmware_proto import node_table
from firmware_proto.calibration import Calibration
from firmware_proto.config import ChannelSpec, ConfigError, NodeConfig, config_from_dict
from firmware_proto.node import FRAME_MS, PREDECESSOR_TIMEOUT_MS
from firmware_proto.simnode import SimNode

GOAL = 116
TORQUE = 64
PRESENT = 132


def make_bench(channels=None, store=None, **kwargs):
    """A SimNode with two channels (5 runs backwards), no reply delay and no watchdog."""
    if channels is None:
        channels = [ChannelSpec(4), ChannelSpec(5, calibration=Calibration(direction=-1))]
    kwargs.setdefault("return_delay_us", 0)
    kwargs.setdefault("watchdog_ms", 0)  # test_watchdog.py covers it
    return SimNode(NodeConfig(channels, **kwargs), store=store)


def sync_write(ids_values, address=GOAL, size=4):
    params = p.le_bytes(address, 2) + p.le_bytes(size, 2)
    for dxl_id, value in ids_values:
        params += bytes([dxl_id]) + p.le_bytes(value, size)
    return p.build_packet(p.BROADCAST_ID, p.INST_SYNC_WRITE, params)


def sync_read(ids, address=126, size=10):
    params = p.le_bytes(address, 2) + p.le_bytes(size, 2) + bytes(ids)
    return p.build_packet(p.BROADCAST_ID, p.INST_SYNC_READ, params)


def test_ping_answers_with_the_node_model_number_for_each_channel():
    bench = make_bench()
    (reply,) = bench.ask(4, p.INST_PING)
    assert (reply.id, reply.error) == (4, 0)
    assert p.le_value(reply.data, 0, 2) == node_table.MODEL_NUMBER
    assert reply.data[2] == node_table.FIRMWARE_VERSION
    replies = bench.ask(p.BROADCAST_ID, p.INST_PING)
    assert [r.id for r in replies] == [4, 5]
    assert bench.ask(9, p.INST_PING) == []  # not ours: silence, as on a bus


def test_x_series_addresses_read_back_what_the_table_says():
    bench = make_bench()
    assert bench.read(4, 0, 2) == node_table.MODEL_NUMBER
    assert bench.read(4, 7, 1) == 4
    assert bench.read(4, 8, 1) == 3  # 1 Mbps
    assert bench.read(4, 11, 1) == 3  # position control
    assert bench.read(4, 48, 4) == 3072 and bench.read(4, 52, 4) == 1024
    assert bench.read(4, 116, 4) == 2048  # goal at neutral after boot
    assert bench.read(4, 132, 4, signed=True) == 2048
    # One 10-byte read covers load, velocity and position, as the controller reads it.
    (reply,) = bench.ask(4, p.INST_READ, p.le_bytes(126, 2) + p.le_bytes(10, 2))
    assert len(reply.data) == 10 and p.le_value(reply.data, 6, 4, True) == 2048


def test_torque_on_and_goal_drive_the_pulse_at_the_rate_limit():
    cal = Calibration(rate_us_per_s=1000.0, slew_deg_per_s=2000.0)
    bench = make_bench([ChannelSpec(4, calibration=cal)])
    log = bench.logs[4]
    assert log.pulse_us is None  # released at boot
    assert bench.write(4, TORQUE, 1, 1)[0].error == 0
    assert log.pulse_us == pytest.approx(1500.0)
    assert bench.write(4, GOAL, 2560, 4)[0].error == 0  # 2000 us: 500 us away
    start = bench.clock.ticks_ms()
    bench.run_ms(1000)
    assert log.pulse_us == pytest.approx(2000.0)
    moving = [(t, us) for t, us in log.entries if us is not None and t >= start]
    for (t0, u0), (t1, u1) in zip(moving, moving[1:]):
        assert abs(u1 - u0) <= 1000.0 * (t1 - t0) / 1000.0 + 1e-9
    # It took the time the rate limit allows: 0.5 s for 500 us.
    arrived = min(t for t, us in moving if us == pytest.approx(2000.0))
    assert arrived - start == pytest.approx(500, abs=FRAME_MS)
    assert bench.read(4, PRESENT, 4, signed=True) == 2560
    assert bench.read(4, 122, 1) == 0


def test_torque_on_between_frames_keeps_the_first_step_within_the_rate_limit():
    cal = Calibration(rate_us_per_s=1000.0)
    bench = make_bench([ChannelSpec(4, calibration=cal)])
    bench.write(4, GOAL, 3072, 4)
    bench.run_ms(FRAME_MS + 7, step=1)  # the frame clock is now mid-frame
    bench.write(4, TORQUE, 1, 1)
    bench.run_ms(3 * FRAME_MS, step=1)
    entries = [e for e in bench.logs[4].entries if e[1] is not None]
    assert len(entries) >= 3
    for (t0, u0), (t1, u1) in zip(entries, entries[1:]):
        assert abs(u1 - u0) <= 1000.0 * (t1 - t0) / 1000.0 + 1e-9


def test_sync_write_and_sync_read_cover_only_our_channels():
    bench = make_bench()
    for dxl_id in (4, 5):
        bench.write(dxl_id, TORQUE, 1, 1)
    # ID 9 is someone else's servo on the same bus.
    assert bench.send(sync_write([(4, 2300), (9, 100), (5, 2200)])) == []
    bench.run_ms(2000)
    replies = bench.send(sync_read([4, 5]))
    assert [r.id for r in replies] == [4, 5]
    positions = [p.le_value(r.data, 6, 4, True) for r in replies]
    assert positions == [2300, 2200]
    # Channel 5 runs backwards: above-centre ticks give shorter pulses.
    assert bench.logs[4].pulse_us > 1500.0 > bench.logs[5].pulse_us


def test_goal_outside_the_position_limits_is_a_range_error_and_changes_nothing():
    bench = make_bench()
    bench.write(4, TORQUE, 1, 1)
    (reply,) = bench.write(4, GOAL, 3073, 4)
    assert reply.error == p.ERR_DATA_RANGE
    assert bench.read(4, GOAL, 4) == 2048
    bench.write(4, TORQUE, 0, 1)
    assert bench.write(4, 48, 2500, 4)[0].error == 0  # tighter max limit
    bench.write(4, TORQUE, 1, 1)
    assert bench.write(4, GOAL, 2501, 4)[0].error == p.ERR_DATA_RANGE
    assert bench.write(4, GOAL, 2500, 4)[0].error == 0


def test_eeprom_is_locked_with_torque_on_and_limits_must_stay_ordered():
    bench = make_bench()
    bench.write(4, TORQUE, 1, 1)
    assert bench.write(4, 52, 1500, 4)[0].error == p.ERR_ACCESS
    bench.write(4, TORQUE, 0, 1)
    assert bench.write(4, 52, 1000, 4)[0].error == p.ERR_DATA_RANGE  # below what pulses reach
    assert bench.write(4, 52, 3000, 4)[0].error == 0
    assert bench.write(4, 48, 2900, 4)[0].error == p.ERR_DATA_RANGE  # max below min
    assert bench.read(4, 48, 4) == 3072
    assert bench.write(4, 11, 1, 1)[0].error == p.ERR_DATA_RANGE  # position mode only


@pytest.mark.parametrize("ticks", [0, 1, 1023, 3073, 4095, -5, 2**31 - 1])
def test_no_write_can_push_a_pulse_outside_the_calibration(ticks):
    cal = Calibration(min_us=800, max_us=2200, range_deg=120.0)
    bench = make_bench([ChannelSpec(4, calibration=cal)])
    bench.write(4, TORQUE, 1, 1)
    bench.write(4, GOAL, ticks, 4)
    bench.send(sync_write([(4, ticks)]))
    bench.run_ms(2000)
    pulses = [us for _, us in bench.logs[4].entries if us is not None]
    assert pulses and min(pulses) >= 800 and max(pulses) <= 2200


def test_bad_packets_get_what_a_real_servo_gives():
    bench = make_bench()
    good = p.build_packet(4, p.INST_PING)
    corrupt = good[:-1] + bytes([good[-1] ^ 0xFF])
    assert bench.send(corrupt) == []  # bad CRC: ignored
    assert bench.node.parser.crc_errors == 1
    (reply,) = bench.ask(4, 0x77)
    assert reply.error == p.ERR_INSTRUCTION
    (reply,) = bench.ask(4, p.INST_WRITE, p.le_bytes(0, 2) + b"\x01\x00")
    assert reply.error == p.ERR_ACCESS  # model number is read-only
    (reply,) = bench.ask(4, p.INST_WRITE, p.le_bytes(40, 2) + b"\x01")
    assert reply.error == p.ERR_ACCESS  # a reserved byte: no field there
    (reply,) = bench.ask(4, p.INST_READ, p.le_bytes(140, 2) + p.le_bytes(10, 2))
    assert reply.error == p.ERR_ACCESS  # past the end of the table


def test_a_truncated_packet_does_not_wedge_the_parser():
    bench = make_bench()
    assert bench.send(p.build_packet(4, p.INST_PING)[:6]) == []
    bench.run_ms(50)  # the line goes quiet: the partial packet expires
    (reply,) = bench.ask(5, p.INST_PING)
    assert reply.id == 5
    assert bench.node.parser.pending == 0


def test_id_change_moves_the_channel_and_refuses_a_sibling_id():
    bench = make_bench()
    assert bench.write(4, 7, 5, 1)[0].error == p.ERR_DATA_RANGE
    (reply,) = bench.write(4, 7, 12, 1)
    assert (reply.id, reply.error) == (4, 0)  # answered under the old ID
    assert bench.ask(4, p.INST_PING) == []
    assert [r.id for r in bench.ask(12, p.INST_PING)] == [12]


def test_baud_rate_is_node_wide_and_switches_after_the_reply():
    bench = make_bench()
    (reply,) = bench.write(4, 8, 1, 1)  # 57600
    assert reply.error == 0
    assert bench.uart.baudrate == 57600  # set once the reply had gone out
    assert bench.read(5, 8, 1) == 1
    assert bench.write(5, 8, 7, 1)[0].error == p.ERR_DATA_RANGE


def test_reboot_releases_the_pulses_and_returns_the_goal_to_neutral():
    bench = make_bench()
    bench.write(4, TORQUE, 1, 1)
    bench.write(4, GOAL, 2600, 4)
    bench.run_ms(200)
    (reply,) = bench.ask(4, p.INST_REBOOT)
    assert reply.error == 0
    assert bench.logs[4].pulse_us is None
    assert bench.read(4, TORQUE, 1) == 0
    assert bench.read(4, GOAL, 4) == 2048
    # Torque on again starts from where the horn was left, not from the neutral goal.
    present = bench.read(4, PRESENT, 4, signed=True)
    bench.write(4, TORQUE, 1, 1)
    assert bench.logs[4].pulse_us == pytest.approx(Calibration().us_from_ticks(present), abs=1)


def test_profile_velocity_slows_the_pulse_like_on_an_x_series():
    bench = make_bench([ChannelSpec(4, calibration=Calibration(rate_us_per_s=4000.0))])
    bench.write(4, TORQUE, 1, 1)
    units = 32  # 32 * 0.229 rev/min = 500.3 ticks/s = 488.6 us/s on the default map
    assert bench.write(4, 112, units, 4)[0].error == 0
    bench.write(4, GOAL, 2560, 4)
    start = bench.logs[4].pulse_us
    bench.run_ms(500)
    expected = units * node_table.VELOCITY_UNIT_TICKS_PER_S * Calibration().us_per_tick
    assert bench.logs[4].pulse_us - start == pytest.approx(expected * 0.5, rel=0.05)
    limit = bench.read(4, 44, 4)
    assert bench.write(4, 112, limit + 1, 4)[0].error == p.ERR_DATA_RANGE


def test_status_return_level_zero_silences_everything_but_ping():
    bench = make_bench()
    bench.write(4, 68, 0, 1)
    assert bench.read(5, 68, 1) == 2  # per channel, as per servo
    assert bench.write(4, GOAL, 2100, 4) == []
    assert bench.ask(4, p.INST_READ, p.le_bytes(GOAL, 2) + p.le_bytes(4, 2)) == []
    assert [r.id for r in bench.ask(4, p.INST_PING)] == [4]


def test_a_reply_waits_for_the_foreign_servo_listed_before_it():
    bench = make_bench()
    bench.uart.inject(sync_read([4, 1, 5]))  # ID 1 is an X-series servo on the same bus
    bench.node.poll(bench.uart)
    first = p.Parser().feed(bench.uart.take())
    assert [r.id for r in first] == [4]  # 5 must wait for 1's status packet
    bench.uart.inject(p.build_status(1, 0, bytes(10)))  # servo 1 answers
    bench.node.poll(bench.uart)
    assert [r.id for r in p.Parser().feed(bench.uart.take())] == [5]
    # If the servo before us never answers, we answer after a short timeout anyway.
    bench.uart.inject(sync_read([1, 4]))
    bench.node.poll(bench.uart)
    assert bench.uart.take() == b""
    bench.clock.advance_ms(PREDECESSOR_TIMEOUT_MS + 1)
    bench.node.poll(bench.uart)
    assert [r.id for r in p.Parser().feed(bench.uart.take())] == [4]


class MemoryStore:
    def __init__(self):
        self.saved = None
        self.saves = 0

    def load(self):
        return self.saved

    def save(self, data):
        self.saved = data
        self.saves += 1


def test_eeprom_writes_persist_and_restore_on_the_next_boot():
    store = MemoryStore()
    bench = make_bench(store=store)
    bench.write(4, 7, 14, 1)
    bench.write(14, 9, 10, 1)
    assert store.saves == 2
    bench.write(14, GOAL, 2100, 4)  # RAM: not saved
    assert store.saves == 2
    again = make_bench(store=store)
    assert [r.id for r in again.ask(p.BROADCAST_ID, p.INST_PING)] == [5, 14]
    assert again.read(14, 9, 1) == 10
    store.saved = {"channels": [{"id": 5}, {"id": 5}]}
    with pytest.raises(ValueError, match="two channels"):
        make_bench(store=store)


def test_config_errors_name_the_key():
    with pytest.raises(ConfigError, match="watchdog_ms"):
        NodeConfig([ChannelSpec(1)], watchdog_ms=30)
    with pytest.raises(ConfigError, match="ID 3 is used twice"):
        NodeConfig([ChannelSpec(3), ChannelSpec(3)])
    with pytest.raises(ConfigError, match="baud_rate"):
        NodeConfig([ChannelSpec(3)], baud_rate=12345)
    with pytest.raises(ConfigError, match=r"channels\[1\].*'id'"):
        config_from_dict({"channels": [{"id": 1}, {"pin": 3}]})
    with pytest.raises(ConfigError, match=r"channels\[0\].calibration.*max_us"):
        config_from_dict({"channels": [{"id": 1, "calibration": {"max_us": 9000}}]})
    with pytest.raises(ConfigError, match="unknown key 'baud'"):
        config_from_dict({"channels": [{"id": 1}], "baud": 57600})
    config = config_from_dict(
        {"channels": [{"id": 7, "pin": 15}], "watchdog_ms": 200, "baud_rate": 57600}
    )
    assert config.ids == [7] and config.watchdog_units == 10 and config.baud_index == 1


def fast_sync_read(ids, address=126, size=10):
    params = p.le_bytes(address, 2) + p.le_bytes(size, 2) + bytes(ids)
    return p.build_packet(p.BROADCAST_ID, p.INST_FAST_SYNC_READ, params)


def test_fast_sync_read_of_the_nodes_own_channels():
    bench = make_bench()
    bench.write(4, TORQUE, 1, 1)
    bench.write(4, GOAL, 2100, 4)
    bench.clock.advance_ms(2000)
    bench.uart.inject(fast_sync_read([5, 4], address=PRESENT, size=4))
    bench.node.poll(bench.uart)
    (status,) = p.Parser().feed(bench.uart.take())  # one packet for both channels
    assert status.id == p.BROADCAST_ID
    parts = p.split_fast_status(status.params, [4, 4])
    assert [(error, dxl_id) for error, dxl_id, _ in parts] == [(0, 5), (0, 4)]
    assert p.le_value(parts[1][2], 0, 4, True) == bench.read(4, PRESENT, 4) == 2100


def test_fast_read_with_a_foreign_servo_is_left_unanswered():
    # The node's parts would have to follow a foreign servo's inside one packet, its bytes
    # in the node's CRC: it stays silent and counts it, so the client sees a failed read.
    bench = make_bench()
    bench.uart.inject(fast_sync_read([1, 4]))  # ID 1: an X-series servo on the same bus
    bench.node.poll(bench.uart)
    bench.clock.advance_ms(PREDECESSOR_TIMEOUT_MS + 1)
    bench.node.poll(bench.uart)
    assert bench.uart.take() == b""
    assert bench.node.stats()["fast_reads_refused"] == 1
