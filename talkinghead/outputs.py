"""The output stage of one utterance: the live window and the video.

The audio sinks and the streaming WAV writer are in :mod:`talkinghead.audio`, the report in
:mod:`talkinghead.report`, atomic file writing in :mod:`talkinghead.atomic`. Video frame k
is at k / VIDEO_FPS on the same timeline as the audio and the servo frames.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from controller.mapping import ServoMap
from controller.timeline import Timeline
from synthesis.types import Trajectory

VIDEO_FPS = 25.0
MIRRORS = ("both", "commanded", "measured")
"""What a ``say`` video shows: the commanded face, the servos' measured twin, or both."""
WINDOWS = ("measured", "commanded")
"""What a live window shows."""


def add_view_options(parser: argparse.ArgumentParser) -> None:
    """``--window [measured|commanded]`` and ``--mirror both|commanded|measured``: what a live
    window and the video show (``say``, ``mimic``)."""
    parser.add_argument(
        "--window",
        nargs="?",
        const="measured",
        choices=WINDOWS,
        help="show the head live in a window (needs a display): the servos' measured twin "
        "(default) or what they were commanded",
    )
    parser.add_argument(
        "--mirror",
        choices=MIRRORS,
        default="both",
        help="video shows the commanded face, the servos' measured twin, or both side by side",
    )


def open_window(
    mode: str, servo_map: ServoMap, *, title: str = "talkinghead say", blink: bool = True
) -> tuple[Any, Callable[[np.ndarray, np.ndarray], None]]:
    """A live window of the virtual head, and the player's per-frame hook that feeds it.

    ``measured`` shows the digital twin: the present positions read back, through the
    inverse map; ``commanded`` shows what the servos were told. The map's columns are shown
    by name (the articulation, and expressions such as ``blink`` where it has them); ``blink``
    adds the window's automatic blinks. A window that cannot open is a ``ValueError`` (bad
    input: no display).
    """
    from face import load_default_head
    from face.window import LiveWindow

    head = load_default_head()
    try:
        window = LiveWindow(head, title=f"{title} ({mode})", blink=blink)
    except RuntimeError as exc:
        raise ValueError(f"--window: {exc}") from None
    # Where each of the map's columns goes in the face's parameter vector (-1: not a face's).
    where = np.array([head.parameters.index(n) if n in head.parameters else -1
                      for n in servo_map.names])  # fmt: skip
    shown = where >= 0

    def show(params: np.ndarray) -> None:
        full = np.zeros(len(head.parameters))
        full[where[shown]] = params[shown]
        window.show(full)

    def on_frame(commanded: np.ndarray, measured: np.ndarray) -> None:
        if mode == "commanded":
            show(commanded)
            return
        valid = np.isfinite(measured)
        ticks = np.where(valid, measured, 0.0)[None]
        show(servo_map.inverse(ticks, commanded[None], valid)[0])

    return window, on_frame


def write_video(
    path: Path,
    timeline: Timeline,
    measured: Trajectory | None,
    audio_path: Path | None,
    mirror: str = "both",
    progress: Callable[[int, int], None] | None = None,
    blink: bool = True,
) -> dict[str, Any]:
    """Render the virtual head: commanded, measured (the servos' twin), or side by side.

    The measured trajectory is resampled onto the video frame times from the servo frame
    times; ``progress(frames done, frames)`` as frames render; ``blink`` adds automatic
    blinks (off where the trajectory has real ones). Returns the report's video timeline
    fields.
    """
    from face.video import write_video as render_video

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
    render_video(
        path,
        [t for _, t in shown],
        audio_path,
        fps=VIDEO_FPS,
        labels=[n for n, _ in shown],
        progress=progress,
        blink=blink,
    )
    import imageio_ffmpeg

    frames, _secs = imageio_ffmpeg.count_frames_and_secs(str(path))
    return {"video_s": frames / VIDEO_FPS, "video_frames": frames, "frame_s": 1.0 / VIDEO_FPS}
