"""``mimic``'s outputs after the run: the captured parameters as CSV (capture's columns)
and the video (the commanded face | the measured twin, the input's sound muxed). Failures
are collected, never raised: the report is still written (:mod:`talkinghead.stages.mimic`)."""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from capture import OUTPUTS
from capture.stream import VideoFileSource
from controller.mirror import measured_trajectory
from controller.player import Recording
from synthesis.timeline import Timeline
from synthesis.types import Trajectory
from talkinghead.atomic import OutputError, temp_beside, write_bytes
from talkinghead.stages.bus import BusSession
from talkinghead.stages.say import render_video

if TYPE_CHECKING:  # the types only: mimic imports this module
    from talkinghead.stages.mimic import MimicOptions, SampleLog, _Checked


def captured_csv(log_: SampleLog, t0: float) -> bytes:
    """``t,<OUTPUTS>,confidence``, one row a frame read with a face (capture's columns)."""
    n = len(log_)
    values = np.asarray(log_.values)[:n]
    keep = np.all(np.isfinite(values), axis=1) if n else np.zeros(0, dtype=bool)
    t = np.asarray(log_.delivered)[:n][keep] - t0
    conf = np.asarray(log_.confidence)[:n][keep]
    lines = [",".join(("t", *OUTPUTS, "confidence"))]
    for ti, row, c in zip(t, values[keep], conf, strict=True):
        lines.append(",".join((f"{ti:.6f}", *(f"{v:.5g}" for v in row), f"{c:.3g}")))
    return ("\n".join(lines) + "\n").encode("utf-8")


def _sound_track(video: Path, beside: Path) -> Path | None:
    """The video's sound as a WAV in a hidden file beside ``beside``, or ``None`` if it has
    none (or ffmpeg cannot read it)."""
    import imageio_ffmpeg

    wav = temp_beside(beside.with_suffix(".wav"))
    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-nostdin", "-v", "error", "-y", "-i", str(video),
           "-vn", "-ac", "1", "-ar", "22050", "-f", "wav", str(wav)]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, check=False)
    if done.returncode != 0 or wav.stat().st_size <= 44:
        wav.unlink(missing_ok=True)
        return None
    return wav


def _video(
    opts: MimicOptions, checked: _Checked, rec: Recording, session: BusSession
) -> dict[str, Any]:
    """The commanded face and the measured twin side by side (the input's sound muxed)."""
    assert opts.video_out is not None
    commanded = Trajectory(np.asarray(rec.times), rec.array("commanded"), OUTPUTS)
    timeline = Timeline(names=OUTPUTS)
    timeline.append(commanded)
    timeline.close()
    measured = measured_trajectory(session.servo_map, rec)
    audio = None
    if isinstance(checked.source, VideoFileSource):
        audio = _sound_track(checked.source.path, opts.video_out)
    try:
        # The face's own blinks drive the lids: no automatic ones on top.
        return render_video(opts.video_out, opts.mirror, timeline, measured, audio, blink=False)
    finally:
        if audio is not None:
            audio.unlink(missing_ok=True)


def write_outputs(
    opts: MimicOptions,
    checked: _Checked,
    session: BusSession,
    samples: SampleLog,
    recording: Recording | None,
    t0: float,
    error: BaseException | None,
    ended: str,
    errors: list[str],
) -> tuple[BaseException | None, str, dict[str, Any] | None]:
    """Write the captured CSV and the video after the run; each failure is appended to
    ``errors`` (the report is still written). Returns the run's error, how it ended and the
    video's info (None when none was written)."""
    interrupted = ended == "interrupted" or bool(session.signals_deferred)
    video_info: dict[str, Any] | None = None
    if opts.out is not None and len(samples):
        try:
            write_bytes(opts.out, captured_csv(samples, t0), "trajectory")
        except OutputError as exc:
            errors.append(str(exc))
    played = recording is not None and recording.frames_sent >= 2
    if opts.video_out is not None and recording is not None and played and not interrupted:
        try:
            video_info = _video(opts, checked, recording, session)
        except KeyboardInterrupt as exc:
            error, ended = error or exc, "interrupted"
            errors.append(f"video {opts.video_out} not written: interrupted")
        except Exception as exc:  # the report must still be written
            error = error or exc
            errors.append(f"video {opts.video_out} not written: {exc}")
    if errors and ended == "finished":
        ended = "output_failed"
    return error, ended, video_info
