"""The transport-free bus: wire timing, reply order, faults and their counts, robustness."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dynamixel import protocol2 as p
from sim.bus import SimBus, wire_seconds
from sim.clock import SimClock
from sim.faults import BusFaults, FaultConfig, ServoFaults
from sim.servo import SimServo


def make_bus(n: int = 3, **kw: object) -> tuple[SimBus, SimClock]:
    clock = SimClock()
    servos = [SimServo(i, "XL330", clock=clock) for i in range(1, n + 1)]
    bus = SimBus(servos, clock=clock, **kw)  # type: ignore[arg-type]
    bus.start()
    return bus, clock


def sync_read(ids: list[int]) -> bytes:
    return p.build_packet(p.BROADCAST_ID, p.INST_SYNC_READ, b"\x84\x00\x04\x00" + bytes(ids))


def test_wire_timing_matches_the_closed_form() -> None:
    bus, _ = make_bus(3, wire_timing=True, baudrate=1_000_000)
    for servo in bus.servos.values():
        servo.write_field("return_delay_time", 10)  # 20 us
    request = sync_read([3, 1, 2])
    out = bus.receive(request, now=1.0)
    bit = 10 / 1_000_000
    reply = 11 + 4  # status packet with 4 data bytes
    first = 1.0 + len(request) * bit + 20e-6 + reply * bit
    expected = [first + k * (20e-6 + reply * bit) for k in range(3)]
    assert [o.at for o in out] == pytest.approx(expected, abs=1e-12)
    assert [o.servo_id for o in out] == [3, 1, 2]
    assert wire_seconds(100, 1_000_000) == pytest.approx(0.001)


def test_the_line_stays_busy_between_instructions() -> None:
    bus, _ = make_bus(1, wire_timing=True, baudrate=57600)
    bus.servos[1].table.set("baud_rate", 1)  # 57600 on both ends
    ping = p.build_packet(1, p.INST_PING)
    first = bus.receive(ping, now=0.0)[0].at
    second = bus.receive(ping, now=0.0)[0].at  # sent at once: queues behind the first
    per = wire_seconds(len(ping), 57600) + 500e-6 + wire_seconds(14, 57600)
    assert first == pytest.approx(per)
    assert second == pytest.approx(2 * per)


def test_without_wire_timing_replies_are_immediate() -> None:
    bus, _ = make_bus(3)
    out = bus.receive(sync_read([1, 2, 3]), now=5.0)
    assert [o.at for o in out] == [5.0, 5.0, 5.0]


def test_jitter_delays_but_never_reorders() -> None:
    bus, _ = make_bus(6, faults=FaultConfig(BusFaults(jitter_ms=5.0)), seed=3)
    for _ in range(50):
        out = bus.receive(sync_read([1, 2, 3, 4, 5, 6]), now=0.0)
        times = [o.at for o in out]
        assert times == sorted(times)
        assert all(0.0 <= t <= 0.005 * 6 for t in times)
    assert bus.stats()["faults"]["jitter"] == 300


def test_drop_fraction_and_exact_counts() -> None:
    bus, _ = make_bus(1, faults=FaultConfig(BusFaults(drop=0.1)), seed=7)
    ping = p.build_packet(1, p.INST_PING)
    answered = sum(len(bus.receive(ping)) for _ in range(2000))
    stats = bus.stats()
    assert answered + stats["faults"]["drop"] == 2000
    assert stats["replies_sent"] == answered
    assert 0.08 < stats["faults"]["drop"] / 2000 < 0.12


def test_corrupted_replies_fail_their_crc() -> None:
    bus, _ = make_bus(1, faults=FaultConfig(BusFaults(corrupt=0.3)), seed=1)
    ping = p.build_packet(1, p.INST_PING)
    good = 0
    for _ in range(500):
        for out in bus.receive(ping):
            good += len(p.Parser().feed(out.data))
    assert good + bus.stats()["faults"]["corrupt"] == 500


def test_per_servo_faults_only_hit_that_servo() -> None:
    faults = FaultConfig(servos={2: ServoFaults(drop=1.0)})
    bus, _ = make_bus(3, faults=faults)
    out = bus.receive(sync_read([1, 2, 3]))
    assert [o.servo_id for o in out] == [1, 3]
    stats = bus.stats()
    assert stats["servos"]["2"]["faults"] == {"drop": 1, "corrupt": 0, "jitter": 0, "silenced": 0}
    assert stats["faults"]["drop"] == 1


def test_same_seed_same_faults() -> None:
    def run(seed: int) -> list[int]:
        bus, _ = make_bus(1, faults=FaultConfig(BusFaults(drop=0.5)), seed=seed)
        ping = p.build_packet(1, p.INST_PING)
        return [len(bus.receive(ping)) for _ in range(64)]

    assert run(11) == run(11)
    assert run(11) != run(12)


def test_stop_after_silences_the_servo() -> None:
    bus, _ = make_bus(2, faults=FaultConfig(servos={1: ServoFaults(stop_after=5)}))
    ping = p.build_packet(1, p.INST_PING)
    answers = [len(bus.receive(ping)) for _ in range(8)]
    assert answers == [1] * 5 + [0] * 3
    write = p.build_packet(1, p.INST_WRITE, b"\x41\x00\x01")
    bus.receive(write)
    assert bus.servos[1].table.get("led") == 0  # dead: it does not act either
    assert len(bus.receive(p.build_packet(2, p.INST_PING))) == 1
    assert bus.stats()["faults"]["silenced"] == 4


def test_a_silent_window_silences_the_servo_then_it_answers_again() -> None:
    faults = FaultConfig(servos={1: ServoFaults(silent_at=1.0, silent_for=2.0)})
    bus, clock = make_bus(2, faults=faults)
    ping = p.build_packet(1, p.INST_PING)
    write = p.build_packet(1, p.INST_WRITE, b"\x41\x00\x01")  # LED on: a status is owed
    answers = []
    for step in range(8):  # t = 0, 0.5, ... 3.5 s
        answers.append(len(bus.receive(ping, now=clock.now())))
        if step == 3:  # t = 1.5 s, inside the window: it does not act either
            bus.receive(write, now=clock.now())
            assert bus.servos[1].table.get("led") == 0
        clock.advance(0.5)
    assert answers == [1, 1, 0, 0, 0, 0, 1, 1]  # silent for [1.0, 3.0)
    assert len(bus.receive(p.build_packet(2, p.INST_PING))) == 1  # the other one never was
    assert bus.stats()["faults"]["silenced"] == 4 + 1  # four pings and the write's status


def test_unplug_is_due_at_its_time_and_counted_once() -> None:
    bus, clock = make_bus(1, faults=FaultConfig(BusFaults(unplug_at=2.0)))
    assert not bus.unplug_due(clock.now() + 1.9)
    assert bus.unplug_due(clock.now() + 2.0)
    assert bus.unplug_due(clock.now() + 3.0)
    assert bus.stats()["faults"]["unplug"] == 1


def test_partial_packet_expires_when_the_line_is_idle() -> None:
    bus, _ = make_bus(1)
    truncated = p.build_packet(1, p.INST_WRITE, bytes(20))[:10]
    ping = p.build_packet(1, p.INST_PING)
    assert bus.receive(truncated + ping, now=0.0) == []
    assert bus.poll(now=0.001) == []  # not idle long enough yet
    out = bus.poll(now=0.010)
    assert len(out) == 1 and p.Parser().feed(out[0].data)[0].data[:2] == b"\xb0\x04"
    assert bus.stats()["parser"]["expired"] >= 1


def test_servo_hears_only_its_baud_rate() -> None:
    bus, _ = make_bus(1, baudrate=1_000_000)
    ping = p.build_packet(1, p.INST_PING)
    assert len(bus.receive(ping, line_baudrate=57600)) == 0
    assert len(bus.receive(ping, line_baudrate=1_000_000)) == 1
    # writing Baud Rate(8) = 1 (57600) moves the servo to the other rate, as on hardware
    bus.receive(p.build_packet(1, p.INST_WRITE, b"\x08\x00\x01"))
    assert len(bus.receive(ping, line_baudrate=1_000_000)) == 0
    assert len(bus.receive(ping, line_baudrate=57600)) == 1
    assert bus.stats()["servos"]["1"]["ignored"] == 2


def test_stats_shape() -> None:
    bus, _ = make_bus(2)
    bus.receive(p.build_packet(1, p.INST_PING) + p.build_packet(2, 0x77))
    stats = bus.stats()
    assert stats["packets_received"] == 2
    assert stats["instructions"] == {"ping": 1, "unknown": 1}
    assert stats["status_errors"] == {"instruction": 1}
    assert set(stats["faults"]) >= {"drop", "corrupt", "jitter", "silenced", "stall", "unplug"}
    assert stats["servos"]["1"]["model"] == "XL330-M288-T"


_instruction = st.sampled_from(
    [0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x08, 0x10, 0x55, 0x82, 0x83, 0x8A, 0x92, 0x93, 0x77]
)


@settings(max_examples=400, deadline=None)
@given(
    st.lists(
        st.tuples(st.sampled_from([1, 2, 3, 9, 0xFE]), _instruction, st.binary(max_size=40)),
        max_size=12,
    )
)
def test_random_instructions_never_crash_the_bus(packets: list[tuple[int, int, bytes]]) -> None:
    bus, clock = make_bus(3)
    for dxl_id, inst, params in packets:
        for out in bus.receive(p.build_packet(dxl_id, inst, params)):
            (reply,) = p.Parser().feed(out.data)
            assert reply.is_status
        clock.advance(0.01)
    bus.stats()


@settings(max_examples=200, deadline=None)
@given(st.lists(st.binary(max_size=64), max_size=20))
def test_random_bytes_never_crash_the_bus(chunks: list[bytes]) -> None:
    bus, clock = make_bus(2)
    for chunk in chunks:
        bus.receive(chunk)
        clock.advance(0.01)
        bus.poll()
    assert bus.parser.pending <= 7 + p.MAX_PACKET_LENGTH


def sync_write(ids: list[int], goal: int) -> bytes:
    params = b"\x74\x00\x04\x00" + b"".join(bytes([i]) + p.le_bytes(goal, 4) for i in ids)
    return p.build_packet(p.BROADCAST_ID, p.INST_SYNC_WRITE, params)


def test_silence_counts_only_replies_that_were_owed() -> None:
    # Servo 2 dies after 1 packet. A controller's frame is a sync write (no reply owed) and
    # a sync read (one owed): only the read's missing reply is a fault the client sees.
    # Counting every swallowed packet made the sim report twice the client's timeouts.
    bus, _ = make_bus(3, faults=FaultConfig(servos={2: ServoFaults(stop_after=1)}))
    bus.receive(p.build_packet(2, p.INST_PING))
    frames = 10
    client_timeouts = 0
    for k in range(frames):
        assert bus.receive(sync_write([1, 2, 3], 2000 + k)) == []
        answered = {o.servo_id for o in bus.receive(sync_read([1, 2, 3]))}
        client_timeouts += 2 not in answered
    servo = bus.stats()["servos"]["2"]
    assert servo["faults"]["silenced"] == client_timeouts == frames
    assert servo["packets"] == 1 + 2 * frames  # every packet it heard, owed a reply or not
    assert servo["replies_expected"] == frames + 1 == servo["replies"] + frames


@pytest.mark.parametrize("kind", ["drop", "corrupt"])
def test_per_servo_counts_reconcile_with_what_the_client_decodes(kind: str) -> None:
    faults = FaultConfig(BusFaults(**{kind: 0.3}), {3: ServoFaults(stop_after=40)})
    bus, _ = make_bus(3, faults=faults, seed=11)
    decoded = {1: 0, 2: 0, 3: 0}
    for _ in range(100):
        # each reply decoded on its own: a corrupted length may also swallow the next
        # reply in a shared stream (one fault, two failures: the client's to tell apart)
        for out in bus.receive(sync_read([1, 2, 3])):
            for packet in p.Parser().feed(out.data):
                decoded[packet.id] += 1
    stats = bus.stats()
    for dxl_id, servo in stats["servos"].items():
        f = servo["faults"]
        assert set(f) >= {"drop", "corrupt", "jitter", "silenced"}  # every kind, 0 or not
        assert servo["replies_expected"] == 100
        assert servo["replies_expected"] == servo["replies"] + f["drop"] + f["silenced"]
        # what the client could decode = what was owed minus every reply fault
        assert decoded[int(dxl_id)] == 100 - f["drop"] - f["corrupt"] - f["silenced"]
    assert stats["servos"]["3"]["faults"]["silenced"] == 100 - 40
    assert stats["replies_expected"] == 300
