"""Reference measures to check capture against, each computed apart from capture's own path.

- :func:`landmark_gap` and :func:`nose_chin`: the issue's references, straight from the
  detector's landmarks in the image (no pose fit, no normalization): the inner-lip gap
  13-14 and the nose-tip-to-chin distance 1-152, over the outer eye corners' distance.
  Capture's ``lip_opening`` is read from the same inner-lip landmarks (13/14 with 82/87 and
  312/317), so this reference checks the pose fit and the normalization, not the landmarks.
- :func:`held_out_gap`: the inner-lip gap at landmarks capture does not read (81/178 and
  311/402, between the ones it reads and the corners).
- :func:`dark_opening`: from the image's pixels: the area inside the outer lip contour that
  is not lip-coloured (the dark mouth cavity and the teeth), over the mouth's width, i.e. the
  opening's mean height, over the outer eye corners' distance. The landmarks only say where
  the mouth is; the colour of the lips is learned per frame from the band between the outer
  and the inner contour, and a pixel counts as opening when its Lab colour lies more than
  ``z`` robust deviations from it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

OUTER_LIPS = (61, 185, 40, 39, 37, 0, 267, 269, 270, 409, 291,
              375, 321, 405, 314, 17, 84, 181, 91, 146)  # fmt: skip
INNER_LIPS = (78, 191, 80, 81, 82, 13, 312, 311, 310, 415, 308,
              324, 318, 402, 317, 14, 87, 178, 88, 95)  # fmt: skip
"""The outer and inner lip contours (MediaPipe's lip connections, chained), as polygons."""

HELD_OUT_PAIRS = ((81, 178), (311, 402))


def _eyes(points: FloatArray) -> FloatArray:
    return np.asarray(np.linalg.norm(points[..., 33, :2] - points[..., 263, :2], axis=-1))


def landmark_gap(points: FloatArray) -> FloatArray:
    """Inner-lip gap 13-14 (...,) over the eye-corner distance, of pixel landmarks
    (..., 478, 3)."""
    p = np.asarray(points, dtype=np.float64)
    return np.linalg.norm(p[..., 13, :2] - p[..., 14, :2], axis=-1) / _eyes(p)


def held_out_gap(points: FloatArray) -> FloatArray:
    """Mean inner-lip gap (...,) at :data:`HELD_OUT_PAIRS`, over the eye-corner distance."""
    p = np.asarray(points, dtype=np.float64)
    gaps = [np.linalg.norm(p[..., a, :2] - p[..., b, :2], axis=-1) for a, b in HELD_OUT_PAIRS]
    return np.asarray(np.mean(gaps, axis=0) / _eyes(p))


def nose_chin(points: FloatArray) -> FloatArray:
    """Nose tip (1) to chin (152) distance (...,) over the eye-corner distance."""
    p = np.asarray(points, dtype=np.float64)
    return np.linalg.norm(p[..., 1, :2] - p[..., 152, :2], axis=-1) / _eyes(p)


def dark_opening(frame: NDArray[np.uint8], points: FloatArray, z: float = 3.0) -> float:
    """The image-based mouth opening of one BGR ``frame`` with the face's pixel landmarks
    (478, 3) (see the module docstring); NaN if the mouth is too small to measure."""
    import cv2

    p = np.asarray(points, dtype=np.float64)
    h, w = frame.shape[:2]
    outer = np.zeros((h, w), np.uint8)
    inner = np.zeros((h, w), np.uint8)
    cv2.fillPoly(outer, [np.round(p[list(OUTER_LIPS), :2]).astype(np.int32)], 1)
    cv2.fillPoly(inner, [np.round(p[list(INNER_LIPS), :2]).astype(np.int32)], 1)
    # One pixel in from the outer contour: its edge pixels are half skin.
    outer = np.asarray(cv2.erode(outer, np.ones((3, 3), np.uint8)), dtype=np.uint8)
    band = (outer > 0) & (inner == 0)
    if band.sum() < 10 or outer.sum() < 20:
        return float("nan")
    lab = cv2.cvtColor(frame, cv2.COLOR_BGR2LAB).astype(np.float64)
    lip = lab[band]
    centre = np.median(lip, axis=0)
    spread = 1.4826 * np.median(np.abs(lip - centre), axis=0) + 1.0
    dist = np.sqrt((((lab - centre) / spread) ** 2).sum(axis=2))
    opening = (outer > 0) & (dist > z)
    width = float(np.linalg.norm(p[61, :2] - p[291, :2]))
    return float(opening.sum() / width / _eyes(p))


def correlation(a: FloatArray, b: FloatArray) -> float:
    """Pearson r of two series over the frames where both are finite (NaN if either is flat)."""
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3 or x[ok].std() == 0 or y[ok].std() == 0:
        return float("nan")
    return float(np.corrcoef(x[ok], y[ok])[0, 1])


def score_video(path: str, smoothing: float = 1.0) -> dict[str, float]:
    """Capture the video at ``path`` and correlate its ``lip_opening`` and ``jaw_rotation``
    with every reference above; returns the figures by name."""
    from capture.faces import fit_speaker, measure_video
    from capture.normalize import OUTPUTS
    from capture.video import frames

    track = measure_video(path, smoothing=smoothing, keep_landmarks=True)
    track = track.normalized(fit_speaker(track))
    assert track.params is not None and track.landmarks is not None
    pts = track.landmarks
    _, stream = frames(path)
    dark = np.array(
        [
            dark_opening(f, pts[i]) if track.found[i] else np.nan
            for i, f in enumerate(stream)
            if i < len(pts)
        ]
    )
    opening = track.params[:, OUTPUTS.index("lip_opening")]
    jaw = track.params[:, OUTPUTS.index("jaw_rotation")]
    return {
        "frames": float(len(pts)),
        "face_frames": float(track.found.sum()),
        "confidence_median": float(np.median(track.confidence[track.found])),
        "lip_opening_r_landmark_gap": correlation(opening, landmark_gap(pts)),
        "lip_opening_r_held_out_gap": correlation(opening, held_out_gap(pts)),
        "lip_opening_r_dark_opening": correlation(opening, dark),
        "jaw_rotation_r_nose_chin": correlation(jaw, nose_chin(pts)),
        "dark_opening_r_landmark_gap": correlation(dark, landmark_gap(pts)),
    }


def transformed_clip(
    src: str | Path, dst: str | Path, angle: float, scale: float, size: tuple[int, int] = (640, 480)
) -> Path:
    """Write ``src`` turned by ``angle`` degrees (counter-clockwise as seen) and scaled by
    ``scale`` about the face's usual place (the frame's centre, a little high) into a frame
    of ``size`` (mp4v): a clip capture never saw, for checking it."""
    import cv2

    cap = cv2.VideoCapture(str(src))
    fps = cap.get(cv2.CAP_PROP_FPS) or 25.0
    width, height = size
    writer = cv2.VideoWriter(str(dst), cv2.VideoWriter.fourcc(*"mp4v"), fps, size)
    try:
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            h, w = frame.shape[:2]
            m = cv2.getRotationMatrix2D((w / 2, 0.45 * h), angle, scale)
            m[:, 2] += ((width - w) / 2, (height - h) / 2)
            writer.write(cv2.warpAffine(frame, m, size, borderMode=cv2.BORDER_REPLICATE))
    finally:
        writer.release()
        cap.release()
    return Path(dst)
