"""Live faces: frames as a camera delivers them, and each one's parameters as soon as it is read.

A :class:`FrameSource` delivers frames on a clock into a :class:`NewestFrame` slot, which
keeps only the newest: a frame the reader had no time for is replaced (counted as dropped),
never queued, so the face read is always the most recent one the source has.

- :class:`CameraSource`: an OpenCV camera (``cv2.VideoCapture(N)``), read by a grabber
  thread as fast as the camera delivers.
- :class:`VideoFileSource`: a video file played at its own frame rate, as a camera would
  deliver it (frame ``i`` at ``t0 + i / fps``); when decoding falls behind, the frames whose
  time has passed are skipped (a camera does not wait either).

:class:`LiveFaces` is the reader: a thread that takes the newest frame, measures and
normalizes its face (:func:`read_face` with a :class:`capture.faces.FaceCapture`, here or in a
worker process: :mod:`capture.worker`) and hands a :class:`FaceSample` to a callback.
Opening a source reads its first frame, so a camera that does not open or a file that is not
a video is a :class:`~capture.templates.CaptureError` before anything else starts.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from capture.detector import LandmarkDetector, check_frame
from capture.faces import FaceCapture
from capture.normalize import OUTPUTS
from capture.templates import CaptureError
from capture.video import frames

log = logging.getLogger(__name__)

DEFAULT_CAMERA_FPS = 30.0
"""The rate assumed for a camera that does not report one (many USB cameras report 0)."""

CAMERA_GIVES_UP_S = 2.0
"""A camera that delivers no frame for this long has stopped (unplugged, taken by another
program): the run ends with that error."""

STATUSES = ("face", "no_face", "warmup")
"""A sample's status: a face followed, no face in the frame, or a face seen while the speaker's
rest and range are still being learned (not followed yet)."""


@dataclass(frozen=True, eq=False)
class Frame:
    """Frame ``index`` of a source (0, 1, ... in delivery order, gaps where frames were
    skipped), the ``delivered`` clock time it became available, and its BGR ``image``."""

    index: int
    delivered: float
    image: NDArray[np.uint8]


class NewestFrame:
    """A one-frame mailbox between a source (``put``) and a reader (``take``).

    ``put`` replaces a frame the reader has not taken (``dropped`` counts those); ``take``
    blocks until a frame is there or the slot is closed. Thread safe.
    """

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._frame: Frame | None = None
        self._closed = False
        self.dropped = 0
        self.error: BaseException | None = None

    def put(self, frame: Frame) -> None:
        """Offer ``frame``; an untaken older one is dropped."""
        with self._cond:
            if self._closed:
                return
            if self._frame is not None:
                self.dropped += 1
            self._frame = frame
            self._cond.notify_all()

    def take(self, timeout: float | None = None) -> Frame | None:
        """The newest frame (removed from the slot); ``None`` once closed and empty, or when
        ``timeout`` seconds pass without one."""
        with self._cond:
            self._cond.wait_for(lambda: self._frame is not None or self._closed, timeout)
            frame, self._frame = self._frame, None
            return frame

    def close(self, error: BaseException | None = None) -> None:
        """No more frames (``error``: why the source stopped); wakes the reader."""
        with self._cond:
            self._closed = True
            if error is not None and self.error is None:
                self.error = error
            self._cond.notify_all()

    @property
    def closed(self) -> bool:
        """True once the source has stopped."""
        with self._cond:
            return self._closed


class FrameSource(ABC):
    """Frames on a clock. Opening reads (and checks) the first frame; :meth:`start` delivers
    frames into a slot from ``t0`` in a thread of its own until :meth:`stop`, the source's
    end, or ``until`` (clock time); the slot is closed then (with the error, if one ended it).

    Attributes: ``fps`` (frames a second), ``size`` (width, height), ``name`` (for messages),
    ``first`` (the first frame, read on opening), ``delivered`` and ``skipped`` (frames the
    source passed over because their time had gone).
    """

    kind: str = "source"

    def __init__(self, name: str, fps: float, first: NDArray[np.uint8], clock: Callable[[], float]):
        self.name = name
        self.fps = float(fps)
        self.first = first
        self.size = (int(first.shape[1]), int(first.shape[0]))
        self.clock = clock
        self.delivered = 0
        self.skipped = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._slot: NewestFrame | None = None
        self.t0 = 0.0
        self.until: float | None = None

    def start(self, slot: NewestFrame, t0: float, until: float | None = None) -> None:
        """Deliver frames into ``slot`` from clock time ``t0`` (until ``until``, if given)."""
        if self._thread is not None:
            raise RuntimeError(f"{self.name} is already started")
        self._slot, self.t0, self.until = slot, float(t0), until
        self._thread = threading.Thread(
            target=self._deliver, name=f"{self.kind}-frames", daemon=True
        )
        self._thread.start()

    def _deliver(self) -> None:
        assert self._slot is not None
        try:
            self.run(self._slot)
        except BaseException as exc:  # the reader ends the run with it
            self._slot.close(exc)
            return
        self._slot.close()

    @abstractmethod
    def run(self, slot: NewestFrame) -> None:
        """Put frames into ``slot`` until stopped, the end, or ``until``; raise what ended it."""

    def _past_until(self, t: float) -> bool:
        return self.until is not None and t >= self.until

    def stop(self) -> None:
        """Stop delivering, wait for the thread and release the source (idempotent)."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self.release()

    def release(self) -> None:  # noqa: B027 (optional hook)
        """Let the device or file go."""

    def describe(self) -> dict[str, Any]:
        """The report's ``input`` fields of the source."""
        return {
            "kind": self.kind,
            "name": self.name,
            "fps": self.fps,
            "size": list(self.size),
            "delivered": self.delivered,
            "skipped": self.skipped,
        }


class VideoFileSource(FrameSource):
    """A video file standing in for a camera: frame ``i`` delivered at ``t0 + i / fps``."""

    kind = "video"

    def __init__(self, path: str | Path, *, clock: Callable[[], float] = time.monotonic):
        p = Path(path)
        if p.exists() and not p.is_file():
            raise CaptureError(f"video {p} is not a regular file; give a video file or --camera N")
        fps, stream = frames(p)
        first = next(stream, None)
        if first is None:
            raise CaptureError(f"video {p} has no frame a decoder can read; is it a video?")
        check_frame(first, f"video {p}")
        self.path = p
        self._stream: Iterator[NDArray[np.uint8]] = stream
        super().__init__(str(p), fps, first, clock)

    def run(self, slot: NewestFrame) -> None:
        img: NDArray[np.uint8] | None = self.first
        i = 0
        while img is not None and not self._stop.is_set():
            due = self.t0 + i / self.fps
            if self._past_until(due):
                return
            delay = due - self.clock()
            if delay > 0 and self._stop.wait(delay):
                return
            slot.put(Frame(i, max(due, self.clock()), img))
            self.delivered += 1
            img, i = next(self._stream, None), i + 1
            # Decoding fell behind the frame rate: the frames whose time is over are passed.
            while img is not None and self.clock() > self.t0 + (i + 1) / self.fps:
                img, i = next(self._stream, None), i + 1
                self.skipped += 1

    def release(self) -> None:
        close = getattr(self._stream, "close", None)
        if close is not None:
            close()  # the generator's finally releases the capture


def _quiet_opencv() -> None:
    """OpenCV's own warnings (a camera index with no device) are not for the user: one line of
    ours says it."""
    import cv2

    with contextlib.suppress(AttributeError):  # a build without the logging utilities
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)


class CameraSource(FrameSource):
    """Camera ``index`` through OpenCV, read by a grabber thread as fast as it delivers.

    ``opener`` makes the capture object (default ``cv2.VideoCapture``); a test may give one
    that plays frames at a camera's pace where no camera exists.
    """

    kind = "camera"

    def __init__(
        self,
        index: int,
        *,
        clock: Callable[[], float] = time.monotonic,
        opener: Callable[[int], Any] | None = None,
    ) -> None:
        import cv2

        if not isinstance(index, int) or index < 0:
            raise CaptureError(f"--camera {index!r}: give a camera number, 0 for the first")
        if opener is None:
            _quiet_opencv()
            opener = cv2.VideoCapture
        cap = opener(index)
        if not cap.isOpened():
            raise CaptureError(
                f"camera {index} cannot be opened (no /dev/video{index}, or another program "
                f"holds it); name another with --camera N, or give a VIDEO file"
            )
        cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # the driver's queue would add its frames' age
        ok, first = cap.read()
        if not ok or first is None:
            cap.release()
            raise CaptureError(f"camera {index} opens but gives no frame; check its cable and "
                               f"that no other program uses it")  # fmt: skip
        first = check_frame(first, f"camera {index}")
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        if not (math.isfinite(fps) and 1.0 <= fps <= 240.0):
            fps = DEFAULT_CAMERA_FPS
        self._cap = cap
        super().__init__(f"camera {index}", fps, first, clock)

    def run(self, slot: NewestFrame) -> None:
        i = 0
        last_ok = self.clock()
        while not self._stop.is_set():
            if self._past_until(self.clock()):
                return
            ok, img = self._cap.read()
            now = self.clock()
            if not ok or img is None:
                if now - last_ok > CAMERA_GIVES_UP_S:
                    raise CaptureError(f"{self.name} stopped delivering frames for "
                                       f"{CAMERA_GIVES_UP_S:g} s (unplugged?)")  # fmt: skip
                self._stop.wait(0.01)
                continue
            last_ok = now
            slot.put(Frame(i, now, np.asarray(img, dtype=np.uint8)))
            self.delivered += 1
            i += 1

    def release(self) -> None:
        self._cap.release()


def first_face(path: str | Path, detector: LandmarkDetector) -> int | None:
    """The index of the first frame of the video at ``path`` that shows a face, ``None`` if
    none does (every frame read: the whole file only when no face is in it)."""
    _fps, stream = frames(path)
    try:
        for i, img in enumerate(stream):
            if detector.detect(check_frame(img, f"video {path}, frame {i}")) is not None:
                return i
    finally:
        stream.close()  # type: ignore[attr-defined]
    return None


@dataclass(frozen=True, eq=False)
class FaceSample:
    """One frame read: its source ``index``, the clock times it was ``delivered`` and its
    parameters ``ready``, the parameters (len(OUTPUTS),) (``None`` without a face),
    ``status`` (:data:`STATUSES`) and the face's ``confidence`` (0 without one)."""

    index: int
    delivered: float
    ready: float
    values: NDArray[np.float64] | None
    status: str
    confidence: float

    @property
    def followed(self) -> NDArray[np.float64] | None:
        """The parameters the head follows: the face's, or ``None`` (no face, warm-up)."""
        return self.values if self.status == "face" else None


FaceRead = tuple[NDArray[np.float64] | None, str, float]
"""One frame's parameters (len(OUTPUTS),) (``None`` without a face), status and confidence."""


def read_face(capture: FaceCapture, image: NDArray[np.uint8], warmup_frames: int) -> FaceRead:
    """One frame's face through ``capture`` (its normalizer adapting first, if it does):
    ``warmup`` while an adapting normalizer has learned from fewer than ``warmup_frames``
    confident frames. The per-frame work of :class:`LiveFaces`, in this process or in
    :mod:`capture.worker`'s."""
    m = capture.measure(image)
    if m is None:
        return None, "no_face", 0.0
    values, status = None, "face"
    result = capture.normalize(m)
    if result is not None:
        values = np.array([result.params[n] for n in OUTPUTS], dtype=np.float64)
    if result is None or (capture.adapt and capture.learned_frames < warmup_frames):
        status = "warmup"
    return values, status, m.confidence


class FaceReader(Protocol):
    """A capture that runs elsewhere (:class:`capture.worker.FaceWorker`): what
    :class:`LiveFaces` asks of it."""

    adapt: bool

    @property
    def learned_frames(self) -> int:
        """How many frames the speaker's rest and range are learned from."""

    def read_face(self, image: NDArray[np.uint8], warmup_frames: int) -> FaceRead:
        """As :func:`read_face`."""


class LiveFaces:
    """The reader thread: the newest frame of ``source`` through ``capture``, each result to
    ``on_sample``; ``on_end(error)`` once the source is done (``None``) or failed.

    ``capture`` is a :class:`~capture.faces.FaceCapture` (measured in this thread) or a
    :class:`FaceReader` such as :class:`capture.worker.FaceWorker`, whose process does the
    measuring: this thread then only waits for it, and a servo loop in this process keeps
    its timing (MediaPipe holds the GIL for tens of milliseconds a frame). One frame is in
    the worker at a time; the ones that arrive meanwhile replace each other in the slot.

    With an adapting normalizer (no calibration), frames are ``warmup`` until the speaker's
    rest and range are learned from ``warmup_frames`` confident frames; after that the
    normalizer goes on adapting (its window: the last ``SpeakerNormalizer.window`` frames).
    """

    def __init__(
        self,
        source: FrameSource,
        capture: FaceCapture | FaceReader,
        on_sample: Callable[[FaceSample], None],
        on_end: Callable[[BaseException | None], None] | None = None,
        *,
        warmup_frames: int = 0,
    ) -> None:
        if warmup_frames < 0:
            raise CaptureError(f"warmup_frames must be >= 0, got {warmup_frames}")
        self.source = source
        self.capture = capture
        self.on_sample = on_sample
        self.on_end = on_end
        self.warmup_frames = int(warmup_frames)
        self.slot = NewestFrame()
        self.processed = 0
        self.counts = dict.fromkeys(STATUSES, 0)
        self.error: BaseException | None = None
        self._thread: threading.Thread | None = None

    def start(self, t0: float, until: float | None = None) -> None:
        """Start the source at clock time ``t0`` and the reader."""
        self.source.start(self.slot, t0, until)
        self._thread = threading.Thread(target=self._read, name="live-faces", daemon=True)
        self._thread.start()

    def read(self, frame: Frame) -> FaceSample:
        """One frame's sample (the normalizer adapting first, if it does)."""
        if isinstance(self.capture, FaceCapture):
            values, status, conf = read_face(self.capture, frame.image, self.warmup_frames)
        else:
            values, status, conf = self.capture.read_face(frame.image, self.warmup_frames)
        return FaceSample(frame.index, frame.delivered, self.source.clock(), values, status, conf)

    def _read(self) -> None:
        error: BaseException | None = None
        try:
            while (frame := self.slot.take()) is not None:
                sample = self.read(frame)
                self.processed += 1
                self.counts[sample.status] += 1
                self.on_sample(sample)
            error = self.slot.error
        except BaseException as exc:  # ends the run; the caller reports it
            error = exc
        finally:
            self.error = error
            self.slot.close()
            if self.on_end is not None:
                self.on_end(error)

    def stop(self) -> None:
        """Stop the source and the reader (idempotent); waits for both."""
        self.slot.close()
        self.source.stop()
        if self._thread is not None:
            self._thread.join(timeout=10.0)

    @property
    def dropped(self) -> int:
        """Frames delivered that the reader never took (a newer one replaced them)."""
        return self.slot.dropped
