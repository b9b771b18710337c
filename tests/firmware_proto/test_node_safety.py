"""Safety as a property: whatever bytes arrive and whenever, no pulse leaves its channel's
calibrated range, no step beats the rate limit, and the node never crashes or wedges.

Hypothesis drives the node (on the simulated clock) with random mixes of well-formed writes
to any address with any value, sync writes, reboots, factory resets, corrupted packets and
raw garbage, with random pauses in between. The pulse log is then checked against the
calibration; finally a clean ping must still be answered.
"""

from __future__ import annotations

import itertools

from hypothesis import example, given, settings
from hypothesis import strategies as st

from dynamixel import protocol2 as p
from firmware_proto.calibration import Calibration
from firmware_proto.config import ChannelSpec, NodeConfig
from firmware_proto.simnode import SimNode

CALS = {
    4: Calibration(min_us=900, max_us=2100, range_deg=120.0, rate_us_per_s=800.0),
    5: Calibration(min_us=500, max_us=2500, direction=-1, rate_us_per_s=3000.0),
}

values = st.integers(min_value=-(2**31), max_value=2**32 - 1)
ticks = st.one_of(st.integers(0, 4095), st.integers(900, 3200))  # mostly accepted goals
ids = st.sampled_from([4, 5, 9, p.BROADCAST_ID])
sizes = st.sampled_from([1, 2, 4])


def _write(dxl_id: int, address: int, value: int, size: int) -> bytes:
    return p.build_packet(dxl_id, p.INST_WRITE, p.le_bytes(address, 2) + p.le_bytes(value, size))


def _sync_write(value_a: int, value_b: int) -> bytes:
    params = p.le_bytes(116, 2) + p.le_bytes(4, 2)
    params += bytes([4]) + p.le_bytes(value_a, 4) + bytes([5]) + p.le_bytes(value_b, 4)
    return p.build_packet(p.BROADCAST_ID, p.INST_SYNC_WRITE, params)


def _corrupt(packet: bytes, index: int) -> bytes:
    i = index % len(packet)
    return packet[:i] + bytes([packet[i] ^ 0x5A]) + packet[i + 1 :]


events = st.one_of(
    st.builds(_write, ids, st.integers(0, 150), values, sizes),
    st.builds(_write, ids, st.just(116), ticks, st.just(4)),  # goals, often
    st.builds(_write, ids, st.just(116), values, st.just(4)),
    st.builds(_write, ids, st.just(64), st.integers(0, 1), st.just(1)),  # torque
    st.builds(_sync_write, values, values),
    st.builds(_sync_write, ticks, ticks),
    st.builds(_write, ids, st.sampled_from([108, 112]), st.integers(0, 400), st.just(4)),
    st.builds(lambda i: p.build_packet(i, p.INST_REBOOT), ids),
    st.builds(lambda i: p.build_packet(i, p.INST_FACTORY_RESET, b"\x02"), ids),
    st.builds(_corrupt, st.builds(_sync_write, values, values), st.integers(0, 100)),
    st.binary(max_size=40),
    st.integers(1, 120),  # a pause, in ms
)


@settings(max_examples=150, deadline=None)
@given(st.lists(events, max_size=60))
# A bogus header announcing 256 bytes swallows the next packet until the line goes quiet.
@example([b"\xff\xff\xfd\x00\x00\x00\x01", p.build_packet(4, p.INST_REBOOT)])
def test_no_input_breaks_the_calibrated_range_or_the_rate_limit(script: list[object]) -> None:
    config = NodeConfig(
        [ChannelSpec(i, calibration=c) for i, c in CALS.items()],
        return_delay_us=0,
        watchdog_ms=100,
    )
    sim = SimNode(config)
    for dxl_id in CALS:
        sim.send(_write(dxl_id, 64, 1, 1))  # torque on, so most scripts move something
    for event in script:
        if isinstance(event, int):
            sim.run_ms(event, step=1)
        else:
            sim.send(event)
        sim.run_ms(3, step=1)
    sim.run_ms(200, step=1)
    for dxl_id, cal in CALS.items():
        entries = sim.logs[dxl_id].entries
        for (t0, u0), (t1, u1) in itertools.pairwise(entries):
            if u1 is None:
                continue
            assert cal.min_us <= u1 <= cal.max_us
            if u0 is not None:
                assert abs(u1 - u0) <= cal.rate_us_per_s * (t1 - t0) / 1000.0 + 1e-6
    # Nothing wedged: whatever came before (IDs may have changed), a broadcast ping is
    # answered by both channels once the line has been quiet.
    sim.run_ms(20, step=1)
    sim.uart.take()  # replies still owed to earlier packets (e.g. one freed by an expiry)
    replies = sim.ask(p.BROADCAST_ID, p.INST_PING)
    assert len(replies) == 2 and all(r.error & 0x7F == 0 for r in replies)
