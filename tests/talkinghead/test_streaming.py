"""Streaming: playback starts with the first sentence while later ones are still coming.

A producer thread stands in for synthesis (it appends prepared sentences with pauses, so the
overlap is certain whatever this machine's speed); ``RecordingBus`` stands in for the serial
bus (fakes.py). The clock is the real monotonic clock."""

from __future__ import annotations

import threading
import time

import numpy as np

from controller.config import load_head
from controller.mapping import ServoMap
from controller.player import Player
from controller.safety import SafetyLimiter
from synthesis.timeline import Timeline
from synthesis.types import Trajectory
from tests.harness.fakes import RecordingBus

HEAD = load_head()


def sentence(value: float, duration: float = 0.3) -> Trajectory:
    return Trajectory(np.array([0.0, duration]), np.tile([0.2, 0.0, 0.0, value], (2, 1)))


def run(pause: float) -> tuple[Timeline, list[float], Player, float]:
    timeline = Timeline()
    readies: list[float] = []
    t0_box: list[float] = []
    started = threading.Event()

    def produce() -> None:
        for i, value in enumerate((0.2, 0.6, 0.9)):
            if i:
                time.sleep(pause)
            now = time.monotonic()
            not_before = now - t0_box[0] + HEAD.bus.period if t0_box else 0.0
            timeline.append(sentence(value), not_before=not_before, ready=now)
            readies.append(now)
            if i == 0:
                started.wait(5.0)
        timeline.close()

    thread = threading.Thread(target=produce)
    thread.start()
    assert timeline.wait_first(5.0)
    limiter = SafetyLimiter(HEAD.servos)
    limiter.reset()
    player = Player(HEAD, RecordingBus(HEAD.names), ServoMap(HEAD.servos), limiter)
    t0 = time.monotonic()
    t0_box.append(t0)
    started.set()
    player.play(timeline, t0)
    thread.join()
    return timeline, readies, player, t0


def test_playback_overlaps_synthesis_of_later_sentences() -> None:
    timeline, readies, player, _t0 = run(pause=0.1)
    rec = player.recording
    assert rec.first_frame_clock is not None
    assert rec.first_frame_clock < readies[1] < readies[2]  # moving before they existed
    assert timeline.gaps == []  # the producer kept ahead: sentences end to end
    assert [s.start for s in timeline.segments] == [0.0, 0.3, 0.6]
    assert abs(rec.times[-1] - 0.9) <= HEAD.bus.period


def test_late_sentence_gets_a_gap_not_a_jump_back_in_time() -> None:
    timeline, readies, player, t0 = run(pause=0.5)  # each sentence ready after the last ended
    segs = timeline.segments
    assert len(timeline.gaps) == 2
    for seg, ready in zip(segs[1:], readies[1:], strict=True):
        assert seg.start >= ready - t0  # never scheduled before it existed
    rec = player.recording
    times = np.asarray(rec.times)
    jaw = rec.array("commanded")[:, 3]
    in_gap = (times > segs[0].end + 0.01) & (times < segs[1].start - 0.01)
    assert in_gap.any()
    np.testing.assert_allclose(jaw[in_gap], 0.2)  # the face holds the last frame
