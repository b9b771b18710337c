"""Clips for the ``mimic`` tests, made from a shared GRID clip with OpenCV (mp4v): the same
face with a stretch of frames blanked (no face there), repeated to last longer, or a clip of
blank frames only."""

from __future__ import annotations

from pathlib import Path

import numpy as np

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
