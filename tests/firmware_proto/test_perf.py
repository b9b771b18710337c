"""The benchmark workload decodes and answers as it should, and its wire figures are right.

Portable: runs under CPython and, through test_micropython.py, under MicroPython.
"""

import pytest

from firmware_proto import perf


def test_control_frame_bytes_match_the_hand_count():
    frame, packets = perf.control_frame()
    # sync write: 7 header/ID/length + 1 instruction + 4 (address, size) + 6 x (ID + 4) + 2 CRC
    # sync read:  7 + 1 + 4 + 6 IDs + 2;  status: 7 + 1 + 1 error + 10 data + 2, six of them
    assert len(frame) == 44 + 20 + 6 * 21 == 190
    assert packets == 8


def test_wire_limits_at_1_mbps():
    limits = perf.wire_limits(1000000)
    assert limits["frames_per_s"] == pytest.approx(1e6 / 1900)
    assert limits["packets_per_s"] == pytest.approx(8e6 / 1900)
    assert limits["max_packets_per_s"] == pytest.approx(1e6 / 100)  # a 10-byte ping


def test_measure_checks_its_own_decoding():
    result = perf.measure(20)
    assert result["frames"] == 20
    assert result["node_frames_per_s"] > 0 and result["parser_packets_per_s"] > 0
