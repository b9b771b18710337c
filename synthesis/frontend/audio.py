"""Audio helpers of the front end: WAV I/O and per-phone energy."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from synthesis.frontend.wav import write_wav
from synthesis.types import Phone

__all__ = ["phone_energy", "read_wav", "write_wav"]


def read_wav(
    path: str | Path, max_seconds: float | None = None, what: str = "this"
) -> tuple[NDArray[np.float32], int]:
    """Mono float32 audio in [-1, 1] and its sample rate (channels are averaged).

    Any PCM (8-bit unsigned, 16, 24, 32-bit) or float WAV; the header is checked first and
    ``max_seconds`` refuses a longer file before its samples are read
    (:mod:`synthesis.frontend.wav`)."""
    from synthesis.frontend.wav import read_wav_file

    return read_wav_file(path, max_seconds, what)


_ENERGY_BLOCK = 1 << 18
"""Samples squared at a time by :func:`phone_energy`, so memory stays flat in the length."""


def phone_energy(
    audio: NDArray[np.floating], phones: Sequence[Phone], sample_rate: int
) -> NDArray[np.float64]:
    """RMS of ``audio`` (shape (n,)) inside each phone; returns shape (len(phones),).

    Sums of squares are taken block by block (float64 within a block), so a long utterance
    never needs a float64 copy of its audio.
    """
    if len(phones) == 0:
        return np.zeros(0)
    bounds = np.round(np.array([[p.start, p.end] for p in phones]) * sample_rate).astype(np.int64)
    bounds = np.clip(bounds, 0, audio.shape[0])
    # Square sums over [0, b) for every boundary b, from block-wise cumulative sums.
    points = np.unique(bounds)
    cum_at = np.zeros(points.shape[0])
    total = 0.0
    for lo in range(0, audio.shape[0], _ENERGY_BLOCK):
        hi = min(lo + _ENERGY_BLOCK, audio.shape[0])
        sel = (points > lo) & (points <= hi)
        block = np.cumsum(np.square(audio[lo:hi], dtype=np.float64))
        cum_at[sel] = total + block[points[sel] - lo - 1]
        total += float(block[-1])
    start = cum_at[np.searchsorted(points, bounds[:, 0])]
    end = cum_at[np.searchsorted(points, bounds[:, 1])]
    counts = np.maximum(bounds[:, 1] - bounds[:, 0], 1)
    return np.sqrt(np.maximum(end - start, 0.0) / counts)
