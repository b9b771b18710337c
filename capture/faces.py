"""Landmark capture: a face on video (or live, frame by frame) to the Trajectory's parameters.

>>> from capture import FaceCapture
>>> live = FaceCapture()                      # MediaPipe Face Mesh; normalization adapts
>>> result = live.process(frame_bgr)          # one frame in ...
>>> result.params if result else "no face"    # ... {lip_opening: ..., ..., smile: ...} out

:func:`capture_faces` runs a whole video: every frame measured (:mod:`capture.landmarks`),
smoothed within each run of frames that show a face, normalized for the speaker
(:mod:`capture.normalize`, fitted on the recording itself or on a calibration clip). Frames
without a face keep NaN and are reported (:meth:`FaceTrack.missing_spans`); the CSV has no
row for them, so nothing downstream reads an invented value as measured.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from capture import landmarks as lm
from capture.detector import LandmarkDetector, check_frame, make_detector
from capture.normalize import OUTPUTS, SpeakerNormalizer
from capture.templates import CaptureError
from capture.track import smooth
from capture.video import frames
from synthesis.types import Trajectory

FloatArray = NDArray[np.float64]

CONFIDENCE_COLUMN = "confidence"
FIT_CONFIDENCE = 0.5
"""Frames below this confidence do not teach the normalizer the speaker's rest and range."""


@dataclass(frozen=True, eq=False)
class FrameMeasure:
    """One frame's face: raw measures (len(MEASURES),), confidence in [0, 1], head angles
    (yaw, pitch, roll) in degrees, scale (pixels per reference millimetre) and the landmarks
    (478, 3) in pixels."""

    raw: FloatArray
    confidence: float
    angles: FloatArray
    scale: float
    landmarks: FloatArray


@dataclass(frozen=True, eq=False)
class FrameResult:
    """One frame's parameters (name -> value, :data:`~capture.normalize.OUTPUTS`) with its
    measure."""

    params: dict[str, float]
    measure: FrameMeasure

    @property
    def confidence(self) -> float:
        """The frame's confidence in [0, 1]."""
        return self.measure.confidence


def measure_landmarks(points: FloatArray, size: tuple[int, int]) -> FrameMeasure:
    """The measure of one face's landmarks (478, 3) in pixels of a (width, height) frame."""
    aligned, rotation, scale, rms = lm.align(points)
    return FrameMeasure(
        raw=lm.measure(aligned),
        confidence=float(lm.confidence(points, rotation, rms, size)),
        angles=lm.angles_deg(rotation),
        scale=float(scale),
        landmarks=np.asarray(points, dtype=np.float64),
    )


class FaceCapture:
    """Frame by frame: one BGR frame in, the face's parameters out (the streaming API).

    ``detector`` defaults to MediaPipe Face Mesh. ``normalizer`` is the speaker's
    (e.g. :meth:`SpeakerNormalizer.load` of a calibration); without one, a fresh
    normalizer learns the rest and range from the frames seen so far (its first seconds
    are rough).
    """

    def __init__(
        self,
        detector: LandmarkDetector | None = None,
        normalizer: SpeakerNormalizer | None = None,
    ) -> None:
        self.detector = detector if detector is not None else make_detector()
        self.adapt = normalizer is None
        self.normalizer = normalizer if normalizer is not None else SpeakerNormalizer()

    def measure(self, frame: NDArray[np.uint8]) -> FrameMeasure | None:
        """The face's measure in ``frame`` (h, w, 3) BGR uint8, or ``None`` without a face."""
        img = check_frame(frame)
        points = self.detector.detect(img)
        if points is None:
            return None
        return measure_landmarks(points, (img.shape[1], img.shape[0]))

    def process(self, frame: NDArray[np.uint8]) -> FrameResult | None:
        """The face's parameters in ``frame``, or ``None`` when it shows no face."""
        m = self.measure(frame)
        return None if m is None else self.normalize(m)

    def normalize(self, m: FrameMeasure) -> FrameResult | None:
        """One measured face's parameters (the normalizer learning from it first, when it
        adapts); ``None`` until a confident frame has set the speaker's scale."""
        if self.adapt and m.confidence >= FIT_CONFIDENCE:
            self.normalizer.partial_fit(m.raw[None, :])
        if not hasattr(self.normalizer, "zero_"):
            return None  # nothing trustworthy seen yet to set the scale from
        values = self.normalizer.transform(m.raw)
        return FrameResult(dict(zip(OUTPUTS, (float(v) for v in values), strict=True)), m)

    @property
    def learned_frames(self) -> int:
        """How many frames the speaker's rest and range are learned from (0 before any)."""
        return int(getattr(self.normalizer, "n_frames_", 0))

    def close(self) -> None:
        """Release the detector."""
        self.detector.close()

    def __enter__(self) -> FaceCapture:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True, eq=False)
class FaceTrack:
    """A video's faces: raw measures (T, len(MEASURES)), NaN where no face was found;
    ``confidence`` (T,) (0 there), head ``angles`` (T, 3) degrees, at ``fps``; ``params``
    (T, len(OUTPUTS)) once normalized (NaN without a face), ``size`` (width, height)."""

    raw: FloatArray
    confidence: FloatArray
    angles: FloatArray
    fps: float
    size: tuple[int, int]
    params: FloatArray | None = None
    landmarks: FloatArray | None = field(default=None, repr=False)

    @property
    def times(self) -> FloatArray:
        """Frame times (T,), seconds: frame i at i / fps."""
        return np.arange(self.raw.shape[0]) / self.fps

    @property
    def found(self) -> NDArray[np.bool_]:
        """Which frames (T,) show a face."""
        return np.asarray(np.all(np.isfinite(self.raw), axis=1))

    def missing_spans(self) -> list[tuple[int, int]]:
        """Runs of frames without a face, as (first, last) frame indices."""
        spans: list[tuple[int, int]] = []
        for i in np.flatnonzero(~self.found).tolist():
            if spans and spans[-1][1] == i - 1:
                spans[-1] = (spans[-1][0], i)
            else:
                spans.append((i, i))
        return spans

    def normalized(self, normalizer: SpeakerNormalizer) -> FaceTrack:
        """This track with ``params`` from ``normalizer``."""
        return FaceTrack(
            self.raw,
            self.confidence,
            self.angles,
            self.fps,
            self.size,
            normalizer.transform(self.raw),
            self.landmarks,
        )

    def _params(self) -> FloatArray:
        if self.params is None:
            raise CaptureError("the track is not normalized; call normalized(normalizer)")
        return self.params

    def trajectory(self, with_confidence: bool = False) -> Trajectory:
        """The frames with a face as a :class:`Trajectory` of :data:`OUTPUTS` (and the
        confidence); ``CaptureError`` if no frame shows one."""
        keep = self.found
        if not keep.any():
            raise CaptureError("no frame shows a face")
        values = self._params()[keep]
        names: tuple[str, ...] = OUTPUTS
        if with_confidence:
            values = np.column_stack([values, self.confidence[keep]])
            names = (*OUTPUTS, CONFIDENCE_COLUMN)
        return Trajectory(self.times[keep], values, names)

    def to_csv(self, path: str | Path) -> Path:
        """Write ``t,<OUTPUTS>,confidence``, one row a frame with a face."""
        out = Path(path)
        traj = self.trajectory(with_confidence=True)
        with out.open("w", encoding="utf-8", newline="") as fh:
            writer = csv.writer(fh, lineterminator="\n")
            writer.writerow(("t", *traj.names))
            for t, row in zip(traj.times, traj.values, strict=True):
                writer.writerow((f"{t:.6f}", *(f"{v:.5g}" for v in row)))
        return out


def _smooth_runs(raw: FloatArray, sigma: float) -> FloatArray:
    """Gaussian smoothing (sigma in frames) within each run of frames with a face."""
    out = raw.copy()
    ok = np.all(np.isfinite(raw), axis=1)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(np.int8), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        out[start:stop] = smooth(raw[start:stop], sigma)
    return out


def measure_video(
    path: str | Path,
    detector: LandmarkDetector | None = None,
    smoothing: float = 1.0,
    keep_landmarks: bool = False,
) -> FaceTrack:
    """Measure the face in every frame of the video at ``path`` (not yet normalized).

    ``smoothing`` is the Gaussian sigma (frames) applied to the raw measures within runs of
    frames with a face; ``CaptureError`` for a video that cannot be read, has no frames or
    frames too small for a face.
    """
    fps, stream = frames(path)
    det = detector
    raws: list[FloatArray] = []
    confs: list[float] = []
    angles: list[FloatArray] = []
    points: list[FloatArray | None] = []
    size = (0, 0)
    nan_raw = np.full(len(lm.MEASURES), np.nan)
    try:
        for i, frame in enumerate(stream):
            img = check_frame(frame, f"video {path}, frame {i}")
            size = (img.shape[1], img.shape[0])
            if det is None:  # made once the first frame is known to be usable
                det = make_detector()
            found = det.detect(img)
            if found is None:
                raws.append(nan_raw)
                confs.append(0.0)
                angles.append(np.full(3, np.nan))
                points.append(None)
                continue
            m = measure_landmarks(found, size)
            raws.append(m.raw)
            confs.append(m.confidence)
            angles.append(m.angles)
            points.append(m.landmarks if keep_landmarks else None)
    finally:
        if detector is None and det is not None:
            det.close()
    if not raws:
        raise CaptureError(f"video {path} has no frames")
    kept = None
    if keep_landmarks:
        blank = np.full((lm.ref.N_LANDMARKS, 3), np.nan)
        kept = np.stack([p if p is not None else blank for p in points])
    raw = _smooth_runs(np.array(raws), smoothing)
    return FaceTrack(raw, np.array(confs), np.array(angles), fps, size, None, kept)


def fit_speaker(track: FaceTrack, normalizer: SpeakerNormalizer | None = None) -> SpeakerNormalizer:
    """A normalizer fitted on the confident frames of ``track`` (all its face frames if none
    is confident); ``CaptureError`` if no frame shows a face."""
    norm = normalizer if normalizer is not None else SpeakerNormalizer()
    found = track.found
    if not found.any():
        raise CaptureError("no frame shows a face; there is nothing to learn the speaker from")
    good = found & (track.confidence >= FIT_CONFIDENCE)
    return norm.fit(track.raw[good if good.any() else found])


def capture_faces(
    path: str | Path,
    normalizer: SpeakerNormalizer | None = None,
    detector: LandmarkDetector | None = None,
    smoothing: float = 1.0,
) -> tuple[FaceTrack, SpeakerNormalizer]:
    """Measure and normalize the video at ``path``: with ``normalizer`` (a calibration) as
    given, else fitted on this recording. Returns the normalized track and the normalizer."""
    track = measure_video(path, detector, smoothing)
    if not track.found.any():
        raise CaptureError(
            f"no face in any of the {track.raw.shape[0]} frames of {path}; film the speaker's "
            f"face from the front, well lit"
        )
    norm = normalizer if normalizer is not None else fit_speaker(track)
    return track.normalized(norm), norm
