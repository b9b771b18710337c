"""The player's deadline loop on a fake clock (see fakes.py): exact timings, skips, jitter."""

from __future__ import annotations

import numpy as np

from controller.config import load_head
from controller.mapping import ServoMap
from controller.player import Player, Recording
from controller.safety import SafetyLimiter
from controller.timeline import Timeline
from synthesis.types import Trajectory
from tests.controller.fakes import FakeClock, RecordingBus

HEAD = load_head()


def make(
    duration: float = 1.0, work: float = 0.001
) -> tuple[Player, Timeline, FakeClock, RecordingBus]:
    tl = Timeline()
    t = np.linspace(0, duration, 11)
    vals = np.zeros((11, 4))
    vals[:, 3] = t / duration  # jaw ramps 0 -> 1
    tl.append(Trajectory(t, vals))
    tl.close()
    clock = FakeClock()
    bus = RecordingBus(HEAD.names, clock, work=work)
    lim = SafetyLimiter(HEAD.servos)
    lim.reset()
    return (
        Player(HEAD, bus, ServoMap(HEAD.servos), lim, clock=clock, sleep=clock.sleep),
        tl,
        clock,
        bus,
    )


def test_frames_on_deadlines_cover_the_timeline() -> None:
    player, tl, clock, _bus = make(1.0)
    rec = player.play(tl, clock())
    period = HEAD.bus.period
    assert rec.frames_sent == 51  # t = 0, 0.02, ..., 1.0
    np.testing.assert_allclose(rec.times, np.arange(51) * period, atol=1e-12)
    # sent on the deadline (the fake clock sleeps exactly), never before it
    lateness = np.asarray(rec.sent_at) - np.asarray(rec.times)
    assert np.all(lateness >= -1e-12) and np.all(lateness < 1e-3)
    assert rec.skipped == 0 and rec.late == 0 and rec.overruns == 0
    assert rec.jitter_ms()["max"] < 1.0


def test_late_frames_are_skipped_not_queued() -> None:
    player, tl, clock, bus = make(1.0)
    # The 10th frame (due 0.18 s) takes 1 + 50 ms: done at 0.231 s. The slot of 0.20 s is
    # over by then (skipped), the slot of 0.22 s is not: sent at 0.231 s, 11 ms late.
    bus.slow_frames = {10}
    rec = player.play(tl, clock())
    assert rec.overruns == 1
    assert rec.skipped == 1
    assert rec.late == 1
    assert rec.frames_sent == 51 - 1
    assert 0.20 not in np.round(rec.times, 6)
    i = int(np.argmin(np.abs(np.asarray(rec.times) - 0.22)))
    assert np.isclose(rec.sent_at[i], 0.231)
    assert np.isclose(rec.jitter_ms()["max"], 11.0)


def test_lead_time_commands_ahead() -> None:
    player, tl, clock, _bus = make(1.0)
    rec = player.play(tl, clock())
    # The jaw (its lead_time) at frame t sees the trajectory at t + lead; unlimited by the
    # limiter once the ramp (512 ticks/s) runs under the jaw's velocity limit.
    jaw = rec.array("goals")[:, 0]
    lead = HEAD.servo("jaw").lead_time
    assert lead > 0
    expected = 2048 + 512 * np.clip(np.asarray(rec.times) + lead, 0, 1)
    assert np.max(np.abs(jaw[10:40] - expected[10:40])) <= 1.0


def test_an_interrupt_mid_frame_leaves_whole_frames_recorded() -> None:
    # Ctrl-C can land between any two statements; here it lands after a frame was sent
    # and half recorded (its commanded parameters in, its intended ticks not yet).
    import pytest

    from controller.mirror import tracking_report

    player, tl, _clock, _bus = make(1.0)
    real_ticks = player.map.ticks
    calls = {"n": 0}

    def ticks(params: np.ndarray) -> np.ndarray:
        calls["n"] += 1
        if calls["n"] == 6:
            raise KeyboardInterrupt
        return real_ticks(params)

    player.map.ticks = ticks  # type: ignore[method-assign]
    with pytest.raises(KeyboardInterrupt):
        player.play(tl, 100.0)
    rec = player.recording
    lengths = {name: len(getattr(rec, name)) for name in Recording._SERIES}
    assert set(lengths.values()) == {5}, lengths  # frames 0..4 whole, frame 5 dropped
    player.map.ticks = real_ticks  # type: ignore[method-assign]
    assert tracking_report(player.map, rec)["servos"]["jaw"].frames == 5
