"""The session stages a long-running process reuses: one bus bring-up (``BusSession``)
serving several utterances, each with its own producer, timeline and player, and the exit
policy applied on leaving. Real sim on a pty, real dynamixel-sdk; the audio device is faked
by the WAV sink with no file (there is no sound card here)."""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from controller.config import load_head
from synthesis.timeline import Timeline
from synthesis.types import Trajectory
from talkinghead.stages.audio import WavSink
from talkinghead.stages.bus import BusSession
from talkinghead.stages.playback import play_utterance
from talkinghead.stages.producer import SynthesisProducer

pytestmark = pytest.mark.slow


def jaw(value: float, duration: float = 0.6) -> Trajectory:
    """The jaw at ``value`` for ``duration`` s (ramping there in the first 0.1 s)."""
    t = np.array([0.0, 0.1, duration])
    values = np.zeros((3, 4))
    values[1:, 3] = value
    return Trajectory(t, values)


def speak(session: BusSession, trajectory: Trajectory) -> np.ndarray:
    """One utterance through the session's stages; its goals (n, m)."""
    timeline = Timeline()
    producer = SynthesisProducer(timeline, trajectory=trajectory, period=session.head.bus.period)
    producer.start()
    player = session.player()
    play_utterance(player, timeline, producer, WavSink(None, "no sound card here"))
    producer.join(5.0)
    return player.recording.array("goals")


def test_one_bring_up_serves_many_utterances() -> None:
    head = load_head()
    with BusSession(head, "sim") as session:
        first = speak(session, jaw(0.9))
        second = speak(session, jaw(0.1))
        bus = session.bus
    assert bus is not None and bus.lost == ()
    assert session.ended == "finished" and session.exit_action == "neutral"
    stats = session.sim_stats
    # one bring-up: each servo pinged once, although two utterances played
    assert stats["instructions"]["ping"] == len(head.names)
    jaw_i = head.names.index("jaw")
    jaw_servo = head.servo("jaw")
    open_goal = jaw_servo.neutral + 0.9 * (jaw_servo.max - jaw_servo.neutral)
    assert abs(first[-1, jaw_i] - open_goal) <= 0.05 * (jaw_servo.max - jaw_servo.min)
    # the limiter carries over: the second utterance's first goal is one rate step from the
    # last goal of the first, not a jump back to neutral
    vmax = np.array([s.velocity_limit for s in head.servos])
    step = np.abs(second[0] - first[-1])
    assert np.all(step <= vmax * head.bus.period + 1e-9)
    assert second[-1, jaw_i] < first[-1, jaw_i]


@pytest.mark.parametrize(
    ("raised", "ended", "policy"),
    [(RuntimeError("boom"), "error", "on_fault"), (KeyboardInterrupt(), "interrupted", "on_exit")],
)
def test_leaving_applies_the_policy_for_how_it_ended(
    raised: BaseException,
    ended: str,
    policy: str,
    head_file: Callable[..., Path],
) -> None:
    path = head_file(
        replace={'on_exit = "neutral"': 'on_exit = "torque_off"'}
        if policy == "on_exit"
        else {'on_fault = "hold"': 'on_fault = "torque_off"'}
    )
    head = load_head(path)
    session = BusSession(head, "sim")
    with pytest.raises(type(raised)), session:
        speak(session, jaw(0.5, 0.3))
        raise raised
    assert session.ended == ended and session.exit_action == "torque_off"
    servos = session.sim_stats["servos"]
    assert {servos[str(s.id)]["torque_enable"] for s in head.servos} == {0}


def test_other_ending_keeps_torque_with_hold(head_file: Callable[..., Path]) -> None:
    # The counter-case of the one above: on_fault = "hold" (the default head's) leaves
    # torque on after an error, so the torque_off seen there came from the policy.
    head = load_head(head_file())
    session = BusSession(head, "sim")
    with pytest.raises(RuntimeError), session:
        speak(session, jaw(0.5, 0.3))
        raise RuntimeError("boom")
    assert session.exit_action == "hold"
    servos = session.sim_stats["servos"]
    assert {servos[str(s.id)]["torque_enable"] for s in head.servos} == {1}


def test_text_producer_streams_sentences_onto_one_timeline() -> None:
    timeline = Timeline()
    producer = SynthesisProducer(timeline, text="Ahoj. Jak se máš? Dobře.", period=0.02)
    producer.start()
    assert timeline.wait_first(60.0)
    t0 = time.monotonic()
    producer.playing(t0)
    producer.join(60.0)
    assert timeline.closed and timeline.error is None
    segs = timeline.segments
    assert [s.utterance.text for s in segs if s.utterance] == ["Ahoj.", "Jak se máš?", "Dobře."]
    for before, after in itertools.pairwise(segs):
        assert after.start >= before.end - 1e-9  # end to end, or later after a gap
        assert after.ready is not None
        if after.ready > t0:  # ready after playback began: never placed in the past
            assert after.start >= after.ready - t0 + 0.02 - 1e-9
