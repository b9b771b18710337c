"""Face landmark detectors: a small ABC, its registry, and MediaPipe Face Mesh.

A detector takes one BGR frame (h, w, 3) uint8 and gives the face's landmarks as an array
(478, 3) in pixels (x right, y down, z toward the camera negative, in x's scale), or ``None``
when it sees no face. :class:`MediaPipeFaceMesh` wraps ``mediapipe.solutions.face_mesh``
(``mediapipe==0.10.14``, whose wheel bundles its models: it runs offline) in video mode, so
each frame's search starts from the last frame's face.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import re
import sys
import tempfile
import time
import warnings
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from capture.reference import N_LANDMARKS
from capture.templates import CaptureError

QUIET_S = 3.0
"""stderr is held aside from a MediaPipe detector's start until its first frame with a face (both
models have started then), its first frame after this many seconds, or its close (see
:class:`_Silencer`)."""

MIN_SIDE = 32
"""Frames smaller than this (pixels, either side) cannot show a measurable face."""


def check_frame(frame: NDArray[np.generic], source: str = "frame") -> NDArray[np.uint8]:
    """``frame`` as a C-contiguous (h, w, 3) uint8 BGR image; ``CaptureError`` naming
    ``source`` if it is not one or too small to hold a face."""
    arr = np.asarray(frame)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
        raise CaptureError(f"{source}: need an (h, w, 3) uint8 BGR image, got {arr.dtype} "
                           f"{arr.shape}")  # fmt: skip
    h, w = arr.shape[:2]
    if min(h, w) < MIN_SIDE:
        raise CaptureError(
            f"{source} is {w}x{h} pixels; a face needs at least {MIN_SIDE}x{MIN_SIDE} "
            f"(record at 640x480 or re-encode the video larger)"
        )
    return np.ascontiguousarray(arr)


class LandmarkDetector(ABC):
    """Finds one face's landmarks in a frame."""

    name: ClassVar[str]

    @classmethod
    @abstractmethod
    def is_available(cls) -> bool:
        """Whether the detector's package is installed."""

    @abstractmethod
    def detect(self, frame: NDArray[np.uint8]) -> NDArray[np.float64] | None:
        """Landmarks (478, 3) in pixels of the BGR ``frame`` (h, w, 3), or ``None``."""

    def close(self) -> None:  # noqa: B027 (optional hook: most detectors hold nothing)
        """Release what the detector holds."""

    def reset(self) -> None:  # noqa: B027 (optional hook: most detectors keep no state)
        """Forget the frames seen: the next one is searched for as if it were the first."""

    def __enter__(self) -> LandmarkDetector:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


NOTES = re.compile(
    rb"^(?:[IWEF]\d{4} |INFO: Created TensorFlow Lite|WARNING: All log messages before absl)"
)
"""MediaPipe's start-up notes: absl/glog lines (``W0000 00:00:...``), TensorFlow Lite's
delegate, absl's note about its own logging."""


class _Silencer:
    """File descriptor 2 held aside until :meth:`stop`, then given back with what was written
    meanwhile, less MediaPipe's start-up notes (:data:`NOTES`): its C++ threads print those
    (TensorFlow Lite's delegate, absl's logging) when a graph starts and each model first
    runs, not inside any one call. Nothing else written to stderr meanwhile (by any thread)
    is lost; it comes out when the silencer stops."""

    def __init__(self) -> None:
        self._saved: int | None = None
        self._held: Any = None
        self.started = time.monotonic()
        try:
            sys.stderr.flush()
            saved = os.dup(2)
        except (OSError, ValueError):  # no stderr to silence
            return
        self._held = tempfile.TemporaryFile()  # noqa: SIM115 (held until stop)
        os.dup2(self._held.fileno(), 2)
        self._saved = saved

    def stop(self) -> None:
        """Give stderr back, with the lines held meanwhile that are not notes (idempotent)."""
        if self._saved is None:
            return
        with contextlib.suppress(OSError, ValueError):
            sys.stderr.flush()
        os.dup2(self._saved, 2)
        os.close(self._saved)
        self._saved = None
        held, self._held = self._held, None
        held.seek(0)
        kept = [line for line in held.read().splitlines(keepends=True) if not NOTES.match(line)]
        held.close()
        if kept:
            with contextlib.suppress(OSError):
                os.write(2, b"".join(kept))


class MediaPipeFaceMesh(LandmarkDetector):
    """MediaPipe's Face Mesh with refined landmarks (lips, eyes, irises), one face.

    stderr is held aside from the start (or a :meth:`reset`) until the first frame with a
    face (every model has run then) or ``QUIET_S``, and given back without the graph's
    start-up notes (:class:`_Silencer`).

    The legacy graph gives no per-frame score: its face-presence score only decides, at
    ``min_tracking_confidence``, whether the face is still tracked or searched for again;
    capture rates each frame's landmarks itself (:mod:`capture.landmarks`).
    """

    name = "mediapipe"

    def __init__(
        self,
        static_image_mode: bool = False,
        min_detection_confidence: float = 0.5,
        min_tracking_confidence: float = 0.5,
    ) -> None:
        for label, value in (
            ("min_detection_confidence", min_detection_confidence),
            ("min_tracking_confidence", min_tracking_confidence),
        ):
            if not 0.0 <= value <= 1.0:
                raise CaptureError(f"{label} must be in [0, 1], got {value}")
        self.static_image_mode = static_image_mode
        self.min_detection_confidence = min_detection_confidence
        self.min_tracking_confidence = min_tracking_confidence
        os.environ.setdefault("GLOG_minloglevel", "2")
        self._silencer: _Silencer | None = _Silencer()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                from mediapipe.python.solutions import face_mesh

                self._mesh: Any = face_mesh.FaceMesh(
                    static_image_mode=static_image_mode,
                    max_num_faces=1,
                    refine_landmarks=True,
                    min_detection_confidence=min_detection_confidence,
                    min_tracking_confidence=min_tracking_confidence,
                )
        except BaseException:
            self._unsilence()
            raise

    @classmethod
    def is_available(cls) -> bool:
        return importlib.util.find_spec("mediapipe") is not None

    def detect(self, frame: NDArray[np.uint8]) -> NDArray[np.float64] | None:
        import cv2

        if self._mesh is None:
            raise CaptureError("the MediaPipe detector was closed; make a new one")
        img = check_frame(frame)
        rgb = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
        with warnings.catch_warnings():
            # protobuf 4 warns about an API MediaPipe 0.10.14 uses, once per frame.
            warnings.filterwarnings("ignore", message="SymbolDatabase.GetPrototype")
            try:
                result = self._mesh.process(rgb)
            except BaseException:
                self._unsilence()
                raise
        faces = result.multi_face_landmarks
        # Both models have started once a face is found: their notes are over.
        if self._silencer is not None and (
            faces or time.monotonic() - self._silencer.started > QUIET_S
        ):
            self._unsilence()
        if not faces:
            return None
        h, w = img.shape[:2]
        pts = np.array([(p.x, p.y, p.z) for p in faces[0].landmark], dtype=np.float64)
        if pts.shape != (N_LANDMARKS, 3):
            raise CaptureError(f"MediaPipe gave {pts.shape[0]} landmarks, expected {N_LANDMARKS}")
        # Normalized x by the width, y by the height; z is in x's scale.
        return pts * np.array([w, h, w], dtype=np.float64)

    def reset(self) -> None:
        """Start the graph afresh (its tracking forgotten). Its models note their start on
        stderr again at the next frames: held aside until the next face, as at the start."""
        if self._mesh is None:
            raise CaptureError("the MediaPipe detector was closed; make a new one")
        if self._silencer is None:
            self._silencer = _Silencer()
        self._mesh.reset()

    def _unsilence(self) -> None:
        if self._silencer is not None:
            self._silencer.stop()
            self._silencer = None

    def __del__(self) -> None:
        # A detector dropped without close() must not leave stderr silenced.
        if getattr(self, "_silencer", None) is not None:
            self._unsilence()

    def close(self) -> None:
        # Closing a graph that has seen no frame still starts its models (and their notes):
        # stderr is given back only after it.
        if self._mesh is not None:
            self._mesh.close()
            self._mesh = None
        self._unsilence()


DETECTORS: dict[str, type[LandmarkDetector]] = {MediaPipeFaceMesh.name: MediaPipeFaceMesh}
"""Detectors by name."""


def make_detector(name: str = "mediapipe", **options: Any) -> LandmarkDetector:
    """A detector by name; ``CaptureError`` naming the fix if it is unknown or missing."""
    try:
        cls = DETECTORS[name]
    except KeyError:
        raise CaptureError(
            f"unknown landmark detector {name!r}; choose one of {', '.join(DETECTORS)}"
        ) from None
    if not cls.is_available():
        raise CaptureError(
            f"landmark detector {name!r} is not installed; run make install (it installs "
            f"mediapipe==0.10.14 beside the project's OpenCV)"
        )
    return cls(**options)
