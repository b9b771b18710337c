"""``talkinghead say`` as a short composition of the stages.

:func:`check_say_inputs` refuses bad input before anything is touched; a :class:`SayRun`
then holds one run's parts: synthesis (:class:`~talkinghead.stages.producer.SynthesisProducer`),
the bus (:class:`~talkinghead.stages.bus.BusSession`), playback
(:func:`~talkinghead.stages.playback.play_utterance`), the outputs (audio file, video,
window; :mod:`talkinghead.stages.outputs`) and the report (:mod:`talkinghead.report`),
which is written in every case. :func:`say` chains them for one utterance.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from controller.bus import BusError
from controller.config import HeadConfig, load_head
from controller.goalplan import GoalPlan
from controller.mapping import ServoMap
from controller.mirror import measured_trajectory, tracking_report
from controller.player import Recording
from synthesis.timeline import Timeline
from synthesis.types import Trajectory
from talkinghead.atomic import OutputError, replacing, temp_beside
from talkinghead.progress import Progress, Ticker
from talkinghead.report import Counters, build_report, jsonable, plan_fields, write_report
from talkinghead.signals import interrupts_noted, signals_deferred
from talkinghead.stages.audio import WavWriter, choose_sink
from talkinghead.stages.bus import BusSession, run_ended
from talkinghead.stages.outputs import MIRRORS, WINDOWS, open_window, write_video
from talkinghead.stages.playback import FIRST_SENTENCE_TIMEOUT_S, play_utterance
from talkinghead.stages.producer import SynthesisProducer
from talkinghead.validate import (
    check_language,
    check_output,
    check_text,
    read_trajectory,
)

log = logging.getLogger(__name__)


@dataclass
class SayOptions:
    """Inputs of one ``say`` run (``text`` xor ``trajectory``; with ``speech``, the recorded
    voice that says ``text``: :mod:`talkinghead.stages.speech`)."""

    text: str | None = None
    trajectory: Path | None = None
    speech: Path | None = None
    language: str = "cs"
    model: str | None = None
    trust_model: bool = False  # let a pickle/joblib model file load (it can run code)
    head: Path | None = None
    bus: str | None = None
    video: Path | None = None
    audio: Path | None = None
    report: Path | None = None
    sink: str = "auto"
    mirror: str = "both"  # video: "commanded", "measured" (the digital twin) or "both"
    window: str | None = None  # live window: "measured", "commanded", or None for none
    plan: bool = True  # plan goals within the servos' limits (False: lead times, limiter)
    sim_options: dict[str, Any] = field(default_factory=dict)


@dataclass
class SayResult:
    """The report, and the error that ended the run early (``None`` if it finished)."""

    report: dict[str, Any]
    error: BaseException | None = None
    recording: Recording | None = None
    timeline: Timeline | None = None
    output_errors: list[str] = field(default_factory=list)  # outputs not written, and why
    report_written: bool = False


@dataclass
class SayInputs:
    """What ``say`` checked before touching anything: the head, the input, the outputs."""

    head: HeadConfig
    trajectory: Trajectory | None
    model: Any
    voice: Any = None  # talkinghead.stages.speech.Voice: the recording, aligned to its text


def check_say_inputs(opts: SayOptions) -> SayInputs:
    """Refuse bad input before the bus is touched: every check of ``say`` is here."""
    if (opts.text is None) == (opts.trajectory is None):
        raise ValueError("give either TEXT or --trajectory IN.csv, not both or neither")
    if opts.mirror not in MIRRORS:
        raise ValueError(f"--mirror {opts.mirror!r}: use one of {', '.join(MIRRORS)}")
    if opts.window is not None and opts.window not in WINDOWS:
        raise ValueError(f"--window {opts.window!r}: use one of {', '.join(WINDOWS)}")
    check_output(opts.video, "--video", (".mp4",))
    check_output(opts.audio, "--audio", (".wav",))
    check_output(opts.report, "--report", (".json",))
    head = load_head(opts.head)
    trajectory, model, voice = None, None, None
    if opts.trajectory is not None:
        trajectory = read_trajectory(opts.trajectory)
    elif opts.speech is not None:  # aligned now: a wrong text is refused before the bus
        from synthesis.models import load_model
        from talkinghead.stages.speech import load_voice

        check_language(opts.language)
        model = load_model(opts.model, trust=opts.trust_model)
        voice = load_voice(opts.speech, opts.text or "", opts.language)
    else:
        check_language(opts.language)
        check_text(opts.text or "", language=opts.language)
        from synthesis.models import load_model

        model = load_model(opts.model, trust=opts.trust_model)
    return SayInputs(head, trajectory, model, voice)


def _finish_audio(writer: WavWriter | None, errors: list[str]) -> bool:
    """Close the audio file; False (and the reason in ``errors``) if it could not be written."""
    if writer is None:
        return False
    try:
        writer.finish()
    except OutputError as exc:
        errors.append(str(exc))
        return False
    return True


def render_video(
    path: Path,
    mirror: str,
    timeline: Timeline,
    measured: Trajectory | None,
    audio: Path | None,
    *,
    blink: bool = True,
) -> dict[str, Any]:
    """Render the video into a file beside ``path`` and rename it into place; a SIGINT
    or SIGTERM meanwhile raises ``KeyboardInterrupt`` and leaves no file."""
    with interrupts_noted() as noted:
        log.info("rendering video %s", path)
        try:
            with replacing(path, "video") as tmp, Progress("video", unit="frames") as bar:
                info = write_video(tmp, timeline, measured, audio, mirror, bar.update, blink)
                if noted.interrupted:  # the renderer swallowed it: stop all the same
                    raise KeyboardInterrupt
        except Exception:
            # An interrupt that lands in a library (a lazy import cut short, say) can
            # surface as another error: it is still the interrupt.
            if noted.interrupted:
                raise KeyboardInterrupt from None
            raise
    return info


def _played(
    recording: Recording, timeline: Timeline
) -> Callable[[], tuple[float, float | None, str | None]]:
    """The playback's progress for a :class:`~talkinghead.progress.Ticker`: seconds of servo
    frames sent of the seconds synthesized so far."""

    def poll() -> tuple[float, float | None, str | None]:
        played = float(recording.times[-1]) if len(recording.times) else 0.0
        note = None if timeline.closed else "synthesizing"
        return max(0.0, played), timeline.end or None, note

    return poll


class SayRun:
    """One ``say`` run: its parts, built from checked inputs, and what became of each.

    :func:`say` calls :meth:`prepare`, :meth:`wait_first`, :meth:`play`, :meth:`end`,
    :meth:`finish_audio`, :meth:`video`, :meth:`cleanup` and :meth:`finish`, in that order.
    """

    def __init__(
        self,
        opts: SayOptions,
        inputs: SayInputs,
        t_start: float,
        clock: Callable[[], float],
        sleep: Callable[[float], None],
    ) -> None:
        head = inputs.head
        self.opts = opts
        self.t_start = t_start
        self.clock = clock
        self.voice = inputs.voice
        # Sentences whose audio every reader (WAV file, sound card) has passed are dropped.
        self.timeline = Timeline(keep_audio=False)
        # Without a sound card the audio goes to --audio, only into the video, or nowhere: said.
        into_video = f"the video {opts.video}" if opts.video is not None else None
        self.sink = choose_sink(opts.audio, opts.sink, elsewhere=into_video)
        self.sink.bind(self.timeline)
        self.plan = GoalPlan(head, ServoMap(head.servos)) if opts.plan else None
        self.producer = SynthesisProducer(
            self.timeline,
            text=opts.text if self.voice is None else None,
            trajectory=inputs.trajectory,
            utterance=None if self.voice is None else self.voice.utterance,
            language=opts.language,
            model=inputs.model,
            period=head.bus.period,
            clock=clock,
            on_append=None if self.plan is None else self.plan.extend,
        )
        self.session = BusSession(
            head, opts.bus, sim_options=opts.sim_options, clock=clock, sleep=sleep
        )
        self.recording: Recording | None = None
        self.window: Any = None
        self.error: BaseException | None = None
        self.ended = "finished"
        self.errors: list[str] = []  # outputs not written, and why
        self.video_info: dict[str, Any] | None = None
        self.audio_ok = False
        self.audio_path: Path | None = opts.audio
        self.audio_tmp: Path | None = None
        self.writer: WavWriter | None = None

    def prepare(self) -> Callable[..., None] | None:
        """Open the audio file and the window, start synthesis; the window's frame callback.

        Before anything moves: a window that cannot open is bad input, not a bus fault."""
        opts = self.opts
        if opts.video is not None and self.audio_path is None:  # the video's sound track
            self.audio_path = self.audio_tmp = temp_beside(opts.video.with_suffix(".wav"))
        if self.audio_path:
            self.writer = WavWriter(self.audio_path, self.timeline).start()
        self.producer.start()
        on_frame = None
        if opts.window:
            self.window, on_frame = open_window(opts.window, self.session.servo_map)
        return on_frame

    def wait_first(self) -> None:
        """Wait for the first sentence: one that cannot be synthesized is bad input (raised);
        a Ctrl-C meanwhile ends the run before the bus (nothing to undo)."""
        try:
            ready = self.timeline.wait_first(timeout=FIRST_SENTENCE_TIMEOUT_S)
        except KeyboardInterrupt as exc:
            ready, self.error = True, exc
        if not ready:
            raise self.timeline.error or RuntimeError("synthesis produced nothing")

    def play(self, on_frame: Callable[..., None] | None) -> None:
        """Bring the bus up, play the utterance, apply the exit policy; the error that ended
        it is kept (:attr:`error`), not raised."""
        try:
            if self.error is None:
                with self.session as session:
                    player = session.player(on_frame, self.plan)
                    self.recording = player.recording
                    progress = _played(self.recording, self.timeline)
                    with Ticker(Progress("say", unit="s"), progress):
                        play_utterance(player, self.timeline, self.producer, self.sink, self.clock)
        except BaseException as exc:
            self.error = exc
        finally:
            self.producer.stop()

    def end(self, interrupted: bool) -> None:
        """Settle the run's error and how it ended (:func:`~talkinghead.stages.bus.run_ended`)."""
        self.error, self.ended = run_ended(self.session, self.error, interrupted)

    @property
    def interrupted(self) -> bool:
        """Ended by an interrupt, or one came while the exit policy ran."""
        return self.ended == "interrupted" or bool(self.session.signals_deferred)

    def finish_audio(self) -> None:
        """Close the audio file (a failure is one of :attr:`errors`)."""
        self.audio_ok = _finish_audio(self.writer, self.errors)

    def video(self, path: Path) -> None:
        """Render the video to ``path``; a failure or an interrupt is the report's to say."""
        rec = self.recording
        measured = measured_trajectory(self.session.servo_map, rec) if rec else None
        audio = self.audio_path if self.audio_ok else None
        try:
            self.video_info = render_video(path, self.opts.mirror, self.timeline, measured, audio)
        except KeyboardInterrupt as exc:  # stops the video, not the report
            self.error, self.ended = self.error or exc, "interrupted"
            self.errors.append(f"video {path} not written: interrupted")
        except Exception as exc:  # the report must still be written
            self.error = self.error or exc
            self.errors.append(f"video {path} not written: {exc}")
            self.ended = self.ended if self.ended != "finished" else "video_failed"

    def cleanup(self) -> None:
        """Release what the run holds, whatever happened."""
        self.session.release_guardian()  # a bus that never came up (bad input, Ctrl-C before)
        self.producer.stop()
        if self.writer is not None:
            self.writer.abort()  # no-op after finish: removes only a temporary file
        if self.audio_tmp is not None:
            self.audio_tmp.unlink(missing_ok=True)
        if self.window is not None:
            self.window.close()

    def report(self, signals: list[str]) -> dict[str, Any]:
        """The run's report (:mod:`talkinghead.report`)."""
        opts, session, rec, error, sink = (
            self.opts,
            self.session,
            self.recording,
            self.error,
            self.sink,
        )
        producer = self.producer
        return build_report(
            timeline=self.timeline,
            language=opts.language,
            recording=rec,
            # From the session's opening until after its exit policy: the bus's whole life.
            counters=Counters.take(session.limiter, session.bus),
            tracking=tracking_report(session.servo_map, rec) if rec else None,
            audio_sink={
                "kind": sink.choice.kind,
                "reason": sink.choice.reason,
                "device": sink.choice.device,
            },
            video=self.video_info,
            bus=session.bus_info,
            exit_info={"ended": self.ended, "action": session.exit_action},
            error=None if error is None else f"{type(error).__name__}: {error}",
            torque=session.exit_outcome,
            sim_stats=jsonable(session.sim_stats),
            t_start=self.t_start,
            window=None
            if self.window is None
            else {"mode": opts.window, "draws": self.window.draws},
            synthesis={
                "skipped": producer.skipped,
                "lookahead": producer.lookahead,
                "most_ahead": producer.most_ahead,
            },
            outputs={
                "audio": str(opts.audio) if opts.audio is not None and self.audio_ok else None,
                "video": str(opts.video) if self.video_info is not None else None,
                "errors": list(self.errors),
            },
            signals_deferred=signals,
            ending_fault=(error.kind, str(error)) if isinstance(error, BusError) else None,
            speech=None if self.voice is None else self.voice.report(),
            **plan_fields(self.plan, session.servo_map, rec, self.timeline),
        )

    def finish(self, signals: list[str]) -> SayResult:
        """Build and write the report (not to be interrupted either); the run's result."""
        errors = self.errors
        if errors and self.error is None:
            self.error = OutputError("; ".join(errors))
        with signals_deferred() as deferred:
            report = self.report(signals)
            written = False
            if self.opts.report is not None:
                try:
                    write_report(self.opts.report, report)
                    written = True
                except OutputError as exc:
                    errors.append(str(exc))
        error = self.error
        if errors and (error is None or isinstance(error, OutputError)):
            error = OutputError("; ".join(errors))  # every output that failed, in one line
        if (signals or deferred.received) and not isinstance(error, KeyboardInterrupt):
            error = KeyboardInterrupt()  # asked to stop during the shutdown: exit as interrupted
        return SayResult(
            report,
            error,
            self.recording,
            self.timeline,
            output_errors=errors,
            report_written=written,
        )


def say(
    opts: SayOptions,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> SayResult:
    """Run one ``say``; never raises for a bus fault or an output that failed (the result
    carries it). Bad input raises ``ValueError`` before anything is touched. ``clock`` and
    ``sleep`` pace it (tests run it on a simulator's own clock, ``tests/harness/sim_time.py``)."""
    t_start = clock()
    run = SayRun(opts, check_say_inputs(opts), t_start, clock, sleep)
    run.session.spawn_guardian()  # it loads while the first sentence is synthesized
    try:
        with interrupts_noted() as noted:
            on_frame = run.prepare()
            run.wait_first()
            run.play(on_frame)
        run.end(noted.interrupted)
        with signals_deferred() as deferred:
            run.finish_audio()
        if opts.video is not None and not (run.interrupted or deferred.interrupted):
            run.video(opts.video)
        if run.errors and run.ended == "finished":
            run.ended = "output_failed"
    finally:
        run.cleanup()
    return run.finish([*run.session.signals_deferred, *deferred.received])
