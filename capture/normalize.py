"""Per-speaker normalization: raw face measures into the Trajectory's units.

:class:`SpeakerNormalizer` learns, from one speaker's frames (a recording, or a calibration
clip), where each raw measure (:data:`capture.landmarks.MEASURES`) sits at rest and how far
it moves, and maps frames onto the units of :mod:`synthesis.types`:

- ``lip_opening``: 0 at the speaker's closed lips (the ``low`` percentile of the inner-lip
  gap: a recording of speech closes the lips on every p, b, m), 1 at the ``high`` percentile
  (their widest opening);
- ``lip_protrusion``: 0 at the median (neutral); +1 at the ``high`` percentile of "rounding"
  (the lips forward and the corners in: ``lip_forward_mm - mouth_width_mm / 2``), -1 at the
  ``low`` one (spread), piecewise linear;
- ``upper_lip_raise`` and ``jaw_rotation``: 0 at the ``low`` percentile of the upper lip's
  height and of the chin's drop, 1 at the ``high`` one;
- expressions, whose full range a short recording seldom shows, take the speaker's rest from
  the recording (the median: eyes open, looking ahead, brows and mouth corners at rest) and
  their range from the face's anatomy (:data:`SPANS`): ``blink`` 1 when the lids' distance
  has fallen to ``CLOSED_SHARE`` of the open eye's; ``gaze_x``/``gaze_y`` ±1 at ±15 and
  ±10.5 degrees (:data:`synthesis.types` says so), an iris offset of 12 mm·sin(angle) over
  a 30 mm wide eye; ``brow_raise`` 1 at 10 mm up, ``smile`` 1 with the corners 6 mm up
  and out.

Each span is at least :data:`MIN_SPANS` so that a recording in which a measure hardly moves
does not blow its noise up to the full range. Values are clipped to the nominal ranges.
"""

from __future__ import annotations

import json
import math
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from capture.landmarks import MEASURES
from capture.templates import CaptureError
from synthesis.types import PARAMETERS

FloatArray = NDArray[np.float64]

OUTPUTS: tuple[str, ...] = (*PARAMETERS, "blink", "gaze_x", "gaze_y", "brow_raise", "smile")
"""What capture gives, in this order (expressions named as :data:`synthesis.types.EXPRESSIONS`)."""

CLOSED_SHARE = 0.25
"""Shut lids leave about a quarter of the open eye's lid distance between the landmarks (the
lids' thickness and the lashes)."""

SPANS: dict[str, float] = {
    "gaze_x": 12.0 * math.sin(math.radians(15.0)) / 30.0,
    "gaze_y": 12.0 * math.sin(math.radians(10.5)) / 30.0,
    "brow_raise": 10.0,
    "smile": 6.0,
}
"""Anatomical ranges (raw units at parameter 1) of the expressions."""

MIN_SPANS: dict[str, float] = {
    "lip_opening": 4.0,
    "lip_protrusion": 1.5,
    "upper_lip_raise": 1.5,
    "jaw_rotation": 2.0,
}
"""The smallest rest-to-1 span (millimetres) a recording may set."""

_M = {name: i for i, name in enumerate(MEASURES)}


def rounding(raw: FloatArray) -> FloatArray:
    """The protrusion measure (...,) of raw measures (..., len(MEASURES)): the lips forward
    and the corners in both count as rounding (millimetres)."""
    r = np.asarray(raw, dtype=np.float64)
    return np.asarray(r[..., _M["lip_forward_mm"]] - 0.5 * r[..., _M["mouth_width_mm"]])


def _smile(raw: FloatArray) -> FloatArray:
    r = np.asarray(raw, dtype=np.float64)
    return np.asarray(r[..., _M["corner_mm"]] + 0.5 * r[..., _M["mouth_width_mm"]])


def _columns(raw: FloatArray) -> dict[str, FloatArray]:
    """The one raw series each output is read from."""
    r = np.asarray(raw, dtype=np.float64)
    return {
        "lip_opening": r[..., _M["lip_gap_mm"]],
        "lip_protrusion": rounding(r),
        "upper_lip_raise": r[..., _M["upper_lip_mm"]],
        "jaw_rotation": r[..., _M["jaw_drop_mm"]],
        "blink": r[..., _M["eye_open"]],
        "gaze_x": r[..., _M["iris_x"]],
        "gaze_y": r[..., _M["iris_y"]],
        "brow_raise": r[..., _M["brow_mm"]],
        "smile": _smile(r),
    }


class SpeakerNormalizer:
    """Learns one speaker's rest and range from frames of raw measures; maps raw to units.

    ``low`` and ``high`` are the percentiles (of the frames given to :meth:`fit`) taken as a
    parameter's 0 and 1 (see the module docstring); ``window`` bounds how many recent frames
    :meth:`partial_fit` keeps (a live camera: the last ``window`` frames set the scale).
    """

    def __init__(self, low: float = 2.0, high: float = 98.0, window: int = 1500) -> None:
        if not 0.0 <= low < 50.0 < high <= 100.0:
            raise CaptureError(f"need 0 <= low < 50 < high <= 100 percent, got {low}, {high}")
        if window < 1:
            raise CaptureError(f"window must be at least one frame, got {window}")
        self.low = low
        self.high = high
        self.window = window

    def fit(self, raw: FloatArray) -> SpeakerNormalizer:
        """Learn from raw measures (n, len(MEASURES)) of frames with a face; returns self."""
        r = np.asarray(raw, dtype=np.float64)
        if r.ndim != 2 or r.shape[1] != len(MEASURES):
            raise CaptureError(f"raw measures need shape (n, {len(MEASURES)}), got {r.shape}")
        r = r[np.all(np.isfinite(r), axis=1)]
        if len(r) == 0:
            raise CaptureError("no frame with a face to learn the speaker's rest and range from")
        cols = _columns(r)
        zero, one, minus = {}, {}, {}
        for name in PARAMETERS:
            lo, mid, hi = np.percentile(cols[name], [self.low, 50.0, self.high])
            floor = MIN_SPANS[name]
            if name == "lip_protrusion":
                zero[name], one[name] = mid, max(hi, mid + floor)
                minus[name] = min(lo, mid - floor)
            else:
                zero[name], one[name] = lo, max(hi, lo + floor)
        for name in ("blink", "gaze_x", "gaze_y", "brow_raise", "smile"):
            zero[name] = float(np.median(cols[name]))
        self.zero_ = {k: float(v) for k, v in zero.items()}
        self.one_ = {k: float(v) for k, v in one.items()}
        self.minus_ = {k: float(v) for k, v in minus.items()}
        self.n_frames_ = len(r)
        return self

    def partial_fit(self, raw: FloatArray) -> SpeakerNormalizer:
        """Add frames (n, len(MEASURES)) and refit on the last ``window`` frames seen."""
        if not hasattr(self, "_recent"):
            self._recent: deque[FloatArray] = deque(maxlen=self.window)
        for row in np.atleast_2d(np.asarray(raw, dtype=np.float64)):
            if np.all(np.isfinite(row)):
                self._recent.append(row)
        if self._recent:
            self.fit(np.array(self._recent))
        return self

    def transform(self, raw: FloatArray) -> FloatArray:
        """Parameters (..., len(OUTPUTS)) of raw measures (..., len(MEASURES)); NaN stays NaN."""
        if not hasattr(self, "zero_"):
            raise CaptureError("the normalizer is not fitted; fit it on the speaker's frames")
        r = np.asarray(raw, dtype=np.float64)
        if r.shape[-1] != len(MEASURES):
            raise CaptureError(f"raw measures need {len(MEASURES)} columns, got {r.shape[-1]}")
        cols = _columns(r)
        out = np.empty((*r.shape[:-1], len(OUTPUTS)))
        z = self.zero_
        for k, name in enumerate(OUTPUTS):
            x = cols[name]
            if name == "lip_protrusion":
                up = (x - z[name]) / (self.one_[name] - z[name])
                down = (x - z[name]) / (z[name] - self.minus_[name])
                out[..., k] = np.clip(np.where(x >= z[name], up, down), -1.0, 1.0)
            elif name in PARAMETERS:
                out[..., k] = np.clip((x - z[name]) / (self.one_[name] - z[name]), 0.0, 1.0)
            elif name == "blink":
                shut = CLOSED_SHARE * z[name]
                out[..., k] = np.clip((z[name] - x) / (z[name] - shut), 0.0, 1.0)
            elif name in ("gaze_x", "gaze_y"):
                out[..., k] = np.clip((x - z[name]) / SPANS[name], -1.0, 1.0)
            else:
                out[..., k] = np.clip((x - z[name]) / SPANS[name], 0.0, 1.0)
        return out

    # --- calibration files ---------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The learned rest and range, as JSON-ready data."""
        if not hasattr(self, "zero_"):
            raise CaptureError("the normalizer is not fitted; nothing to save")
        return {
            "format": "talkinghead-capture-calibration",
            "version": 1,
            "low": self.low,
            "high": self.high,
            "n_frames": self.n_frames_,
            "zero": self.zero_,
            "one": self.one_,
            "minus": self.minus_,
        }

    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as JSON to ``path``."""
        out = Path(path)
        out.write_text(json.dumps(self.to_dict(), indent=1) + "\n", encoding="utf-8")
        return out

    @classmethod
    def load(cls, path: str | Path) -> SpeakerNormalizer:
        """Read a calibration written by :meth:`save`."""
        p = Path(path)
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise CaptureError(f"calibration {p} cannot be read: {exc}") from None
        if not isinstance(data, dict) or data.get("format") != "talkinghead-capture-calibration":
            raise CaptureError(
                f"{p} is not a capture calibration; write one with capture --save-calibration"
            )
        try:
            norm = cls(float(data["low"]), float(data["high"]))
            zero = {str(k): float(v) for k, v in data["zero"].items()}
            one = {str(k): float(v) for k, v in data["one"].items()}
            minus = {str(k): float(v) for k, v in data["minus"].items()}
            n_frames = int(data["n_frames"])
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise CaptureError(f"calibration {p} is incomplete or malformed ({exc})") from None
        missing = [n for n in OUTPUTS if n not in zero] + [n for n in PARAMETERS if n not in one]
        missing += [] if "lip_protrusion" in minus else ["lip_protrusion (minus)"]
        values = [*zero.values(), *one.values(), *minus.values()]
        if missing or not all(math.isfinite(v) for v in values):
            raise CaptureError(f"calibration {p} lacks or has non-finite values for {missing}")
        norm.zero_, norm.one_, norm.minus_, norm.n_frames_ = zero, one, minus, n_frames
        return norm
