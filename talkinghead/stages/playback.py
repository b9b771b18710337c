"""Playback: one synthesized utterance on a player, with its audio, on one clock.

:func:`play_utterance` waits for the first sentence, starts the player and the audio sink
together (with a :class:`~controller.goalplan.GoalPlan` the servos start its lead-in before
the audio) and raises what synthesis failed with. :func:`quick_thread_switches` lets the
in-process simulator answer while a busy synthesis thread runs.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import time
from collections.abc import Callable, Iterator

from controller.player import Player
from synthesis.timeline import Timeline
from talkinghead.stages.audio import AudioSink
from talkinghead.stages.producer import SynthesisProducer

log = logging.getLogger(__name__)

FIRST_SENTENCE_TIMEOUT_S = 120.0
"""How long playback waits for the first synthesized sentence."""


@contextlib.contextmanager
def quick_thread_switches(enabled: bool) -> Iterator[None]:
    """With the simulator in this process, let threads take turns every 0.5 ms.

    The sim's thread needs the GIL to answer a packet; at Python's default 5 ms switch
    interval a busy synthesis thread can hold it past the SDK's receive timeout.
    """
    if not enabled:
        yield
        return
    old = sys.getswitchinterval()
    sys.setswitchinterval(0.0005)
    try:
        yield
    finally:
        sys.setswitchinterval(old)


def play_utterance(
    player: Player,
    timeline: Timeline,
    producer: SynthesisProducer,
    sink: AudioSink,
    clock: Callable[[], float] = time.monotonic,
) -> float:
    """Play one utterance from its first synthesized sentence to the end of its timeline.

    The audio starts with the servo frame at t = 0 (t0 on ``clock``, returned); with a plan
    the servos may start its lead-in earlier. Raises what the producer failed with, after
    the played part.
    """
    if not timeline.wait_first(timeout=FIRST_SENTENCE_TIMEOUT_S):
        raise timeline.error or RuntimeError("synthesis produced nothing")
    lead = 0.0
    if player.plan is not None:  # plan what is there before the clock starts
        lim = player.limiter
        player.plan.start(timeline, lim.last, lim.velocity * player.period)
        lead = player.plan.lead_in  # the servos start this much before the audio
    t0 = clock() + lead
    producer.playing(t0)
    try:
        log.info("playback started on %s (audio: %s)", player.head.bus.port, sink.choice.kind)
        player.play(timeline, t0, at_zero=lambda: sink.start(timeline))
    finally:
        sink.stop()
    if timeline.error is not None:
        raise timeline.error
    return t0
