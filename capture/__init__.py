"""Lip trajectories from front-view video by template matching (paper §4).

>>> from capture import load_templates, capture_video
>>> result = capture_video("take1.mp4", load_templates("templates/"))
>>> result.to_csv("take1.csv")   # t, the four parameters, match_score; one row a frame

:mod:`capture.templates` reads and writes template sets (mouth images + parameter CSV),
:mod:`capture.track` finds and matches the mouth (OpenCV normalized cross-correlation),
:mod:`capture.video` runs it over a video. numpy and OpenCV only: nothing of ``face`` or
``controller`` (``talkinghead templates`` renders a set from the project's head).
"""

import os

# FFmpeg inside OpenCV prints its own diagnostics ("moov atom not found") to stderr; bad
# input gets one line of ours instead. Read when OpenCV loads, so set before any cv2 import.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

from capture.templates import CaptureError, TemplateSet, load_templates, save_templates
from capture.track import MouthTracker, smooth
from capture.video import SCORE_COLUMN, Capture, capture_video, frames

__all__ = [
    "SCORE_COLUMN",
    "Capture",
    "CaptureError",
    "MouthTracker",
    "TemplateSet",
    "capture_video",
    "frames",
    "load_templates",
    "save_templates",
    "smooth",
]
