"""The output stage of one utterance: the live window and the video.

The audio sinks and the streaming WAV writer are in :mod:`talkinghead.audio`, the report in
:mod:`talkinghead.report`, atomic file writing in :mod:`talkinghead.atomic`. Video frame k
is at k / VIDEO_FPS on the same timeline as the audio and the servo frames.
"""

from __future__ import annotations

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


def open_window(
    mode: str, servo_map: ServoMap
) -> tuple[Any, Callable[[np.ndarray, np.ndarray], None]]:
    """A live window of the virtual head, and the player's per-frame hook that feeds it.

    ``measured`` shows the digital twin: the present positions read back, through the
    inverse map; ``commanded`` shows what the servos were told. A window that cannot open
    is a ``ValueError`` (bad input: no display).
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


def write_video(
    path: Path,
    timeline: Timeline,
    measured: Trajectory | None,
    audio_path: Path | None,
    mirror: str = "both",
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Render the virtual head: commanded, measured (the servos' twin), or side by side.

    The measured trajectory is resampled onto the video frame times from the servo frame
    times; ``progress(frames done, frames)`` as frames render. Returns the report's video
    timeline fields.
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
    )
    import imageio_ffmpeg

    frames, _secs = imageio_ffmpeg.count_frames_and_secs(str(path))
    return {"video_s": frames / VIDEO_FPS, "video_frames": frames, "frame_s": 1.0 / VIDEO_FPS}
