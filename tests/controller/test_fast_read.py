"""Fast reads in the controller: one FAST_SYNC_READ (FAST_BULK_READ where the models'
Indirect Data addresses differ) of load, velocity, position and temperature through
Indirect Data, with plain sync read as the fallback that finds a missing servo.

Real pty, real dynamixel-sdk, the simulator in this process. The failed-read accounting is
checked by hand on packets built by the device side's own encoder
(``dynamixel.protocol2.build_fast_status``, byte for byte the e-manual's example).
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from controller import control_table as ct
from controller.config import head_from_dict, load_head
from controller.dynamixel import DynamixelBus
from controller.fast_read import fast_outcomes
from dynamixel import protocol2 as p
from sim.faults import ServoFaults
from talkinghead.commands.sim_setup import server_for_head
from talkinghead.session import SIM_LATENCY_MS
from tests.controller.conftest import bus_on_sim

NAMES = ["a", "b", "c"]
IDS = [1, 2, 3]
DATA = [bytes([i] * ct.FAST_STATE_LENGTH) for i in IDS]
PART = ct.FAST_STATE_LENGTH + 4


def _packet(skip: int | None = None) -> bytes:
    """The fast status packet of servos 1..3; ``skip``: that one's part never comes."""
    parts = [
        (sid, None if i == skip else 0, d)
        for i, (sid, d) in enumerate(zip(IDS, DATA, strict=False))
    ]
    return b"".join(x for x in p.build_fast_status(parts) if x is not None)


def test_the_indirect_layout_is_the_state_block_then_the_temperature() -> None:
    pointers = ct.indirect_pointers()
    assert pointers == [*range(126, 136), 146]  # load 126-127, velocity, position, temp 146
    assert ct.FAST_STATE_LENGTH == 11
    assert ct.indirect_data_address("XM430-W350-T") == 224
    assert ct.indirect_data_address("XL330-M288-T") == 208
    assert ct.indirect_data_address("AX-12A") is None


def test_a_whole_packet_parses_and_a_missing_part_is_no_reply() -> None:
    whole = _packet()
    assert len(whole) == 8 + 3 * PART
    for skip in range(3):
        short = _packet(skip)
        assert len(short) == len(whole) - PART
        outcomes = fast_outcomes(NAMES, IDS, short, PART)
        expected = {n: "no_reply" if i == skip else "answered" for i, n in enumerate(NAMES)}
        assert outcomes == expected


def test_the_first_part_lost_with_the_header_is_still_one_no_reply() -> None:
    # The header travels with the first part sent; a fault that drops that piece drops it.
    pieces = p.build_fast_status([(sid, 0, d) for sid, d in zip(IDS, DATA, strict=False)])
    without_first = b"".join(pieces[1:])
    assert fast_outcomes(NAMES, IDS, without_first, PART) == {
        "a": "no_reply",
        "b": "answered",
        "c": "answered",
    }


@pytest.mark.parametrize("index", [0, 9, 8 + PART + 5, 8 + 2 * PART - 1, 8 + 3 * PART - 2])
def test_one_damaged_byte_is_one_corrupt_part(index: int) -> None:
    # Anywhere: the header, a data byte, a part's CRC byte, the final CRC.
    damaged = bytearray(_packet())
    damaged[index] ^= 0x10
    outcomes = fast_outcomes(NAMES, IDS, bytes(damaged), PART)
    part = 0 if index < 8 + PART else (index - 8) // PART
    assert outcomes == {n: "corrupt" if i == part else "answered" for i, n in enumerate(NAMES)}


def test_two_damaged_parts_are_two() -> None:
    damaged = bytearray(_packet())
    damaged[8 + 4] ^= 1  # a's data
    damaged[8 + 2 * PART + 4] ^= 1  # c's data
    assert fast_outcomes(NAMES, IDS, bytes(damaged), PART) == {
        "a": "corrupt",
        "b": "answered",
        "c": "corrupt",
    }


def test_a_damaged_id_beside_another_damaged_part_is_two() -> None:
    # Every part's bytes came, so each is where it belongs: the running CRCs tell which
    # are damaged, an ID byte hit among them (it once counted c answered, the ID's part
    # taking the one damage the read was thought to hold).
    damaged = bytearray(_packet())
    damaged[8 + PART + 1] ^= 1  # b's ID
    damaged[8 + 2 * PART + 4] ^= 1  # c's data
    assert fast_outcomes(NAMES, IDS, bytes(damaged), PART) == {
        "a": "answered",
        "b": "corrupt",
        "c": "corrupt",
    }


def test_a_damaged_crc_beside_a_damaged_id_is_two() -> None:
    # b's CRC byte and c's ID byte: every byte is there, so each part's own running CRC
    # judges it (the ID byte of c alone would make it look like a missing part).
    damaged = bytearray(_packet())
    damaged[8 + 2 * PART - 1] ^= 2  # b's CRC, high byte
    damaged[8 + 2 * PART + 1] ^= 8  # c's ID
    assert fast_outcomes(NAMES, IDS, bytes(damaged), PART) == {
        "a": "answered",
        "b": "corrupt",
        "c": "corrupt",
    }


def test_nothing_at_all_is_no_reply_for_everyone() -> None:
    assert fast_outcomes(NAMES, IDS, b"", PART) == dict.fromkeys(NAMES, "no_reply")


def _xl330_head() -> object:
    servos = [
        {"name": n, "id": i, "model": "XL330-M288-T", "neutral": 2048, "min": 1900}
        | {"max": 2300, "map": {"jaw_rotation": 1.0}}
        for n, i in zip(NAMES, IDS, strict=False)
    ]
    return head_from_dict({"bus": {"port": "sim"}, "servos": servos})


@pytest.fixture
def default_bus() -> Iterator[tuple[DynamixelBus, object]]:
    with bus_on_sim(load_head()) as served:
        yield served


def test_the_default_head_reads_by_fast_bulk_read_with_temperature(
    default_bus: tuple[DynamixelBus, object],
) -> None:
    bus, server = default_bus
    bus.connect()
    # XM430 (Indirect Data at 224) and XL330s (208) on one bus: one address does not fit all.
    assert bus.read_mode == "fast_bulk_read"
    jaw = server.servos[1]  # type: ignore[attr-defined]
    jaw.motor.temperature = 41.0
    states = bus.read_states()
    assert set(states) == set(bus.head.names)
    assert states["jaw"].temperature == 41.0 and states["lower_lip"].temperature == 25.0
    assert states["jaw"].position == jaw.position
    stats = server.stop()  # type: ignore[attr-defined]
    assert stats["instructions"]["fast_bulk_read"] == 1
    assert stats["instructions"].get("sync_read", 0) == 0


def test_one_model_reads_by_fast_sync_read() -> None:
    head = _xl330_head()
    server = server_for_head(head)  # type: ignore[arg-type]
    path = server.start()
    try:
        bus = DynamixelBus(head.with_bus(port=path, latency_timer_ms=SIM_LATENCY_MS))  # type: ignore[attr-defined]
        bus.connect()
        assert bus.read_mode == "fast_sync_read"
        states = bus.read_states()
        assert [states[n].position for n in NAMES] == [2048.0] * 3
        bus.fast_read_enabled = False  # the benchmark's baseline
        assert bus.read_mode == "sync_read" and bus.read_states()["a"].temperature is None
        bus.close()
    finally:
        stats = server.stop()
    assert stats["instructions"]["fast_sync_read"] == 1 and stats["instructions"]["sync_read"] == 1


def test_a_silent_servo_fails_the_fast_read_and_sync_read_finds_it() -> None:
    head = load_head()
    server = server_for_head(head)
    path = server.start()
    try:
        bus = DynamixelBus(
            head.with_bus(port=path, latency_timer_ms=SIM_LATENCY_MS, rejoin_interval_s=0)
        )
        bus.connect()
        lip = server.servos[3]
        with lip.lock:  # upper_lip dies now, after its setup
            lip.set_faults(ServoFaults(stop_after=lip.packets))
        for _ in range(5):
            states = bus.read_states()
        assert bus.lost == ("upper_lip",)
        assert set(states) == set(head.names) - {"upper_lip"}
        assert bus.read_mode == "fast_bulk_read"  # the rest go on reading fast
        ledger = bus.faults.replies
        bus.close(torque_off=False)
    finally:
        stats = server.stop()
    assert stats["instructions"]["sync_read"] >= 3  # each failed fast read fell back
    # Every reply the dead servo owed counts once on both sides, its fast-read parts too.
    silenced = stats["servos"]["3"]["faults"]["silenced"]
    assert ledger.outcomes["upper_lip"]["no_reply"] == silenced
    for servo in stats["servos"].values():
        assert sum(ledger.outcomes[servo["name"]].values()) == servo["replies_expected"]
