"""Video export: H.264 MP4 at 25 fps with the speech audio muxed in (imageio-ffmpeg).

Frame k shows the head at t = k / fps on the audio's clock (audio start is t = 0). With audio
the video has ``round(audio_seconds * fps)`` frames, so the two end within half a frame of
each other. Several trajectories are rendered side by side in one frame, e.g. the commanded
articulation next to the one measured back from the servos.

Rendering and encoding run as a pipeline: this thread renders frame k + 1 while a writer
thread labels frame k and hands it to ffmpeg (its own process, encoding frame k - 1), so a
clip takes about as long as its slowest stage rather than the sum of them. Automatic blinks
(:func:`face.expressions.blink_track`, seeded) are laid over the trajectory's own ``blink``
where the head has that parameter; ``blink=False`` leaves them out and nothing else changes.
"""

from __future__ import annotations

import logging
import queue
import re
import subprocess
import threading
import time
import wave
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import imageio_ffmpeg
import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw, ImageFont

from face.model import FaceModel
from synthesis.frontend.wav import write_wav as write_wav  # the one WAV writer, re-exported
from synthesis.types import Trajectory

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class VideoInfo:
    """What :func:`write_video` wrote: frame count, rate, size, and the durations in seconds."""

    path: Path
    frames: int
    fps: float
    width: int
    height: int
    video_s: float
    audio_s: float | None
    timings: dict[str, float] = field(default_factory=dict)
    """Seconds spent per stage: the renderer's (deform, normals, upload, raster, readback),
    ``label`` and ``encode`` (the writer thread's time handing frames to ffmpeg, which the
    renderer does not wait for) and ``wall`` for the whole clip."""


def audio_duration(path: str | Path) -> float:
    """Length in seconds of an audio file (WAV read directly, anything else through ffmpeg)."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"audio file {p} does not exist")
    try:
        with wave.open(str(p), "rb") as w:
            return w.getnframes() / float(w.getframerate())
    except (wave.Error, EOFError):
        secs = probe(p).get("audio_s")
        if secs is None:
            raise ValueError(f"audio file {p} has no audio stream ffmpeg can read") from None
        return secs


_TIME = re.compile(r"time=(\d+):(\d+):(\d+(?:\.\d+)?)")


def _decoded_seconds(path: Path, stream: str) -> float | None:
    cmd = [
        imageio_ffmpeg.get_ffmpeg_exe(),
        "-hide_banner",
        "-nostdin",
        "-i",
        str(path),
        "-map",
        f"0:{stream}:0",
        "-f",
        "null",
        "-",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    found = _TIME.findall(proc.stderr)
    if proc.returncode != 0 or not found:
        return None
    h, m, s = found[-1]
    return int(h) * 3600 + int(m) * 60 + float(s)


def probe(path: str | Path) -> dict[str, float | None]:
    """Decoded durations of a media file's streams: ``video_s``, ``frames``, ``fps``, ``audio_s``.

    Streams are decoded to a null sink with the ffmpeg binary of imageio-ffmpeg, so the
    durations are what a player gets, not what the container header claims.
    """
    p = Path(path)
    frames, secs = imageio_ffmpeg.count_frames_and_secs(str(p))
    fps = frames / secs if secs > 0 else None
    return {
        "frames": float(frames),
        "video_s": float(secs),
        "fps": fps,
        "audio_s": _decoded_seconds(p, "a"),
    }


FONT_FILES = (
    "DejaVuSans.ttf",
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "LiberationSans-Regular.ttf",
)
"""Fonts tried in turn for labels (they cover IPA and Czech); Pillow's own font is the fallback."""


def font(size: int) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    """A label font at ``size`` pixels with IPA and Czech letters where the system has one."""
    for name in FONT_FILES:
        try:
            return ImageFont.truetype(name, size)
        except OSError:
            continue
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow before 10.1 has only the bitmap font
        return ImageFont.load_default()


def label_image(image: NDArray[np.uint8], text: str, size: int = 18) -> NDArray[np.uint8]:
    """``image`` (h, w, 3) with ``text`` written in its top-left corner on a dark band."""
    pil = Image.fromarray(image)
    draw = ImageDraw.Draw(pil)
    face = font(size)
    box = draw.textbbox((0, 0), text, font=face)
    draw.rectangle((0, 0, box[2] + 12, box[3] + 10), fill=(20, 22, 26))
    draw.text((6, 4), text, fill=(235, 235, 235), font=face)
    return np.asarray(pil)


X264_PRESET = "veryfast"
"""x264's preset: a talking head at 640x480 is small, and the faster presets keep the encoder
from being the slow stage of the pipeline on a 2-core machine."""
QUEUE_FRAMES = 4
"""Frames in flight between the renderer and the writer thread."""


def write_video(
    path: str | Path,
    trajectories: Sequence[Trajectory],
    audio: str | Path | None = None,
    fps: float = 25.0,
    labels: Sequence[str] | None = None,
    width: int = 640,
    height: int = 480,
    *,
    head: FaceModel | None = None,
    view: str = "front",
    samples: int = 0,
    progress: Callable[[int, int], None] | None = None,
    blink: bool = True,
    seed: int = 0,
) -> VideoInfo:
    """Render ``trajectories`` side by side to an H.264 MP4 at ``path``, with ``audio`` muxed.

    Each trajectory gets a panel of ``width`` x ``height`` pixels (the frame is
    ``len(trajectories) * width`` wide), labelled with ``labels`` when given. ``audio`` is a
    sound file (WAV) whose start is t = 0; without it the video runs to the end of the
    longest trajectory. ``head`` defaults to :func:`face.load_default_face`. ``samples`` is
    the renderer's multisampling (off by default: at 25 fps it is not seen, and it halves
    the rendering time on a software renderer). ``blink`` adds automatic blinks, the same
    ones (``seed``) in every panel.
    """
    from face.animator import Animator
    from face.default_head import load_default_face

    trajs = list(trajectories)
    out = _check_video_args(path, trajs, fps, labels, width, height)
    audio_s = audio_duration(audio) if audio is not None else None
    if audio_s is not None:
        n_frames = max(1, round(audio_s * fps))
    else:
        n_frames = int(np.floor(max(t.duration for t in trajs) * fps + 1e-9)) + 1
    head = head if head is not None else load_default_face()
    anim = Animator(head)
    times = np.arange(n_frames) / float(fps)
    params = [anim.params_from_trajectory(t, times) for t in trajs]
    if blink and "blink" in anim.parameters:
        _blink_lids(params, anim.parameters.index("blink"), times, seed, n_frames / float(fps))
    out.parent.mkdir(parents=True, exist_ok=True)
    writer = _open_writer(out, (width * len(trajs), height), fps, audio)
    start = time.perf_counter()
    panel = _Panels(head, anim, width, height, view, samples)
    timings = _render_and_encode(writer, panel, params, n_frames, labels, progress)
    timings["wall"] = time.perf_counter() - start
    return VideoInfo(
        out,
        n_frames,
        float(fps),
        width * len(trajs),
        height,
        n_frames / float(fps),
        audio_s,
        timings,
    )


def _check_video_args(
    path: str | Path,
    trajs: list[Trajectory],
    fps: float,
    labels: Sequence[str] | None,
    width: int,
    height: int,
) -> Path:
    """``path`` as a Path, once every argument of :func:`write_video` is checked."""
    if not trajs or not all(isinstance(t, Trajectory) for t in trajs):
        raise ValueError("write_video needs one or more synthesis.types.Trajectory objects")
    if labels is not None and len(labels) != len(trajs):
        raise ValueError(f"labels has {len(labels)} entries for {len(trajs)} trajectories")
    if not (isinstance(fps, int | float) and 1 <= fps <= 240):
        raise ValueError(f"fps must be a number in [1, 240], got {fps!r}")
    for name, value in (("width", width), ("height", height)):
        if not isinstance(value, int) or value < 16 or value % 2:
            raise ValueError(
                f"{name} must be an even pixel count >= 16 (H.264 needs even sizes), got {value!r}"
            )
    out = Path(path)
    if out.suffix.lower() != ".mp4":
        raise ValueError(f"video path {out} must end in .mp4")
    return out


def _blink_lids(
    params: list[NDArray[np.float64]],
    column: int,
    times: NDArray[np.float64],
    seed: int,
    duration: float,
) -> None:
    """Lay the automatic blinks over each trajectory's own ``blink`` column, in place."""
    from face.expressions import blink_track

    lids = blink_track(times, seed=seed, duration=duration)
    for p in params:
        p[:, column] = np.maximum(p[:, column], lids)


def _open_writer(
    out: Path, size: tuple[int, int], fps: float, audio: str | Path | None
) -> Generator[None, NDArray[np.uint8] | None, None]:
    """imageio-ffmpeg's frame writer for an H.264 MP4 (with AAC audio from ``audio``), primed."""
    output_params = ["-preset", X264_PRESET]
    kwargs: dict[str, object] = {
        "fps": fps,
        "codec": "libx264",
        "pix_fmt_out": "yuv420p",
        "macro_block_size": 1,
        "quality": 7,
    }
    if audio is not None:
        kwargs.update(audio_path=str(audio), audio_codec="aac")
        output_params += ["-ar", "48000"]
    kwargs["output_params"] = output_params
    writer = imageio_ffmpeg.write_frames(str(out), size, ffmpeg_log_level="error", **kwargs)
    writer.send(None)
    return writer


@dataclass(frozen=True)
class _Panels:
    """What the renderer of :func:`write_video` is built from."""

    head: FaceModel
    animator: Any
    width: int
    height: int
    view: str
    samples: int


def _render_and_encode(
    writer: Generator[None, NDArray[np.uint8] | None, None],
    panel: _Panels,
    params: list[NDArray[np.float64]],
    n_frames: int,
    labels: Sequence[str] | None,
    progress: Callable[[int, int], None] | None,
) -> dict[str, float]:
    """Render the frames and encode them on a writer thread (``QUEUE_FRAMES`` in flight);
    closes ``writer``, raises what the writer thread raised, returns the stage timings."""
    from face.render import Renderer

    frames: queue.Queue[list[NDArray[np.uint8]] | None] = queue.Queue(maxsize=QUEUE_FRAMES)
    spent = {"label": 0.0, "encode": 0.0}
    failure: list[BaseException] = []

    def write() -> None:
        try:
            while (panels := frames.get()) is not None:
                t0 = time.perf_counter()
                if labels is not None:
                    panels = [
                        label_image(img, lab) for img, lab in zip(panels, labels, strict=True)
                    ]
                frame = np.ascontiguousarray(np.concatenate(panels, axis=1))
                t1 = time.perf_counter()
                writer.send(frame)
                spent["label"] += t1 - t0
                spent["encode"] += time.perf_counter() - t1
        except BaseException as exc:  # reported in the caller's thread below
            failure.append(exc)
            while frames.get() is not None:  # drain, so the renderer never blocks on put
                pass

    thread = threading.Thread(target=write, name="video-writer", daemon=True)
    thread.start()
    try:
        with Renderer(
            panel.head,
            panel.width,
            panel.height,
            view=panel.view,
            animator=panel.animator,
            samples=panel.samples,
        ) as renderer:
            try:
                for k in range(n_frames):
                    frames.put([renderer.render(p[k]) for p in params])
                    if progress is not None:
                        progress(k + 1, n_frames)
                    if failure:
                        break
            finally:
                frames.put(None)
                thread.join()
            timings = dict(renderer.timings)
    finally:
        writer.close()
    if failure:
        raise failure[0]
    timings.update(spent)
    return timings
