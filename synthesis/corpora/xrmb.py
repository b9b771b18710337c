"""Wisconsin X-ray Microbeam (XRMB) ``.txy`` pellet tracks with a ``.lab`` beside them.

A ``.txy`` file is tab-separated: the first column is time in microseconds (145.6 Hz), then
x y pairs in micrometres for the pellets UL, LL, T1, T2, T3, T4, MNI, MNM (upper and lower lip,
four tongue pellets, mandibular incisor and molar). 1000000 marks a missing value. The label
file has the same stem and ``start end phone`` lines.

The parameters: lip aperture = |UL - LL|, protrusion = mean x of UL and LL, upper lip raise =
UL y, jaw = lowering of MNI y (in mm); the axes are checked against anatomy (lips anterior to
T4, UL above LL).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from synthesis.corpora.base import Recording, fill_gaps, find_labels, lip_parameters, speaker_of
from synthesis.corpora.labels import read_labels
from synthesis.types import PARAMETERS, Trajectory, Utterance

PELLETS: tuple[str, ...] = ("UL", "LL", "T1", "T2", "T3", "T4", "MNI", "MNM")
"""Pellet order of the x y column pairs after the time column."""

MISSING = 1_000_000.0
"""The XRMB missing-value marker."""


def read_txy(path: str | Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Times (n,) in seconds and each pellet's (n, 2) positions in mm (NaN where missing)."""
    p = Path(path)
    try:
        data = np.loadtxt(p, dtype=np.float64, ndmin=2)
    except (OSError, ValueError) as exc:
        raise ValueError(f"XRMB file {p} cannot be read as a numeric table: {exc}") from None
    width = 1 + 2 * len(PELLETS)
    if data.shape[1] != width:
        raise ValueError(
            f"XRMB file {p} has {data.shape[1]} columns; a .txy has {width} (time in µs, then "
            f"x y of {' '.join(PELLETS)})"
        )
    values = np.where(data[:, 1:] == MISSING, np.nan, data[:, 1:] / 1000.0)
    pellets = {name: values[:, 2 * k : 2 * k + 2] for k, name in enumerate(PELLETS)}
    return data[:, 0] / 1e6, pellets


def load_xrmb(
    path: str | Path, labels: str | Path | None = None, alphabet: str = "auto"
) -> tuple[list[Recording], list[str]]:
    """One raw recording (mm) from ``path`` (``.txy``) and its labels (default: same stem
    ``.lab`` or ``.TextGrid``), and load notes."""
    p = Path(path)
    label_path = Path(labels) if labels is not None else find_labels(p)
    times, pel = read_txy(p)
    raw = lip_parameters(pel["UL"], pel["LL"], pel["MNI"], pel["T4"], 0, 1)
    times, values, note = fill_gaps(times, raw, f"XRMB file {p}")
    phones = read_labels(label_path, alphabet)
    utt = Utterance(text=p.stem, language="en", phones=phones)
    rec = Recording(p.stem, speaker_of(p), utt, Trajectory(times, values, PARAMETERS), p, "mm")
    return [rec], [note] if note else []
