"""Per-speaker normalization of raw parameters into the units of :mod:`synthesis.types`.

A loader gives, per frame, physical "raw" parameters (``PARAMETERS`` order): lip aperture
(distance between the lips), lip protrusion (anterior position of the lips), upper-lip height
and jaw lowering, all growing in the direction of the normalized parameter. Over all frames of
one speaker:

- ``lip_opening``: 0 at the speaker's bilabial closures (the median aperture at the centres
  of p b m), 1 at the 99th percentile of the aperture. Without bilabials in the speaker's
  data, the 1st percentile stands in for closure, a note says so, and the recordings mark
  lip opening ``unanchored`` (right up to an affine map; fits treat it so).
- ``lip_protrusion``: 0 at the median (the speaker's neutral), +1 at the 99th percentile
  (most protruded), -1 at the 1st (most spread), piecewise linear.
- ``upper_lip_raise`` and ``jaw_rotation``: 0 at the 1st percentile, 1 at the 99th.

Values are clipped to the nominal ranges (:data:`synthesis.types.PARAMETER_RANGES`), so a
few extreme frames do not stretch the scale; percentiles rather than extremes keep one
sensor glitch from setting it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from synthesis import inventory
from synthesis.corpora.base import Recording
from synthesis.types import PARAMETER_RANGES, PARAMETERS, Trajectory

LOW_PERCENTILE = 1.0
HIGH_PERCENTILE = 99.0


@dataclass(frozen=True)
class SpeakerNormalization:
    """The raw values that map to the anchors of each parameter, for one speaker.

    ``zero`` is the raw value at normalized 0 (closure for the opening, neutral for the
    protrusion), ``low`` and ``high`` those at the bottom (-1 for protrusion, else unused
    except as the 0 anchor) and at 1.
    """

    speaker: str
    zero: tuple[float, float, float, float]
    low: tuple[float, float, float, float]
    high: tuple[float, float, float, float]
    closure_from_bilabials: bool
    n_frames: int

    def apply(self, raw: NDArray[np.float64]) -> NDArray[np.float64]:
        """Normalized values (n, 4) from raw (n, 4), clipped to the nominal ranges."""
        out = np.empty_like(raw, dtype=np.float64)
        for k, name in enumerate(PARAMETERS):
            zero, low, high = self.zero[k], self.low[k], self.high[k]
            x = raw[:, k]
            if name == "lip_protrusion":
                up = (x - zero) / _span(high - zero)
                down = (x - zero) / _span(zero - low)
                out[:, k] = np.where(x >= zero, up, down)
            else:
                out[:, k] = (x - zero) / _span(high - zero)
            lo, hi = PARAMETER_RANGES[name]
            out[:, k] = np.clip(out[:, k], lo, hi)
        return out


def _span(width: float) -> float:
    return width if width > 1e-9 else 1e-9


def fit_normalization(speaker: str, recordings: Sequence[Recording]) -> SpeakerNormalization:
    """The normalization of one speaker from their raw recordings."""
    frames = np.concatenate([r.measured.select(PARAMETERS).values for r in recordings])
    closures = []
    for r in recordings:
        inside = r.measured.times[0], r.measured.times[-1]
        for p in r.utterance.phones:
            if inventory.get(p.symbol).has("bilabial_stop") and inside[0] <= p.centre <= inside[1]:
                closures.append(float(r.measured.select(PARAMETERS).at(p.centre)[0]))
    lo = np.percentile(frames, LOW_PERCENTILE, axis=0)
    hi = np.percentile(frames, HIGH_PERCENTILE, axis=0)
    median = np.median(frames, axis=0)
    zero = lo.copy()
    zero[0] = float(np.median(closures)) if closures else float(lo[0])
    zero[1] = float(median[1])
    return SpeakerNormalization(
        speaker=speaker,
        zero=tuple(float(v) for v in zero),  # type: ignore[arg-type]
        low=tuple(float(v) for v in lo),  # type: ignore[arg-type]
        high=tuple(float(v) for v in hi),  # type: ignore[arg-type]
        closure_from_bilabials=bool(closures),
        n_frames=int(frames.shape[0]),
    )


def normalize_speakers(
    recordings: Sequence[Recording],
) -> tuple[list[Recording], dict[str, SpeakerNormalization], list[str]]:
    """Normalize raw recordings speaker by speaker; returns recordings, normalizations, notes."""
    by_speaker: dict[str, list[Recording]] = {}
    for r in recordings:
        by_speaker.setdefault(r.speaker, []).append(r)
    norms = {s: fit_normalization(s, rs) for s, rs in by_speaker.items()}
    notes = [
        f"speaker {s}: no bilabial closure (p b m) in the data; lip opening 0 is set at "
        f"percentile {LOW_PERCENTILE:g} of the lip aperture instead"
        for s, n in norms.items()
        if not n.closure_from_bilabials
    ]
    out = []
    for r in recordings:
        raw = r.measured.select(PARAMETERS)
        values = norms[r.speaker].apply(raw.values)
        out.append(
            Recording(
                r.name,
                r.speaker,
                r.utterance,
                Trajectory(raw.times, values, PARAMETERS),
                r.source,
                "normalized",
                frozenset()
                if norms[r.speaker].closure_from_bilabials
                else frozenset({"lip_opening"}),
            )
        )
    return out, norms, notes
