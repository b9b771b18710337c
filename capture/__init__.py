"""Measuring a real face on video: face landmarks (default) or the paper's templates (§4).

>>> from capture import capture_faces
>>> track, speaker = capture_faces("take1.mp4")   # MediaPipe Face Mesh, normalized
>>> track.to_csv("take1.csv")   # t, the four parameters, five expressions, confidence

>>> from capture import FaceCapture               # frame by frame (a camera)
>>> FaceCapture().process(frame_bgr)              # FrameResult(params={...}) or None

Landmarks: :mod:`capture.detector` (the detector ABC, MediaPipe), :mod:`capture.landmarks`
(head pose taken out, raw measures), :mod:`capture.normalize` (the speaker's rest and range),
:mod:`capture.faces` (streaming and whole videos). Templates: :mod:`capture.templates`,
:mod:`capture.track` (OpenCV normalized cross-correlation), :mod:`capture.video`. Nothing of
``face`` or ``controller`` (``talkinghead templates`` renders a set from the project's head).
"""

import os

# FFmpeg inside OpenCV prints its own diagnostics ("moov atom not found") to stderr; bad
# input gets one line of ours instead. Read when OpenCV loads, so set before any cv2 import.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

from capture.detector import DETECTORS, LandmarkDetector, MediaPipeFaceMesh, make_detector
from capture.faces import (
    CONFIDENCE_COLUMN,
    FaceCapture,
    FaceTrack,
    FrameMeasure,
    FrameResult,
    capture_faces,
    fit_speaker,
    measure_video,
)
from capture.landmarks import MEASURES
from capture.normalize import OUTPUTS, SpeakerNormalizer
from capture.templates import CaptureError, TemplateSet, load_templates, save_templates
from capture.track import MouthTracker, smooth
from capture.video import SCORE_COLUMN, Capture, capture_video, frames

__all__ = [
    "CONFIDENCE_COLUMN",
    "DETECTORS",
    "MEASURES",
    "OUTPUTS",
    "SCORE_COLUMN",
    "Capture",
    "CaptureError",
    "FaceCapture",
    "FaceTrack",
    "FrameMeasure",
    "FrameResult",
    "LandmarkDetector",
    "MediaPipeFaceMesh",
    "MouthTracker",
    "SpeakerNormalizer",
    "TemplateSet",
    "capture_faces",
    "capture_video",
    "fit_speaker",
    "frames",
    "load_templates",
    "make_detector",
    "measure_video",
    "save_templates",
    "smooth",
]
