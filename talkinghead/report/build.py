"""Build and write the report (:mod:`talkinghead.report.schema`), for ``say`` and ``serve``.

The counts come from a :class:`~talkinghead.report.counters.Counters` window; nothing is
patched in afterwards. The file is written atomically (:mod:`talkinghead.atomic`): complete,
or not at all.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from controller.bus import FaultLog
from controller.exit_policy import ExitOutcome
from controller.fidelity import fidelity_report
from controller.goalplan import GoalPlan
from controller.mapping import ServoMap
from controller.mirror import Tracking
from controller.player import Recording
from controller.safety import SafetyLimiter
from synthesis.timeline import Timeline
from talkinghead.atomic import write_bytes
from talkinghead.report.counters import Counters

SERVICE_TORQUE = ExitOutcome("none", "none (the service holds the head)")
"""An utterance's exit policy in the service: none, the service holds the head."""


def _clean(value: Any) -> Any:
    """JSON-ready: NaN/inf become ``None``, numpy scalars and arrays plain Python."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, np.generic):
        return _clean(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Tracking):
        return value.as_dict()
    return value


def json_ready(value: Any) -> Any:
    """``value`` as JSON data: NaN/inf as ``None``, numpy scalars and arrays as Python."""
    return _clean(value)


def plan_fields(
    plan: GoalPlan | None,
    servo_map: ServoMap,
    recording: Recording | None,
    timeline: Timeline | None,
) -> dict[str, Any]:
    """The report's ``plan`` and ``fidelity`` blocks of one utterance (``say`` and ``serve``):
    the plan's summary (``{"mode": "off"}`` without one), and the measured twin of
    ``recording`` against ``timeline`` through ``servo_map`` (``None`` if nothing played)."""
    fidelity = None
    if recording is not None and timeline is not None:
        fidelity = fidelity_report(servo_map, recording, timeline)
    return {"plan": {"mode": "off"} if plan is None else plan.summary(), "fidelity": fidelity}


def _timeline_fields(timeline: Timeline | None, t_start: float | None) -> dict[str, Any]:
    segs = timeline.segments if timeline is not None else ()
    return {
        "text": timeline.text() if timeline is not None else None,
        "phones": [[p.symbol, p.start, p.end] for p in timeline.phones()] if timeline else [],
        "audio_duration_s": timeline.end if timeline is not None and segs else None,
        "gaps": [list(g) for g in timeline.gaps] if timeline is not None else [],
        "sentences": [
            {
                "text": seg.utterance.text if seg.utterance else None,
                "start_s": seg.start,
                "end_s": seg.end,
                "ready_s": None if seg.ready is None or t_start is None else seg.ready - t_start,
            }
            for seg in segs
        ],
    }


def _word_fields(timeline: Timeline | None, rec: Recording | None) -> dict[str, Any]:
    """``words`` (``[text, start, end]`` on the timeline) and ``words_spoken``: those whose
    spoken interval had begun by the last frame sent (all of them, unless stopped)."""
    from talkinghead.stages.words import timeline_words, words_spoken

    words = timeline_words(timeline)
    last = rec.times[-1] if rec is not None and rec.times else None
    return {
        "words": [[w.text, w.start, w.end] for w in words],
        "words_spoken": words_spoken(words, last),
    }


def _frames(rec: Recording | None) -> dict[str, Any]:
    return {
        "sent": rec.frames_sent if rec else 0,
        "late": rec.late if rec else 0,
        "skipped": rec.skipped if rec else 0,
        "overruns": rec.overruns if rec else 0,
        "rate_hz": 1.0 / rec.period if rec else None,
        "gaps": list(rec.gaps) if rec else [],
    }


def build_report(
    *,
    timeline: Timeline | None,
    language: str,
    recording: Recording | None,
    counters: Counters | None = None,
    tracking: dict[str, dict[str, Tracking]] | None,
    audio_sink: dict[str, Any] | None,
    video: dict[str, Any] | None,
    bus: dict[str, Any],
    exit_info: dict[str, Any],
    error: str | None,
    torque: ExitOutcome | None = None,
    sim_stats: Any = None,
    t_start: float | None = None,
    window: dict[str, Any] | None = None,
    synthesis: dict[str, Any] | None = None,
    outputs: dict[str, Any] | None = None,
    signals_deferred: list[str] | None = None,
    plan: dict[str, Any] | None = None,
    fidelity: dict[str, Any] | None = None,
    ending_fault: tuple[str, str] | None = None,
    speech: dict[str, Any] | None = None,
    limiter: SafetyLimiter | None = None,
    faults: FaultLog | None = None,
    lost: tuple[str, ...] = (),
    time_to_first_motion: float | None = None,
) -> dict[str, Any]:
    """Assemble the report (a :class:`~talkinghead.report.schema.Report`) from the parts of
    a run, any of which may be missing.

    ``counters`` is the run's window of counts (:class:`Counters`); ``t_start`` the run's
    start on its clock, from which first motion and the sentences' readiness are timed.
    ``ending_fault`` is ``(kind, message)`` of the bus error that ended the run, which the
    bus's own log does not hold (it raised it instead: an unplug, a port in use).
    ``limiter``/``faults``/``lost`` stand in for ``counters`` (``mimic``, which adds the
    bus's blocks itself), and ``time_to_first_motion`` for ``t_start``.
    """
    if counters is None:
        counters = Counters.of_log(limiter, faults, lost)
    rec = recording
    first = rec.first_frame_clock if rec else None
    if time_to_first_motion is None and first is not None and t_start is not None:
        time_to_first_motion = first - t_start
    audio_s = timeline.end if timeline is not None and timeline.segments else None
    text = _timeline_fields(timeline, t_start)
    report: dict[str, Any] = {
        "text": text.pop("text"),
        "language": language,
        **text,
        **_word_fields(timeline, rec),
        "frames": _frames(rec),
        "goals_clamped": counters.goals_clamped(),
        "faults": counters.faults(ending_fault),
        "tracking": tracking or {"servos": {}, "parameters": {}},
        "audio_sink": audio_sink,
        "time_to_first_motion_s": time_to_first_motion,
        "jitter_ms": rec.jitter_ms() if rec else {"p50": None, "p99": None, "max": None},
        "timelines": {
            "audio_s": audio_s,
            "servo_s": rec.times[-1] if rec and rec.times else None,
            "servo_frames": rec.frames_sent if rec else 0,
            **(video or {"video_s": None, "video_frames": None, "frame_s": None}),
        },
        "bus": bus,
        "exit": exit_info,
        "error": error,
        "sim": sim_stats,
        "window": window,
        "synthesis": synthesis or {"skipped": 0, "lookahead": None, "most_ahead": None},
        "outputs": outputs or {"audio": None, "video": None, "errors": []},
        "signals_deferred": list(signals_deferred or []),
        "plan": plan,
        "fidelity": fidelity,
        "torque": torque.as_dict() if torque is not None else None,
        "setup": counters.setup(),
    }
    if speech is not None:
        report["speech"] = speech
    if t_start is not None:  # (mimic times nothing from a start: it has no clock_s)
        # On the run's clock (time.monotonic, which other processes share, unless a test
        # gives another): a caller can time first motion from its own start.
        report["clock_s"] = {"start": t_start, "first_motion": first}
    out: dict[str, Any] = _clean(report)
    return out


def write_report(path: str | Path, report: Any) -> None:
    """Write the report as indented JSON, atomically; raises ``OutputError`` if it cannot."""
    text = json.dumps(report, indent=2, ensure_ascii=False) + "\n"
    write_bytes(Path(path), text.encode("utf-8"), "report")


def jsonable(stats: Any) -> Any:
    """The simulator's stats (a dataclass, an object with ``as_dict``, or plain) as JSON data."""
    if stats is None or isinstance(stats, dict | list | str | int | float):
        return stats
    if hasattr(stats, "as_dict"):
        return stats.as_dict()
    if hasattr(stats, "__dataclass_fields__"):
        from dataclasses import asdict

        return asdict(stats)
    return repr(stats)
