"""Targets at segment centres, interpolated into trajectories (CART and mean-target models).

Behaviour at the edges, the same for every target model:

- **Knots.** Each phone's target sits at its centre. A pause longer than 2·``hold`` is held
  instead: its target is placed twice, ``hold`` after its start and ``hold`` before its end, so
  the mouth reaches rest within ``hold`` and stays there however long the pause is.
- **Ends.** Before the first knot and after the last one the trajectory holds the first and
  last target (no extrapolation, so nothing overshoots at the utterance edges).
- **Between knots**: ``"pchip"`` is the shape-preserving piecewise cubic Hermite spline
  (Fritsch–Carlson, :class:`scipy.interpolate.PchipInterpolator`): it never overshoots the
  targets on either side of a segment, so a bilabial closure at 0 never goes negative;
  ``"linear"`` is straight lines (the context-free baseline).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import PchipInterpolator

from synthesis.models.base import PAUSE_HOLD, PhoneTimes

INTERPOLATIONS: tuple[str, ...] = ("pchip", "linear")


def centre_knots(
    phones: PhoneTimes, targets: NDArray[np.float64], hold: float = PAUSE_HOLD
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Knot times (k,) and values (k, p) for ``targets`` of shape (n, p), one row per phone."""
    targets = np.asarray(targets, dtype=np.float64)
    if targets.shape[0] != len(phones):
        raise ValueError(f"targets has {targets.shape[0]} rows for {len(phones)} phones")
    times: list[float] = []
    rows: list[int] = []
    for i, info in enumerate(phones.infos):
        start, end = float(phones.starts[i]), float(phones.ends[i])
        if info.is_pause and end - start > 2.0 * hold:
            times += [start + hold, end - hold]
            rows += [i, i]
        else:
            times.append(0.5 * (start + end))
            rows.append(i)
    return np.asarray(times), targets[rows]


def interpolate(
    knot_times: NDArray[np.float64],
    knot_values: NDArray[np.float64],
    times: NDArray[np.float64],
    kind: str = "pchip",
) -> NDArray[np.float64]:
    """Values at ``times`` (m,) through knots (k,), (k, p); ends held. Returns (m, p)."""
    if kind not in INTERPOLATIONS:
        raise ValueError(f"unknown interpolation {kind!r}; use one of {INTERPOLATIONS}")
    k = knot_times.shape[0]
    if k == 1:
        return np.repeat(knot_values[:1], times.shape[0], axis=0)
    clipped = np.clip(times, knot_times[0], knot_times[-1])
    if kind == "linear":
        return np.stack(
            [
                np.interp(clipped, knot_times, knot_values[:, j])
                for j in range(knot_values.shape[1])
            ],
            axis=1,
        )
    return np.asarray(PchipInterpolator(knot_times, knot_values, axis=0)(clipped))
