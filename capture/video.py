"""Capturing a whole video: frames through OpenCV, the tracker on each, a smoothed CSV."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from capture.detector import check_frame
from capture.templates import CaptureError, TemplateSet, to_gray
from capture.track import MouthTracker, smooth
from synthesis.types import PARAMETERS, Trajectory

SCORE_COLUMN = "match_score"


@dataclass(frozen=True, eq=False)
class Capture:
    """Per-frame parameters ``params`` (T, 4), best NCC ``scores`` (T,), at ``fps``;
    frame ``i`` is at ``i / fps`` seconds. ``boxes`` (T, 3) holds x, y and scale."""

    params: NDArray[np.float64]
    scores: NDArray[np.float64]
    fps: float
    boxes: NDArray[np.float64]

    @property
    def times(self) -> NDArray[np.float64]:
        """Frame times (T,) in seconds."""
        return np.arange(self.params.shape[0]) / self.fps

    def trajectory(self, with_score: bool = False) -> Trajectory:
        """The parameters as a :class:`Trajectory` (optionally with the score column)."""
        if not with_score:
            return Trajectory(self.times, self.params, PARAMETERS)
        values = np.column_stack([self.params, self.scores])
        return Trajectory(self.times, values, (*PARAMETERS, SCORE_COLUMN))

    def to_csv(self, path: str | Path) -> Path:
        """Write ``t,<parameters>,match_score``, one row a video frame."""
        out = Path(path)
        self.trajectory(with_score=True).to_csv(out)
        return out


def frames(path: str | Path) -> tuple[float, Iterator[NDArray[np.uint8]]]:
    """The frame rate and the BGR frames of a video file (OpenCV)."""
    import cv2

    p = Path(path)
    if not p.is_file():
        raise CaptureError(f"video {p} does not exist")
    cap = cv2.VideoCapture(str(p))
    if not cap.isOpened():
        raise CaptureError(f"video {p} cannot be opened; give an MP4 (H.264) or AVI file")
    fps = float(cap.get(cv2.CAP_PROP_FPS))
    if not (math.isfinite(fps) and 1.0 <= fps <= 1000.0):
        cap.release()
        raise CaptureError(f"video {p} has no usable frame rate ({fps}); re-encode it")

    def gen() -> Iterator[NDArray[np.uint8]]:
        try:
            while True:
                ok, frame = cap.read()
                if not ok:
                    return
                yield np.asarray(frame, dtype=np.uint8)
        finally:
            cap.release()

    return fps, gen()


def capture_video(
    path: str | Path,
    templates: TemplateSet,
    smoothing: float = 1.0,
    tracker: MouthTracker | None = None,
) -> Capture:
    """Track and match the mouth in every frame of the video at ``path``.

    ``smoothing`` is the Gaussian sigma (frames) applied to the parameters; ``tracker``
    defaults to :class:`MouthTracker` with its defaults.
    """
    fps, stream = frames(path)
    track = tracker if tracker is not None else MouthTracker(templates)
    params, scores, boxes = [], [], []
    for i, frame in enumerate(stream):
        m = track.match(to_gray(check_frame(frame, f"video {path}, frame {i}")))
        params.append(m.params)
        scores.append(m.score)
        boxes.append((m.x, m.y, m.scale))
    if not params:
        raise CaptureError(f"video {path} has no frames")
    values = smooth(np.array(params), smoothing)
    return Capture(values, np.array(scores), fps, np.array(boxes, dtype=np.float64))
