"""``talkinghead say`` end to end: text → sentences → timeline → servos, audio, video, report.

Synthesis runs in a producer thread, one sentence at a time, so playback of sentence n
overlaps synthesis of sentence n+1. With the port ``sim`` the simulator is started
in-process on a pty and the real dynamixel-sdk connects to it, exactly as to an adapter.
Torque is left as ``on_exit`` says on a normal end and on Ctrl-C, as ``on_fault`` says
after a bus fault or an exception; the report is written in every case.
"""

from __future__ import annotations

import contextlib
import logging
import re
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np

from controller.audio import AudioSink, WavSink, choose_sink, write_wav
from controller.bus import BusDisconnected, BusError
from controller.config import HeadConfig, load_head
from controller.dynamixel import DynamixelBus
from controller.mapping import ServoMap
from controller.mirror import measured_trajectory, tracking_report
from controller.player import Player, Recording
from controller.report import build_report, write_report
from controller.safety import SafetyLimiter
from controller.timeline import Timeline
from synthesis.types import Trajectory

log = logging.getLogger(__name__)

SIM_LATENCY_MS = 8.0
"""Receive allowance on the simulator's pty: no USB latency timer to wait for."""

SYNTH_FPS = 100.0
"""Trajectory frame rate asked of the model; the player interpolates between frames."""

VIDEO_FPS = 25.0


def split_sentences(text: str) -> list[str]:
    """Sentences of ``text``: split after . ! ? (and …) and at newlines; empty ones dropped."""
    parts = re.split(r"(?<=[.!?…])\s+|\n+", text.strip())
    return [p.strip() for p in parts if p and p.strip()]


@dataclass
class SayOptions:
    """Inputs of one ``say`` run (``text`` xor ``trajectory``)."""

    text: str | None = None
    trajectory: Path | None = None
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
    sim_options: dict[str, Any] = field(default_factory=dict)


@dataclass
class SayResult:
    """The report, and the error that ended the run early (``None`` if it finished)."""

    report: dict[str, Any]
    error: BaseException | None = None
    recording: Recording | None = None
    timeline: Timeline | None = None


def _produce(
    timeline: Timeline,
    opts: SayOptions,
    clock: Callable[[], float],
    start_clock: list[float],
    period: float,
) -> None:
    """Producer thread: synthesize sentence by sentence onto the timeline."""
    try:
        if opts.trajectory is not None:
            timeline.append(Trajectory.from_csv(opts.trajectory))
            timeline.close()
            return
        from synthesis.models import load_model
        from synthesis.pipeline import text_to_utterance

        model = load_model(opts.model, trust=opts.trust_model)
        for sentence in split_sentences(opts.text or ""):
            utterance = text_to_utterance(sentence, opts.language)
            trajectory = model.trajectory(utterance, fps=SYNTH_FPS)
            # Playing already? Then this sentence cannot start in the past.
            now = clock()
            not_before = now - start_clock[0] + period if start_clock else 0.0
            timeline.append(trajectory, utterance, not_before, ready=now)
    except BaseException as exc:
        timeline.close(exc)
        return
    timeline.close()


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """Treat SIGTERM like Ctrl-C inside ``say`` so the exit action still runs."""

    def handler(_sig: int, _frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    try:
        old = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


@contextlib.contextmanager
def _quick_thread_switches(enabled: bool) -> Iterator[None]:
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


def _start_sim(head: HeadConfig, options: dict[str, Any]) -> tuple[Any, HeadConfig]:
    """Start the simulator for ``head``'s file (its ``[sim]`` table: faults, wire timing).

    Returns the running server and the head re-pointed at its pty, with the receive
    allowance of a pty (no USB latency timer).
    """
    from sim import PtyServer

    server = PtyServer.from_head(head.source, **options)
    path = server.start()
    latency = min(head.bus.latency_timer_ms, SIM_LATENCY_MS)
    return server, head.with_bus(port=path, latency_timer_ms=latency)


@contextlib.contextmanager
def connected(
    head: HeadConfig, port: str | None = None, *, setup: bool = True
) -> Iterator[DynamixelBus]:
    """A bus to ``head`` on ``port`` (default the head's; ``sim`` starts the simulator).

    With ``setup`` the servos are checked and their limits written (:meth:`connect`).
    On leaving, the port is closed with torque left as it is, and the simulator stopped.
    """
    port = port or head.bus.port
    server = None
    if port == "sim":
        server, head = _start_sim(head, {})
        port = head.bus.port
    try:
        bus = DynamixelBus(head, port, torque_off_on_close=False)
        try:
            if setup:
                bus.connect()
            yield bus
        finally:
            bus.close()
    finally:
        if server is not None:
            server.stop()


def _apply_exit(
    action: str, player: Player | None, bus: DynamixelBus | None, gone: bool = False
) -> str:
    """Leave the head as ``action`` says; returns what was done."""
    if bus is None:
        return "none (no bus)"
    if gone:
        with contextlib.suppress(BusError):
            bus.close(torque_off=False)
        return f"{action} not possible: the bus is gone"
    try:
        if action == "neutral" and player is not None:
            reached = player.move_to(player.limiter.neutral.astype(np.float64))
            bus.close(torque_off=False)
            return "neutral" if reached else "neutral (not reached in time)"
        bus.close(torque_off=action == "torque_off")
        return action
    except BusError as exc:
        with contextlib.suppress(BusError):
            bus.close(torque_off=False)
        return f"{action} failed: {exc}"


MIRRORS = ("both", "commanded", "measured")
WINDOWS = ("measured", "commanded")


def _open_window(
    mode: str, servo_map: ServoMap
) -> tuple[Any, Callable[[np.ndarray, np.ndarray], None]]:
    """A live window of the virtual head, and the player's per-frame hook that feeds it.

    ``measured`` shows the digital twin: the present positions read back, through the
    inverse map; ``commanded`` shows what the servos were told.
    """
    from face import load_default_head
    from face.window import LiveWindow

    try:
        window = LiveWindow(load_default_head(), title=f"talkinghead say ({mode})")
    except RuntimeError as exc:
        raise ValueError(f"--window: {exc}") from None

    def on_frame(commanded: np.ndarray, measured: np.ndarray) -> None:
        if mode == "commanded":
            window.show(commanded)
            return
        valid = np.isfinite(measured)
        ticks = np.where(valid, measured, 0.0)[None]
        window.show(servo_map.inverse(ticks, commanded[None], valid)[0])

    return window, on_frame


def _write_video(
    path: Path,
    timeline: Timeline,
    measured: Trajectory | None,
    audio_path: Path | None,
    mirror: str = "both",
) -> dict[str, Any]:
    """Render the virtual head: commanded, measured (the servos' twin), or side by side.

    Video frame k is at k / VIDEO_FPS on the same timeline as the audio and servo frames;
    the measured trajectory is resampled there from the servo frame times.
    """
    from face.video import write_video

    commanded = timeline.sample(VIDEO_FPS)
    shown: list[tuple[str, Trajectory]] = []
    if mirror in ("both", "commanded") or measured is None:
        shown.append(("commanded", commanded))
    if mirror in ("both", "measured") and measured is not None:
        shown.append(
            (
                "measured (servos)",
                Trajectory(commanded.times, measured.at(commanded.times), measured.names),
            )
        )
    write_video(
        path, [t for _, t in shown], audio_path, fps=VIDEO_FPS, labels=[n for n, _ in shown]
    )
    import imageio_ffmpeg

    frames, _secs = imageio_ffmpeg.count_frames_and_secs(str(path))
    return {"video_s": frames / VIDEO_FPS, "video_frames": frames, "frame_s": 1.0 / VIDEO_FPS}


def say(opts: SayOptions, clock: Callable[[], float] = time.monotonic) -> SayResult:
    """Run one ``say``; never raises for a bus fault (the result carries it)."""
    t_start = clock()
    if (opts.text is None) == (opts.trajectory is None):
        raise ValueError("give either TEXT or --trajectory IN.csv, not both or neither")
    if opts.mirror not in MIRRORS:
        raise ValueError(f"--mirror {opts.mirror!r}: use one of {', '.join(MIRRORS)}")
    if opts.window is not None and opts.window not in WINDOWS:
        raise ValueError(f"--window {opts.window!r}: use one of {', '.join(WINDOWS)}")
    if opts.text is not None and not split_sentences(opts.text):
        raise ValueError("TEXT is empty; give something to say")
    head = load_head(opts.head)
    if opts.trajectory is not None:
        Trajectory.from_csv(opts.trajectory)  # a bad file fails here, before anything moves
    port = opts.bus or head.bus.port
    servo_map = ServoMap(head.servos)
    limiter = SafetyLimiter(head.servos)
    timeline = Timeline()
    start_clock: list[float] = []
    producer = threading.Thread(
        target=_produce,
        args=(timeline, opts, clock, start_clock, head.bus.period),
        name="synthesis",
        daemon=True,
    )
    producer.start()
    # While the first sentence is synthesized, and before anything moves: a window that
    # cannot open is bad input, not a bus fault.
    window, on_frame = _open_window(opts.window, servo_map) if opts.window else (None, None)

    server: Any = None
    bus: DynamixelBus | None = None
    player: Player | None = None
    sink: AudioSink | None = None
    recording: Recording | None = None
    error: BaseException | None = None
    ended = "finished"
    exit_done = "none"
    tmpdir = tempfile.TemporaryDirectory(prefix="talkinghead-")
    audio_path = opts.audio or (Path(tmpdir.name) / "audio.wav" if opts.video else None)
    video_info: dict[str, Any] | None = None
    sim_stats: Any = None
    bus_info: dict[str, Any] = {"port": port, "kind": "sim" if port == "sim" else "serial"}
    try:
        with _sigterm_as_interrupt(), _quick_thread_switches(port == "sim"):
            try:
                if port == "sim":
                    server, head = _start_sim(head, opts.sim_options)
                    bus_info["pty"] = head.bus.port
                else:
                    head = head.with_port(port)
                bus = DynamixelBus(
                    head, torque_off_on_close=head.bus.on_exit == "torque_off", clock=clock
                )
                bus_info.update(baudrate=head.bus.baudrate, latency_ms=head.bus.latency_timer_ms)
                bus.connect()
                bus_info["limits_written"] = list(bus.limits_written)
                states = bus.read_states()
                limiter.reset([states[n].position if n in states else np.nan for n in head.names])
                bus.set_torque(True)
                player = Player(head, bus, servo_map, limiter, clock=clock, on_frame=on_frame)
                recording = player.recording
                sink = choose_sink(audio_path, opts.sink)
                if not timeline.wait_first(timeout=120.0):
                    raise timeline.error or RuntimeError("synthesis produced nothing")
                t0 = clock()
                start_clock.append(t0)
                sink.start(timeline)
                log.info("playback started on %s (audio: %s)", head.bus.port, sink.choice.kind)
                player.play(timeline, t0)
                sink.stop()
                if timeline.error is not None:
                    raise timeline.error
                exit_done = _apply_exit(head.bus.on_exit, player, bus)
            except KeyboardInterrupt as exc:
                ended, error = "interrupted", exc
                exit_done = _apply_exit(head.bus.on_exit, player, bus)
            except BaseException as exc:
                ended, error = ("bus_fault" if isinstance(exc, BusError) else "error"), exc
                gone = isinstance(exc, BusDisconnected)
                exit_done = _apply_exit(head.bus.on_fault, player, bus, gone)
            finally:
                if sink is not None:
                    sink.stop()
                if server is not None:
                    sim_stats = server.stop()
        # The WAV sink has written the file already; after a sound card, record it too.
        if audio_path is not None and timeline.segments and not isinstance(sink, WavSink):
            write_wav(audio_path, timeline.audio(), timeline.sample_rate)
        measured = measured_trajectory(servo_map, recording) if recording else None
        if opts.video is not None and ended != "interrupted" and timeline.segments:
            try:
                video_info = _write_video(opts.video, timeline, measured, audio_path, opts.mirror)
            except Exception as exc:  # the report must still be written
                error = error or exc
                ended = ended if ended != "finished" else "video_failed"
    finally:
        tmpdir.cleanup()
        if window is not None:
            window.close()
    first = recording.first_frame_clock if recording else None
    report = build_report(
        timeline=timeline,
        language=opts.language,
        recording=recording,
        limiter=limiter,
        faults=bus.faults if bus else None,
        lost=bus.lost if bus else (),
        tracking=tracking_report(servo_map, recording) if recording else None,
        audio_sink=(
            {"kind": sink.choice.kind, "reason": sink.choice.reason, "device": sink.choice.device}
            if sink
            else None
        ),
        time_to_first_motion=None if first is None else first - t_start,
        video=video_info,
        bus=bus_info,
        exit_info={"ended": ended, "action": exit_done},
        error=None if error is None else f"{type(error).__name__}: {error}",
        sim_stats=_jsonable(sim_stats),
        t_start=t_start,
        window=None if window is None else {"mode": opts.window, "draws": window.draws},
    )
    if opts.report is not None:
        write_report(opts.report, report)
    return SayResult(report, error, recording, timeline)


def _jsonable(stats: Any) -> Any:
    if stats is None or isinstance(stats, dict | list | str | int | float):
        return stats
    if hasattr(stats, "as_dict"):
        return stats.as_dict()
    if hasattr(stats, "__dataclass_fields__"):
        from dataclasses import asdict

        return asdict(stats)
    return repr(stats)
