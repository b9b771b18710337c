"""Clips for the ``mimic`` and live-capture tests, made from a shared GRID clip with OpenCV
(mp4v): the same face with a stretch of frames blanked (no face there), repeated to last
longer, or a clip of blank frames only; and :class:`ClipCamera`, the FAKE camera playing the
clip at a camera's pace."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from capture import frames

SAMPLES = Path(__file__).resolve().parents[2].parent / "shared" / "video-samples"
CLIP = SAMPLES / "bbaf2n.mpg"
GREY = 96


def _writer(dst: Path, fps: float, size: tuple[int, int]):  # type: ignore[no-untyped-def]
    import cv2

    return cv2.VideoWriter(str(dst), cv2.VideoWriter.fourcc(*"mp4v"), fps, size)


def edited_clip(
    src: Path, dst: Path, *, blank: tuple[int, int] | None = None, repeat: int = 1
) -> Path:
    """``src`` played ``repeat`` times, the frames ``blank`` = [first, stop) of each pass
    replaced by a plain grey frame."""
    import cv2

    cap = cv2.VideoCapture(str(src))
    fps = cap.get(cv2.CAP_PROP_FPS) or 25.0
    images = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        images.append(frame)
    cap.release()
    h, w = images[0].shape[:2]
    writer = _writer(dst, fps, (w, h))
    try:
        for _ in range(repeat):
            for i, frame in enumerate(images):
                if blank is not None and blank[0] <= i < blank[1]:
                    frame = np.full_like(frame, GREY)
                writer.write(frame)
    finally:
        writer.release()
    return dst


def blank_clip(dst: Path, n: int = 20, size: tuple[int, int] = (320, 240)) -> Path:
    """``n`` grey frames at 25 fps: a readable video with no face in it."""
    writer = _writer(dst, 25.0, size)
    try:
        for _ in range(n):
            writer.write(np.full((size[1], size[0], 3), GREY, np.uint8))
    finally:
        writer.release()
    return dst


def clip_frames() -> list[np.ndarray]:
    """The shared clip's frames (BGR)."""
    _fps, stream = frames(CLIP)
    return list(stream)


class ClipCamera:
    """FAKE of ``cv2.VideoCapture(N)`` (no camera here): ``images`` (the shared clip's frames,
    over and over), each ``read`` blocking until the next frame's time at 25 fps, as a
    camera's does; ``stall_after`` frames in, it stops delivering (an unplugged camera)."""

    def __init__(self, images: list[np.ndarray], stall_after: int | None = None) -> None:
        self.frames = images
        self.i = 0
        self.t0: float | None = None
        self.stall_after = stall_after
        self.released = False

    def isOpened(self) -> bool:  # OpenCV's name
        return True

    def set(self, prop: int, value: float) -> bool:
        return True

    def get(self, prop: int) -> float:
        return 0.0  # like many USB cameras: no rate reported

    def read(self) -> tuple[bool, np.ndarray | None]:
        if self.stall_after is not None and self.i >= self.stall_after:
            time.sleep(0.01)
            return False, None
        if self.t0 is None:
            self.t0 = time.monotonic()
        wait = self.t0 + self.i / 25.0 - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        frame = self.frames[self.i % len(self.frames)]
        self.i += 1
        return True, frame

    def release(self) -> None:
        self.released = True
