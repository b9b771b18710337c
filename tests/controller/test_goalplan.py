"""The streaming plan over a timeline, and the player with it (fake clock, perfect servo)."""

from __future__ import annotations

import numpy as np

from controller.config import load_head
from controller.goalplan import GoalPlan, target_servos
from controller.mapping import ServoMap
from controller.player import Player
from controller.safety import SafetyLimiter
from controller.timeline import Timeline
from synthesis.types import Phone, Trajectory, Utterance
from tests.controller.fakes import FakeClock, RecordingBus

HEAD = load_head()
MAP = ServoMap(HEAD.servos)
T = HEAD.bus.period


def fast_jaw(duration: float, hz: float = 3.0, phase: float = 0.0) -> Trajectory:
    """The jaw (and lips with it) opening and closing faster than the servos can follow."""
    t = np.arange(0.0, duration + 1e-9, 0.01)
    values = np.zeros((t.size, 4))
    values[:, 3] = 0.5 - 0.5 * np.cos(2 * np.pi * hz * t + phase)
    values[:, 0] = 0.8 * values[:, 3]
    return Trajectory(t, values)


def sentence(duration: float, phase: float = 0.0) -> tuple[Trajectory, Utterance]:
    """A trajectory with phones: a bilabial at each closed-jaw moment of the cosine."""
    traj = fast_jaw(duration, phase=phase)
    phones = []
    for k in range(int(duration * 3)):
        centre = (k - phase / (2 * np.pi)) / 3.0
        if 0.05 < centre < duration - 0.05:
            phones.append(Phone("m", centre - 0.03, centre + 0.03))
    phones = phones or [Phone("_", 0.0, duration)]
    utt = Utterance("m" * len(phones), "cs", phones, None, 22050, None)
    return traj, utt


def limiter_at_rest() -> SafetyLimiter:
    lim = SafetyLimiter(HEAD.servos)
    lim.reset()
    return lim


def goals_pass(goals: np.ndarray, start: np.ndarray) -> SafetyLimiter:
    lim = SafetyLimiter(HEAD.servos)
    lim.reset(start)
    for g in goals:
        assert np.array_equal(lim.step(g.astype(float), T), g)
    return lim


def test_a_sentence_appended_later_is_planned_continuously() -> None:
    tl = Timeline()
    tl.append(*sentence(1.0))
    plan = GoalPlan(HEAD, MAP)
    start = limiter_at_rest().last.astype(float)
    plan.start(tl, start)
    first = [plan.targets(k, tl) for k in range(plan.first_frame, 10)]  # the player took 10
    before = plan._goals.copy()
    tl.append(*sentence(1.0, phase=1.0))
    plan.extend(tl)
    after = plan._goals
    # What may have been played is untouched; the rest continues it.
    played_rows = 10 - plan.first_frame + plan.guard_frames
    assert np.array_equal(after[:played_rows], before[:played_rows])
    assert np.array_equal(np.array(first), after[: len(first)].astype(float))
    assert after.shape[0] - 1 + plan.first_frame == round(tl.end / T)
    lim = goals_pass(after, start)  # the whole sequence, seams included
    assert sum(lim.counts_by_kind().values()) == 0
    assert len(plan.windows) == 2 and plan.windows[1]["from_s"] < tl.segments[1].start


def test_a_late_sentence_after_a_gap_holds_then_continues() -> None:
    tl = Timeline()
    tl.append(*sentence(0.5))
    plan = GoalPlan(HEAD, MAP)
    start = limiter_at_rest().last.astype(float)
    plan.start(tl, start)
    end_frame = round(tl.end / T)
    for k in range(plan.first_frame, end_frame + 20):  # played 0.4 s past the end
        plan.targets(k, tl)
    tl.append(*sentence(0.5), not_before=(end_frame + 25) * T)  # late: a gap
    plan.extend(tl)
    goals = plan._goals
    rows_end = end_frame - plan.first_frame
    assert np.all(goals[rows_end : rows_end + 20] == goals[rows_end])  # held at rest
    goals_pass(goals, start)


def test_planning_that_outlasts_the_guard_is_spliced_safely(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # The player races 30 frames ahead while a sentence is being solved (a slow machine):
    # the frames it took keep their goals; the new ones are used from the next frame on.
    import controller.goalplan as goalplan

    tl = Timeline()
    tl.append(*sentence(1.0))
    plan = GoalPlan(HEAD, MAP, lookback=0.0)
    plan.start(tl, limiter_at_rest().last.astype(float))
    for k in range(plan.first_frame, 11):
        plan.targets(k, tl)
    solve = goalplan.solve

    def slow_solve(*args, **kwargs):  # type: ignore[no-untyped-def]
        plan._played = 60  # meanwhile the player took frames up to 60 (the plan is from 50)
        return solve(*args, **kwargs)

    monkeypatch.setattr(goalplan, "solve", slow_solve)
    before = plan._goals.copy()
    tl.append(*sentence(1.0, phase=2.0))
    plan.extend(tl)
    assert plan.late_splices == 1
    taken = 60 - plan.first_frame + 1  # rows the player took; the first plan had fewer
    assert np.array_equal(plan._goals[: before.shape[0]], before)
    assert np.all(plan._goals[before.shape[0] : taken] == before[-1])  # held, at rest
    assert plan._goals.shape[0] - 1 + plan.first_frame == round(tl.end / T)
    lim = SafetyLimiter(HEAD.servos)
    assert np.all((plan._goals >= lim.low) & (plan._goals <= lim.high))


def test_the_player_with_a_plan_sends_its_goals_and_clamps_nothing() -> None:
    tl = Timeline()
    traj, utt = sentence(2.0)
    tl.append(traj, utt)
    tl.close()
    clock = FakeClock()
    bus = RecordingBus(HEAD.names, clock, work=0.001)
    lim = limiter_at_rest()
    plan = GoalPlan(HEAD, MAP)
    player = Player(HEAD, bus, MAP, lim, clock=clock, sleep=clock.sleep, plan=plan)
    zero = []
    # As say does: planned first, the audio its lead-in from now (the servos' delay makes
    # the plan start before t = 0), so no frame of the lead-in is already past.
    plan.start(tl, lim.last, lim.velocity * T)
    rec = player.play(tl, clock() + plan.lead_in, at_zero=lambda: zero.append(clock()))
    assert sum(lim.counts_by_kind().values()) == 0
    sent = np.array([[g[n] for n in HEAD.names] for g in bus.sent])
    assert np.array_equal(sent, plan._goals[: sent.shape[0]])
    assert rec.times[0] == plan.first_frame * T and rec.times[-1] == 2.0
    assert len(zero) == 1  # the audio starts once, at the frame at t = 0
    # The same trajectory without a plan: the limiter has to clamp.
    lim2 = limiter_at_rest()
    Player(HEAD, RecordingBus(HEAD.names, clock), MAP, lim2, clock=clock, sleep=clock.sleep).play(
        tl, clock()
    )
    assert lim2.counts_by_kind()["rate"] > 0


def test_the_lead_in_reaches_the_first_pose_before_the_audio() -> None:
    # The trajectory starts with the jaw wide open: from rest at neutral the servos need
    # several frames to get there, so the plan starts that many frames before t = 0.
    t = np.arange(0.0, 1.0 + 1e-9, 0.01)
    values = np.zeros((t.size, 4))
    values[:, 3] = 0.9
    tl = Timeline()
    tl.append(Trajectory(t, values))
    plan = GoalPlan(HEAD, MAP)
    plan.start(tl, limiter_at_rest().last.astype(float))
    assert plan.first_frame < 0 and plan.lead_in <= 0.3 + 1e-9
    jaw = HEAD.names.index("jaw")
    at_zero = plan._positions[-plan.first_frame, jaw]  # the horn when frame 0 takes effect
    assert abs(at_zero - MAP.ticks(values[0])[jaw]) < 15.0
    # Already in place: no lead-in.
    plan2 = GoalPlan(HEAD, MAP)
    plan2.start(tl, MAP.ticks(values[0]).round())
    assert plan2.first_frame == 0


def test_key_targets_are_read_from_the_servos_the_inverse_map_uses() -> None:
    servos = target_servos(MAP)
    names = np.array(HEAD.names)
    # lip_opening = lower_lip drive + 0.6 jaw drive in the default head's inverse
    assert set(names[servos["lip_opening"]]) == {"lower_lip", "jaw"}
    assert set(names[servos["jaw_rotation"]]) == {"jaw"}
    assert set(names[servos["lip_protrusion"]]) == {"corner_left", "corner_right", "lip_pucker"}


def test_the_summary_says_what_was_solved() -> None:
    tl = Timeline()
    tl.append(*sentence(1.0))
    plan = GoalPlan(HEAD, MAP)
    plan.start(tl, limiter_at_rest().last.astype(float))
    summary = plan.summary()
    assert summary["mode"] == "on" and summary["windows"] == 1 and summary["converged"]
    assert (
        summary["time_constant_s"]["jaw"] == np.float64(0.02)
        or abs(summary["time_constant_s"]["jaw"] - 0.02) < 1e-12
    )
    assert summary["violation_max"] < 1e-3
    assert summary["lead_in_s"] == -plan.first_frame * T
