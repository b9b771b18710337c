"""``talkinghead mimic``: the head follows a face live, from a camera or a video file as one.

A composition of the stages ``say`` uses, with a live source in place of synthesis:

- **input** (:mod:`capture.stream`): a camera, or a video file delivered at its own frame
  rate as a camera would (frames the reader has no time for are dropped, never queued);
  opened, checked and, for a file, searched for a face before the bus is touched, with the
  detector's models loaded then;
- **capture**: :class:`capture.stream.LiveFaces` has the newest frame measured in a worker
  process (:class:`capture.worker.FaceWorker`: in-process MediaPipe held the GIL through the
  reads' deadlines) into a :class:`controller.follow.FollowTimeline` (hold, then rest);
- **bus bring-up and exit policy**: :class:`talkinghead.stages.bus.BusSession` on the
  capture's columns, so servos mapped to blink or gaze follow the eyes;
- **playback**: a :class:`~controller.player.Player` (no plan: the future is not known),
  every goal through the session's safety limiter;
- **outputs**: the report (the twin's fidelity to what was commanded, frame-to-goal
  latency, frames without a face), the captured parameters as CSV, the video (commanded |
  twin) with the input's sound, a live window.

Speaker normalization: ``--calibration`` (capture's JSON or a video of the speaker), or else
learned live: the first ``warmup`` seconds of confident face frames set the rest and range
while the head holds rest; after that the normalizer keeps adapting over its window (the
last 1500 frames, a minute at 25 fps) and the head follows.

The report is ``say``'s (:mod:`talkinghead.report`: frames, goals clamped, faults, tracking,
jitter, bus, exit, torque, sim, window, outputs, signals) without the speech fields
(:data:`SPEECH_ONLY`), plus:

- ``input``: the source (``kind`` video or camera, ``name``, ``fps``, ``size``), frames
  ``delivered``, ``skipped`` by the source (their time had passed), ``dropped`` (replaced
  before the reader took them), ``read``, ``frames`` by status (``face``, ``no_face``,
  ``warmup``), ``no_face_spans`` ([start, end] seconds, the first 50), their number and
  total seconds, the median confidence, the ``worker`` (``pid``, ``exitcode``);
- ``normalization``: ``source`` (the calibration, or ``adaptive``), ``warmup_frames``,
  ``learned_frames``, ``window_frames``;
- ``latency``: ``frame_to_goal_ms`` (p50, p95, max, n: a frame delivered to the end of the
  first servo frame carrying its parameters, goals written and positions read back),
  ``capture_ms`` (delivered to parameters ready), ``goal_ms`` (one video frame plus one servo
  period), ``followed`` (samples whose goals went out);
- ``follow``: the hold, ease, return and stall times;
- ``fidelity``: :func:`controller.fidelity.follow_fidelity`, per parameter the servos
  determine: ``r``, ``rmse``, ``lag_s``, ``r_at_lag`` of the twin against what was commanded.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from capture import OUTPUTS, CaptureError
from capture.stream import (
    STATUSES,
    CameraSource,
    FaceSample,
    FrameSource,
    LiveFaces,
    VideoFileSource,
)
from capture.worker import FaceWorker
from controller.bus import BusError
from controller.config import HeadConfig, load_head
from controller.fidelity import follow_fidelity
from controller.follow import EASE_S, HOLD_S, RETURN_S, STALL_S, FollowTimeline
from controller.mirror import tracking_report
from controller.player import Recording
from controller.series import Series
from talkinghead.atomic import OutputError
from talkinghead.report import build_report, json_ready, jsonable, write_report
from talkinghead.signals import interrupts_noted, signals_deferred
from talkinghead.stages.bus import BusSession, add_bus_fields, run_ended
from talkinghead.stages.mimic_outputs import write_outputs
from talkinghead.stages.outputs import MIRRORS, WINDOWS, open_window
from talkinghead.validate import check_output

log = logging.getLogger(__name__)

START_S = 0.05
"""The first frame's slot lies this far after the capture and the player are started."""

SPEECH_ONLY = ("text", "language", "phones", "audio_duration_s", "gaps", "sentences",
               "audio_sink", "synthesis", "plan")  # fmt: skip
"""Fields of the ``say`` report that a run without speech does not have."""


@dataclass
class MimicOptions:
    """Inputs of one ``mimic`` run (``video`` xor ``camera``)."""

    video: Path | None = None
    camera: int | None = None
    head: Path | None = None
    bus: str | None = None
    calibration: str | None = None
    warmup: float = 1.0  # seconds of face frames that set rest and range (no calibration)
    duration: float | None = None  # stop after this many seconds (a camera runs until Ctrl-C)
    report: Path | None = None
    video_out: Path | None = None
    out: Path | None = None  # the captured parameters, CSV
    mirror: str = "both"
    window: str | None = None
    sim_options: dict[str, Any] = field(default_factory=dict)


@dataclass
class MimicResult:
    """The report, and the error that ended the run (``None`` if it finished)."""

    report: dict[str, Any]
    error: BaseException | None = None
    recording: Recording | None = None
    samples: SampleLog | None = None
    output_errors: list[str] = field(default_factory=list)
    report_written: bool = False


@dataclass
class _Checked:
    head: HeadConfig
    source: FrameSource
    capture: FaceWorker
    calibration: str | None


class SampleLog:
    """Every frame read, in order (one numpy buffer a series), and when each sample's goal
    first went out. Written by the reader thread (``add``) and the player (``goal``)."""

    def __init__(self) -> None:
        self.index = Series(np.int64)
        self.delivered = Series()
        self.ready = Series()
        self.status = Series(np.int8)
        self.confidence = Series()
        self.values = Series()
        # The samples whose goal went out (in order), and the clock time it was out.
        self.sent_index = Series(np.int64)
        self.sent_at = Series()

    def add(self, s: FaceSample) -> None:
        """Record one sample."""
        self.index.append(s.index)
        self.delivered.append(s.delivered)
        self.ready.append(s.ready)
        self.status.append(STATUSES.index(s.status))
        self.confidence.append(s.confidence)
        self.values.append(s.values if s.values is not None else np.full(len(OUTPUTS), np.nan))

    def goal(self, index: int, at: float) -> None:
        """Sample ``index`` first went out with a servo frame at clock time ``at``."""
        self.sent_index.append(index)
        self.sent_at.append(at)

    def __len__(self) -> int:
        return min(len(self.index), len(self.values))

    @property
    def followed(self) -> int:
        """How many samples' goals went out."""
        return min(len(self.sent_index), len(self.sent_at))

    def latency_ms(self) -> np.ndarray:
        """Frame-to-goal latency (n,) ms of the samples whose goal went out."""
        n, m = len(self), self.followed
        index, delivered = np.asarray(self.index)[:n], np.asarray(self.delivered)[:n]
        sent, at = np.asarray(self.sent_index)[:m], np.asarray(self.sent_at)[:m]
        where = np.searchsorted(index, sent)  # indices grow with the order read
        known = (where < n) & (index[np.minimum(where, max(n - 1, 0))] == sent) if n else sent < 0
        return np.asarray((at[known] - delivered[where[known]]) * 1e3)


def _ms(values: np.ndarray) -> dict[str, float | int | None]:
    if values.size == 0:
        return {"p50": None, "p95": None, "max": None, "n": 0}
    p50, p95 = np.percentile(values, [50, 95])
    return {"p50": float(p50), "p95": float(p95), "max": float(values.max()), "n": int(values.size)}


def _check(opts: MimicOptions) -> _Checked:
    """Refuse bad input before the bus is touched; open the source, start the capture's
    worker process (its models loaded) and check the input shows a face."""
    if (opts.video is None) == (opts.camera is None):
        raise ValueError("give either VIDEO or --camera N, not both or neither")
    if opts.mirror not in MIRRORS:
        raise ValueError(f"--mirror {opts.mirror!r}: use one of {', '.join(MIRRORS)}")
    if opts.window is not None and opts.window not in WINDOWS:
        raise ValueError(f"--window {opts.window!r}: use one of {', '.join(WINDOWS)}")
    if not (math.isfinite(opts.warmup) and 0.0 <= opts.warmup <= 60.0):
        raise ValueError(f"--warmup {opts.warmup}: give seconds from 0 to 60")
    if opts.duration is not None and not (math.isfinite(opts.duration) and opts.duration > 0):
        raise ValueError(f"--duration {opts.duration}: give a positive number of seconds")
    check_output(opts.report, "--report", (".json",))
    check_output(opts.video_out, "--video", (".mp4",))
    check_output(opts.out, "--out", (".csv",))
    head = load_head(opts.head)
    from talkinghead.stages.speaker import calibration

    normalizer = calibration(opts.calibration)
    source: FrameSource = (
        VideoFileSource(opts.video) if opts.video is not None else CameraSource(opts.camera or 0)
    )
    worker: FaceWorker | None = None
    try:
        worker = FaceWorker(normalizer)  # the models load now, not on the first live frame
        if isinstance(source, VideoFileSource):
            if worker.first_face(source.path) is None:
                raise CaptureError(f"no face in any frame of {source.path}; film the speaker's "
                                   f"face from the front, well lit")  # fmt: skip
        else:
            worker.detect(source.first)  # every model has run once
        worker.reset()  # the run starts untracked, as capture of the same frames does
    except BaseException:
        if worker is not None:
            worker.close()
        source.release()
        raise
    return _Checked(head, source, worker, opts.calibration)


def _no_face_spans(log_: SampleLog, t0: float, frame_s: float) -> list[list[float]]:
    """Runs of samples without a face as [start, end] timeline seconds."""
    n = len(log_)
    status = np.asarray(log_.status)[:n]
    t = np.asarray(log_.delivered)[:n] - t0
    spans: list[list[float]] = []
    absent = status == STATUSES.index("no_face")
    for i in np.flatnonzero(absent):
        if spans and i > 0 and absent[i - 1]:
            spans[-1][1] = float(t[i] + frame_s)
        else:
            spans.append([float(t[i]), float(t[i] + frame_s)])
    return spans


def _input_fields(
    checked: _Checked, faces: LiveFaces | None, log_: SampleLog, t0: float, warmup_frames: int
) -> dict[str, Any]:
    """The report's ``input``, ``normalization``, ``latency`` and ``follow`` blocks."""
    source = checked.source
    n = len(log_)
    status = np.asarray(log_.status)[:n]
    counts = {s: int(np.sum(status == i)) for i, s in enumerate(STATUSES)}
    spans = _no_face_spans(log_, t0, 1.0 / source.fps)
    conf = np.asarray(log_.confidence)[:n][status != STATUSES.index("no_face")]
    capture_ms = (np.asarray(log_.ready)[:n] - np.asarray(log_.delivered)[:n]) * 1e3
    worker = checked.capture
    return {
        "input": {
            **source.describe(),
            "dropped": faces.dropped if faces is not None else 0,
            "read": n,
            "frames": counts,
            "no_face_spans": spans[:50],
            "no_face_spans_total": len(spans),
            "no_face_s": float(sum(b - a for a, b in spans)),
            "confidence_median": float(np.median(conf)) if conf.size else None,
            "worker": {"pid": worker.pid, "exitcode": worker.exitcode},
        },
        "normalization": {
            "source": f"calibration {checked.calibration}" if checked.calibration else "adaptive",
            "warmup_frames": warmup_frames if worker.adapt else 0,
            "learned_frames": worker.learned_frames,
            "window_frames": worker.window if worker.adapt else None,
        },
        "latency": {
            "frame_to_goal_ms": _ms(log_.latency_ms()),
            "capture_ms": _ms(capture_ms),
            "goal_ms": None,  # filled in with the servo period
            "followed": log_.followed,
        },
        "follow": {"hold_s": HOLD_S, "ease_s": EASE_S, "return_s": RETURN_S, "stall_s": STALL_S},
    }


def mimic(opts: MimicOptions, clock: Callable[[], float] = time.monotonic) -> MimicResult:
    """Run one ``mimic``; never raises for a bus fault or an output that failed (the result
    carries it). Bad input raises ``ValueError`` before anything is touched."""
    t_start = clock()
    checked = _check(opts)
    source, capture = checked.source, checked.capture
    follow = FollowTimeline(OUTPUTS)
    samples = SampleLog()
    session = BusSession(
        checked.head, opts.bus, sim_options=opts.sim_options, clock=clock, names=OUTPUTS
    )
    session.spawn_guardian()  # a kill -9 mid-mimic leaves the head as on_exit says
    warmup_frames = math.ceil(opts.warmup * source.fps) if capture.adapt else 0
    run = _Run()
    error: BaseException | None = None
    errors: list[str] = []
    video_info: dict[str, Any] | None = None
    try:
        with interrupts_noted() as noted:
            try:
                if opts.window:  # before the bus: a window that cannot open is bad input
                    run.window, run.show = open_window(opts.window, session.servo_map,
                                               title="talkinghead mimic", blink=False)  # fmt: skip
                _play(run, opts, checked, session, follow, samples, clock, warmup_frames)
            except BaseException as exc:
                error = exc
            finally:
                if run.faces is not None:
                    run.faces.stop()
                else:
                    source.release()
                capture.close()
        error, ended = run_ended(session, error, noted.interrupted)
        if follow.error is not None and ended == "finished":  # the input failed, not the head
            error, ended = error or follow.error, "input_failed"
        error, ended, video_info = write_outputs(
            opts, checked, session, samples, run.recording, run.t0, error, ended, errors
        )
    finally:
        session.release_guardian()  # a bus that never came up (bad input, Ctrl-C before)
        if run.window is not None:
            run.window.close()
    return _finish(opts, checked, session, run.faces, samples, run.recording, run.t0,
                   warmup_frames, error, ended, errors, video_info, run.window,
                   t_start)  # fmt: skip


@dataclass
class _Run:
    """What one run has started so far, for the cleanup whatever stopped it."""

    faces: LiveFaces | None = None
    recording: Recording | None = None
    window: Any = None
    show: Callable[[np.ndarray, np.ndarray], None] | None = None
    t0: float = math.nan


def _play(
    run: _Run,
    opts: MimicOptions,
    checked: _Checked,
    session: BusSession,
    follow: FollowTimeline,
    samples: SampleLog,
    clock: Callable[[], float],
    warmup_frames: int,
) -> None:
    """Bring the bus up, start the capture and follow the face until the source ends, the
    duration is over or something stops it (``run`` holds what was started)."""
    with session:
        player = session.player(on_frame=_on_frame(follow, samples, clock, run.show))
        run.recording = player.recording
        t0 = run.t0 = clock() + START_S

        def on_sample(s: FaceSample) -> None:
            samples.add(s)
            follow.push(s.delivered - t0, s.followed, s.index)

        def on_end(err: BaseException | None) -> None:
            follow.close(err, end=clock() - t0)

        run.faces = LiveFaces(checked.source, checked.capture, on_sample, on_end,
                              warmup_frames=warmup_frames)  # fmt: skip
        until = None if opts.duration is None else t0 + opts.duration
        run.faces.start(t0, until)
        log.info("following %s on %s", checked.source.name, session.head.bus.port)
        player.play(follow, t0)


def _on_frame(
    follow: FollowTimeline,
    samples: SampleLog,
    clock: Callable[[], float],
    show: Callable[[np.ndarray, np.ndarray], None] | None,
) -> Callable[[np.ndarray, np.ndarray], None]:
    """The player's hook after each frame: note the sample that first went out with it (its
    goals written, the positions read back), and feed the window."""

    def on_frame(commanded: np.ndarray, measured: np.ndarray) -> None:
        tag = follow.frame_sent()
        if tag is not None:
            samples.goal(tag, clock())
        if show is not None:
            show(commanded, measured)

    return on_frame


def _finish(
    opts: MimicOptions,
    checked: _Checked,
    session: BusSession,
    faces: LiveFaces | None,
    samples: SampleLog,
    recording: Recording | None,
    t0: float,
    warmup_frames: int,
    error: BaseException | None,
    ended: str,
    errors: list[str],
    video_info: dict[str, Any] | None,
    window: Any,
    t_start: float,
) -> MimicResult:
    """Build and write the report (not to be interrupted either)."""
    if errors and error is None:
        error = OutputError("; ".join(errors))
    bus = session.bus
    first = recording.first_frame_clock if recording else None
    with signals_deferred() as deferred:
        report = build_report(
            timeline=None,
            language="",
            recording=recording,
            limiter=session.limiter,
            faults=bus.faults if bus else None,
            lost=bus.lost if bus else (),
            tracking=tracking_report(session.servo_map, recording) if recording else None,
            audio_sink=None,
            time_to_first_motion=None if first is None else first - t_start,
            video=video_info,
            bus=session.bus_info,
            exit_info={"ended": ended, "action": session.exit_action},
            error=None if error is None else f"{type(error).__name__}: {error}",
            sim_stats=jsonable(session.sim_stats),
            window=None if window is None else {"mode": opts.window, "draws": window.draws},
            outputs={
                "video": str(opts.video_out) if video_info is not None else None,
                "trajectory": str(opts.out) if opts.out and not errors else None,
                "errors": list(errors),
            },
            signals_deferred=list(session.signals_deferred),
            ending_fault=(error.kind, str(error)) if isinstance(error, BusError) else None,
        )
        for key in SPEECH_ONLY:
            report.pop(key, None)
        add_bus_fields(report, bus, session.exit_outcome)
        fields = _input_fields(checked, faces, samples, t0, warmup_frames)
        fields["latency"]["goal_ms"] = 1e3 / checked.source.fps + 1e3 * checked.head.bus.period
        report.update(json_ready(fields))
        report["fidelity"] = (
            follow_fidelity(session.servo_map, recording) if recording is not None else None
        )
        report = dict(json_ready(report))
        written = False
        if opts.report is not None:
            try:
                write_report(opts.report, report)
                written = True
            except OutputError as exc:
                errors.append(str(exc))
    if errors and (error is None or isinstance(error, OutputError)):
        error = OutputError("; ".join(errors))
    if (session.signals_deferred or deferred.received) and not isinstance(error, KeyboardInterrupt):
        error = KeyboardInterrupt()  # asked to stop during the shutdown: exit as interrupted
    return MimicResult(report, error, recording, samples, errors, written)
