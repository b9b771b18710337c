"""The names ``talkinghead.stages.session`` had before it became three stages (#21).

- :mod:`talkinghead.stages.bus`: :class:`BusSession`, :func:`connected`, the exit policy's
  errors (:class:`HeadDegraded`, :class:`ServoLimp`, :func:`safety_error`) and
  :func:`run_ended`;
- :mod:`talkinghead.stages.playback`: :func:`play_utterance`;
- :mod:`talkinghead.stages.say`: :class:`SayOptions`, :class:`SayResult`, :func:`say`;
- :mod:`talkinghead.stages.simulator`: :data:`SIM_LATENCY_MS`, :func:`start_sim`.

Kept so that callers outside the stages (tests, tools, benchmarks, ``mimic``) import as they
did; new code imports the stage itself.
"""

from talkinghead.report import plan_fields
from talkinghead.stages.bus import (
    BusSession,
    HeadDegraded,
    ServoLimp,
    add_bus_fields,
    connected,
    ended_by,
    run_ended,
    safety_error,
    spawn_guardian,
)
from talkinghead.stages.playback import FIRST_SENTENCE_TIMEOUT_S, play_utterance
from talkinghead.stages.producer import split_sentences
from talkinghead.stages.say import SayOptions, SayResult, render_video, say
from talkinghead.stages.simulator import SIM_LATENCY_MS

__all__ = [
    "FIRST_SENTENCE_TIMEOUT_S",
    "SIM_LATENCY_MS",
    "BusSession",
    "HeadDegraded",
    "SayOptions",
    "SayResult",
    "ServoLimp",
    "add_bus_fields",
    "connected",
    "ended_by",
    "plan_fields",
    "play_utterance",
    "render_video",
    "run_ended",
    "safety_error",
    "say",
    "spawn_guardian",
    "split_sentences",
]
