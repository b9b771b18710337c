"""Praat TextGrid reading and writing for phones and trajectories, through praatio."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from praatio import textgrid as tgio
from praatio.data_classes.interval_tier import IntervalTier
from praatio.data_classes.point_tier import PointTier
from praatio.utilities.errors import PraatioException

from synthesis.inputs import problem
from synthesis.types import PAUSE, PAUSE_ALIASES, Phone

if TYPE_CHECKING:
    from synthesis.types import Trajectory

PHONE_TIER_NAMES = ("phones", "phone", "phonemes", "phoneme", "segments", "segment")
"""Interval tier names searched, in order, for the phone alignment."""


def _open(path: str | Path) -> tgio.Textgrid:
    p = Path(path)
    why = problem(p)
    if why is not None:
        raise ValueError(f"TextGrid {p} {why}")
    try:
        return tgio.openTextgrid(str(p), includeEmptyIntervals=True, reportingMode="silence")
    except (PraatioException, ValueError, IndexError, UnicodeDecodeError) as exc:
        raise ValueError(
            f"TextGrid {p} cannot be parsed ({exc}); save it from Praat as a text TextGrid"
        ) from None


def write_phones_textgrid(phones: Sequence[Phone], path: str | Path, tier: str = "phones") -> None:
    """Write ``phones`` as an interval tier; pauses are labelled ``sil``."""
    end = phones[-1].end if phones else 0.0
    entries = [(p.start, p.end, p.symbol) for p in phones]
    grid = tgio.Textgrid(minTimestamp=0.0, maxTimestamp=end)
    grid.addTier(IntervalTier(tier, entries, 0.0, end))
    grid.save(str(path), format="long_textgrid", includeBlankSpaces=True)


def read_phones_textgrid(path: str | Path) -> list[Phone]:
    """Read the phone tier of a TextGrid (the first tier named as in :data:`PHONE_TIER_NAMES`,
    else the first interval tier). Empty intervals and pause labels become :data:`PAUSE`."""
    grid = _open(path)
    interval_tiers = [n for n in grid.tierNames if isinstance(grid.getTier(n), IntervalTier)]
    if not interval_tiers:
        raise ValueError(f"TextGrid {path} has no interval tier; add a 'phones' interval tier")
    lowered = {n.lower(): n for n in interval_tiers}
    name = next((lowered[c] for c in PHONE_TIER_NAMES if c in lowered), interval_tiers[0])
    tier = grid.getTier(name)
    assert isinstance(tier, IntervalTier)
    phones: list[Phone] = []
    for entry in tier.entries:
        label = entry.label.strip()
        symbol = PAUSE if label.lower() in PAUSE_ALIASES else label
        try:
            phones.append(Phone(symbol, float(entry.start), float(entry.end)))
        except ValueError as exc:
            raise ValueError(f"TextGrid {path}, tier {name!r}: {exc}") from None
    return phones


def trajectory_to_textgrid(
    trajectory: Trajectory, path: str | Path, phones: Sequence[Phone] | None = None
) -> None:
    """Write one point tier per parameter, each frame a point labelled with its value."""
    t0 = min(0.0, float(trajectory.times[0]))
    t1 = float(trajectory.times[-1])
    if phones:
        t1 = max(t1, phones[-1].end)
    if t1 <= t0:
        t1 = t0 + 1e-3
    grid = tgio.Textgrid(minTimestamp=t0, maxTimestamp=t1)
    if phones:
        grid.addTier(IntervalTier("phones", [(p.start, p.end, p.symbol) for p in phones], t0, t1))
    for j, name in enumerate(trajectory.names):
        points = [
            (float(t), repr(float(v)))
            for t, v in zip(trajectory.times, trajectory.values[:, j], strict=True)
        ]
        grid.addTier(PointTier(name, points, t0, t1))
    grid.save(str(path), format="long_textgrid", includeBlankSpaces=True)


def trajectory_from_textgrid(path: str | Path, names: Sequence[str] | None = None) -> Trajectory:
    """Read point tiers (all of them, or ``names``) sharing one time base into a trajectory."""
    from synthesis.types import Trajectory

    grid = _open(path)
    point_tiers = [n for n in grid.tierNames if isinstance(grid.getTier(n), PointTier)]
    wanted = list(names) if names is not None else point_tiers
    if not wanted:
        raise ValueError(f"TextGrid {path} has no point tiers to read a trajectory from")
    columns = []
    times: np.ndarray | None = None
    for name in wanted:
        if name not in point_tiers:
            raise ValueError(f"TextGrid {path} has no point tier {name!r}; it has {point_tiers}")
        tier = grid.getTier(name)
        try:
            t = np.array([float(p.time) for p in tier.entries])
            v = np.array([float(p.label) for p in tier.entries])
        except ValueError:
            raise ValueError(
                f"TextGrid {path}, tier {name!r}: point labels must be numbers"
            ) from None
        if times is None:
            times = t
        elif t.shape != times.shape or not np.allclose(t, times, atol=1e-9):
            raise ValueError(f"TextGrid {path}: tier {name!r} has different point times")
        columns.append(v)
    assert times is not None
    return Trajectory(times, np.stack(columns, axis=1), tuple(wanted))
