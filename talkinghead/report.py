"""The ``say`` report (``--report OUT.json``): one JSON object, written even after a failure.

Fields (all always present; ``null`` where not known):

- ``text``, ``language``, ``phones`` (``[symbol, start, end]`` on the timeline),
  ``audio_duration_s``, ``gaps`` (silences inserted because synthesis ran late),
  ``sentences`` (each one's place on the timeline and when its synthesis was ready,
  seconds after the command started);
- ``frames``: ``sent``, ``late``, ``skipped``, ``overruns``, ``rate_hz``, ``gaps`` (each
  pause of the player longer than a few periods, ``{t, seconds}``, after which the limiter
  restarted from the measured positions; also a ``gap`` fault event);
- ``goals_clamped``: totals by kind (``nonfinite``, ``range``, ``rate``, ``accel``,
  ``total``) and ``by_servo``;
- ``faults``: counts by kind, ``events`` (the first ones, in order), ``lost_servos``; the
  bus fault that ended the run (the port gone, in use, no servo answering) is counted and
  listed too, the last event;
- ``tracking``: ``servos`` (ticks, with ``lag_s``, the lag the lead time left) and
  ``parameters`` (normalized units), each ``{rms, max, frames}``;
- ``audio_sink`` ``{kind, reason, device}``, ``time_to_first_motion_s``,
  ``jitter_ms`` ``{p50, p99, max}``;
- ``timelines``: ``audio_s``, ``servo_s`` (last frame time), ``video_s``,
  ``video_frames``, ``frame_s`` (one video frame);
- ``bus`` (port, kind, baud rate, limits written), ``exit`` (action applied, how the run
  ended: ``finished``, ``interrupted``, ``bus_fault``, ``error``, ``video_failed``,
  ``output_failed``), ``error`` (a message, or ``null``), ``sim`` (the simulator's stats, if
  it ran), ``window`` (the live window's mode and draw count, if one was open);
- ``plan``: ``mode`` (``on``: goals planned within the servos' limits, or ``off``) and, when
  on, the windows solved and their cost (:meth:`controller.goalplan.GoalPlan.summary`);
- ``fidelity``: the measured twin against the ideal trajectory, per parameter ``r``,
  ``rmse``, ``lag_s``, and ``targets_reached`` per key target
  (:mod:`controller.fidelity`);
- ``synthesis``: ``skipped`` (pieces with nothing to say), ``lookahead`` (sentences allowed
  ahead of playback), ``most_ahead`` (the most seen waiting);
- ``outputs``: ``audio`` and ``video`` (the files written, or ``null``), ``errors`` (each
  output that could not be written, and why);
- ``signals_deferred``: SIGINT/SIGTERM that arrived while the exit policy ran and were held
  back until it had finished (the run then exits as interrupted);
- ``clock_s``: ``start`` and ``first_motion`` on the run's clock (``time.monotonic``, shared
  with other processes), so a caller can time first motion from its own start;
- ``speech`` (``say --speech`` only): the recording, its match score and threshold, and each
  word with its times and confidence (:meth:`talkinghead.stages.speech.Voice.report`).

The file is written atomically (:mod:`talkinghead.atomic`): complete, or not at all.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from controller.bus import FaultLog
from controller.mirror import Tracking
from controller.player import Recording
from controller.safety import SafetyLimiter
from synthesis.timeline import Timeline
from talkinghead.atomic import write_bytes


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


def build_report(
    *,
    timeline: Timeline | None,
    language: str,
    recording: Recording | None,
    limiter: SafetyLimiter | None,
    faults: FaultLog | None,
    lost: tuple[str, ...],
    tracking: dict[str, dict[str, Tracking]] | None,
    audio_sink: dict[str, Any] | None,
    time_to_first_motion: float | None,
    video: dict[str, Any] | None,
    bus: dict[str, Any],
    exit_info: dict[str, Any],
    error: str | None,
    sim_stats: Any = None,
    t_start: float | None = None,
    window: dict[str, Any] | None = None,
    synthesis: dict[str, Any] | None = None,
    outputs: dict[str, Any] | None = None,
    signals_deferred: list[str] | None = None,
    plan: dict[str, Any] | None = None,
    fidelity: dict[str, Any] | None = None,
    ending_fault: tuple[str, str] | None = None,
) -> dict[str, Any]:
    """Assemble the report from the parts of a run (any of which may be missing).

    ``ending_fault`` is ``(kind, message)`` of the bus error that ended the run, which the
    bus's own log does not hold (it raised it instead: an unplug, a port in use)."""
    counts = dict(faults.counts) if faults else {}
    events = list(faults.events) if faults else []
    if ending_fault is not None:
        kind, message = ending_fault
        counts[kind] = counts.get(kind, 0) + 1
        events.append({"kind": kind, "servo": None, "message": message, "t": None})
    segs = timeline.segments if timeline is not None else ()
    audio_s = timeline.end if timeline is not None and segs else None
    rec = recording
    clamps: dict[str, Any] = {"nonfinite": 0, "range": 0, "rate": 0, "accel": 0}
    by_servo: dict[str, Any] = {}
    if limiter is not None:
        clamps = dict(limiter.counts_by_kind())
        by_servo = limiter.counts_by_servo()
    clamps["total"] = sum(clamps.values())
    clamps["by_servo"] = by_servo
    report = {
        "text": timeline.text() if timeline is not None else None,
        "language": language,
        "phones": [[p.symbol, p.start, p.end] for p in timeline.phones()] if timeline else [],
        "audio_duration_s": audio_s,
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
        "frames": {
            "sent": rec.frames_sent if rec else 0,
            "late": rec.late if rec else 0,
            "skipped": rec.skipped if rec else 0,
            "overruns": rec.overruns if rec else 0,
            "rate_hz": 1.0 / rec.period if rec else None,
            "gaps": list(rec.gaps) if rec else [],
        },
        "goals_clamped": clamps,
        "faults": {
            "counts": counts,
            "total": sum(counts.values()),
            "events": events,
            "lost_servos": list(lost),
        },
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
    }
    return dict(_clean(report))


def write_report(path: str | Path, report: dict[str, Any]) -> None:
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
