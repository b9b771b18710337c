"""The player's deadline loop on a fake clock (see fakes.py): exact timings, skips, jitter."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from controller.config import load_head
from controller.mapping import ServoMap
from controller.player import GAP_PERIODS, Player, Recording
from controller.safety import SafetyLimiter
from controller.timeline import Timeline
from synthesis.types import Trajectory
from tests.controller.fakes import FakeClock, RecordingBus

HEAD = load_head()
PERIOD = HEAD.bus.period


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


def _stalling(at_frame: int, seconds: float, push: float = 0.0) -> tuple[Player, Timeline, Any]:
    """A player on a 6 s timeline whose jaw opens fully from 0.3 s to 0.5 s, and whose
    machine stalls for ``seconds`` after frame ``at_frame`` (the fake clock jumps, as after
    ``kill -STOP``/``-CONT``); meanwhile the jaw's horn is pushed ``push`` ticks."""
    tl = Timeline()
    t = np.arange(0.0, 6.0 + 1e-9, 0.01)
    vals = np.zeros((t.size, 4))
    vals[:, 3] = np.clip((t - 0.3) / 0.2, 0.0, 1.0)
    tl.append(Trajectory(t, vals))
    tl.close()
    clock = FakeClock()
    bus = RecordingBus(HEAD.names, clock, work=0.001)
    lim = SafetyLimiter(HEAD.servos)
    lim.reset()
    frames = {"n": 0}

    def on_frame(_params: np.ndarray, _measured: np.ndarray) -> None:
        frames["n"] += 1
        if frames["n"] == at_frame:
            clock.now += seconds
            bus.position["jaw"] += push

    player = Player(
        HEAD, bus, ServoMap(HEAD.servos), lim, clock=clock, sleep=clock.sleep, on_frame=on_frame
    )
    return player, tl, bus


def test_a_frame_after_a_gap_restarts_the_limiter_from_the_measured_positions() -> None:
    # The machine stalls 3 s at t = 0.4 s, the jaw half way up its 0.2 s opening (so it is
    # moving at its limit) and its horn pushed 7 ticks meanwhile. Without the restart the
    # limiter would allow 3 s of motion (9,000 ticks) in one step: the jaw would jump to its
    # max. With it, the frame after the gap starts from the measured position at rest: one
    # frame's acceleration from there, amax T^2 = 1e5 * 0.02^2 = 40 ticks at most.
    player, tl, bus = _stalling(at_frame=21, seconds=3.0, push=7.0)
    rec = player.play(tl, 100.0)
    jaw = rec.array("goals")[:, 0]
    times = rec.array("times")
    after = int(np.flatnonzero(np.diff(times) > 1.0)[0]) + 1
    before_goal = jaw[after - 1]
    assert 2048 < before_goal < 2560  # mid-move when it stalled
    measured = before_goal + 7.0
    cfg = HEAD.servo("jaw")
    step = cfg.acceleration_limit * PERIOD * PERIOD
    assert abs(jaw[after] - measured) <= step + 1e-9, (jaw[after], measured)
    assert abs(jaw[after] - before_goal) <= cfg.velocity_limit * PERIOD  # one frame's bound
    # the gap is in the recording and the fault log, once
    assert len(rec.gaps) == 1 and rec.gaps[0]["seconds"] >= 3.0
    assert np.isclose(rec.gaps[0]["t"], times[after])
    events = [e for e in bus.faults.events if e["kind"] == "gap"]
    assert len(events) == 1 and "restarted" in str(events[0]["message"])
    assert bus.faults.counts["gap"] == 1
    # after it, the jaw still gets where the timeline goes, through the limiter
    assert jaw[-1] == cfg.max


def test_a_servo_stopped_short_during_a_gap_gets_no_jump_either() -> None:
    # Its Bus Watchdog stopped the jaw 150 ticks short of its goal during the stall (or a
    # hand moved it): restarting exactly from there would put the first goal after the gap
    # ~110 ticks from the last one sent. The restart goes as far toward the measured
    # position as keeps that first goal within one frame's bound of the last goal.
    player, tl, _ = _stalling(at_frame=21, seconds=3.0, push=-150.0)
    rec = player.play(tl, 100.0)
    jaw = rec.array("goals")[:, 0]
    times = rec.array("times")
    after = int(np.flatnonzero(np.diff(times) > 1.0)[0]) + 1
    cfg = HEAD.servo("jaw")
    bound = cfg.velocity_limit * PERIOD
    assert abs(jaw[after] - jaw[after - 1]) <= bound
    # and from as near where the servo is (below) as that allows: from the last goal less
    # (bound - step), at rest, one frame from rest moves at most step = amax T^2 up.
    step = cfg.acceleration_limit * PERIOD * PERIOD
    assert jaw[after] <= jaw[after - 1] - (bound - step) + step


@pytest.mark.parametrize(
    ("stall", "skipped", "gap"), [(0.07, 2, False), (0.09, 3, False), (0.11, 4, True)]
)
def test_a_few_frames_skipped_are_no_gap(stall: float, skipped: int, gap: bool) -> None:
    # A frame or three skipped is the loaded machine's everyday: the limiter gets the frames'
    # real time (a path at the limits costs nothing), no restart, no event. By hand: frame
    # 0.40 s ends at 0.401 + stall; the next frame sent is the first whose slot is not over,
    # (0.401 + stall) // 0.02 * 0.02, after ``skipped`` skipped; more than GAP_PERIODS (4)
    # periods after the last one sent is a gap.
    player, tl, bus = _stalling(at_frame=21, seconds=stall)
    rec = player.play(tl, 100.0)
    assert rec.skipped == skipped
    assert (len(rec.gaps) == 1) is gap and ("gap" in bus.faults.counts) is gap
    assert gap == (skipped + 1 > GAP_PERIODS)  # the table above follows the constant


def test_the_move_to_neutral_gets_there_even_if_the_ramp_failed(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # The planned ramp raises rather than hand back a path that does not arrive (it never
    # does: test_ramp.py proves it). Were it ever to, the exit's move to neutral must still
    # happen, through the limiter alone.
    from controller import player as player_module
    from controller.goalplan import GoalPlan

    def broken(*args: object) -> np.ndarray:
        raise RuntimeError("ramp did not converge (test)")

    monkeypatch.setattr(player_module, "ramp", broken)
    clock = FakeClock()
    start = {n: 2300 if n == "jaw" else 2048 for n in HEAD.names}
    bus = RecordingBus(HEAD.names, clock, work=0.001, start=start)
    lim = SafetyLimiter(HEAD.servos)
    lim.reset([start[n] for n in HEAD.names])
    player = Player(
        HEAD,
        bus,
        ServoMap(HEAD.servos),
        lim,
        clock=clock,
        sleep=clock.sleep,
        plan=GoalPlan(HEAD, ServoMap(HEAD.servos)),
    )
    assert player.move_to(lim.neutral.astype(float)) is True
    assert bus.position["jaw"] == HEAD.servo("jaw").neutral
