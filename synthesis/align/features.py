"""Acoustic features for alignment: 16 kHz log-mel spectra, MFCCs with deltas, frame energy,
and the speech span (where the recording's energy rises above its own noise floor).

Frames are 25 ms Hann windows every :data:`HOP_S` (5 ms); frame ``k`` is centred at
``k * HOP_S`` seconds. Everything is vectorized numpy/scipy: the mel filterbank is the usual
triangular one on the HTK mel scale (Young et al., *The HTK Book*, §5.4), each filter
normalized to unit area.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

RATE = 16_000
"""Sample rate every recording is resampled to before its features are taken."""
HOP_S = 0.005
"""Frame step in seconds (the resolution of every boundary the aligner places)."""
WINDOW_S = 0.025
N_FFT = 512
N_MELS = 40
N_CEPS = 13

_HOP = round(HOP_S * RATE)
_WIN = round(WINDOW_S * RATE)


def resample(audio: NDArray[np.floating], rate: int) -> NDArray[np.float64]:
    """``audio`` (n,) at ``rate`` Hz as float64 at :data:`RATE` (polyphase, anti-aliased)."""
    from math import gcd

    from scipy.signal import resample_poly

    x = np.asarray(audio, dtype=np.float64)
    if rate == RATE:
        return x
    g = gcd(int(rate), RATE)
    return np.asarray(resample_poly(x, RATE // g, int(rate) // g), dtype=np.float64)


def _frames(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """(T, WIN) windowed frames centred every hop (reflect-padded at the ends)."""
    pad = _WIN // 2
    padded = np.pad(x, (pad, pad + _HOP), mode="reflect" if x.shape[0] > pad else "constant")
    n = 1 + (padded.shape[0] - _WIN) // _HOP
    n = min(n, 1 + x.shape[0] // _HOP)
    idx = np.arange(_WIN)[None, :] + _HOP * np.arange(n)[:, None]
    return padded[idx] * np.hanning(_WIN)[None, :]


@dataclass(frozen=True, eq=False)
class Features:
    """Frame features of one recording at :data:`HOP_S`.

    ``cepstra`` (T, 12) are MFCC 1..12, ``deltas`` (T, 12) their slopes, ``c0`` (T,) the
    zeroth cepstrum (log energy of the mel spectrum), ``energy_db`` (T,) frame level in dB
    relative to full scale (after pre-emphasis).
    """

    cepstra: NDArray[np.float64]
    deltas: NDArray[np.float64]
    c0: NDArray[np.float64]
    energy_db: NDArray[np.float64]

    @property
    def n_frames(self) -> int:
        """Number of frames T."""
        return int(self.c0.shape[0])

    def matrix(self, with_energy: bool, span: tuple[int, int] | None = None) -> NDArray[np.float64]:
        """(T, d) features normalized to zero mean and unit variance per dimension, the
        statistics taken over ``span`` (frames [a, b), the speech) so silence does not set
        them. ``with_energy`` adds c0 and its slope (useful within one recording only)."""
        cols = [self.cepstra, self.deltas]
        if with_energy:
            cols += [self.c0[:, None], _delta(self.c0[:, None])]
        x = np.hstack(cols)
        a, b = span if span is not None else (0, x.shape[0])
        ref = x[a:b] if b - a >= 2 else x
        return (x - ref.mean(axis=0)) / (ref.std(axis=0) + 1e-8)


def _delta(x: NDArray[np.float64], width: int = 4) -> NDArray[np.float64]:
    """Regression slope over ±``width`` frames of each column of ``x`` (T, d)."""
    pad = np.pad(x, ((width, width), (0, 0)), mode="edge")
    k = np.arange(-width, width + 1, dtype=np.float64)
    out = np.zeros_like(x)
    for i, w in enumerate(k):
        out += w * pad[i : i + x.shape[0]]
    return out / float(np.sum(k**2))


def mel_filterbank(
    n_mels: int = N_MELS,
    n_fft: int = N_FFT,
    rate: int = RATE,
    fmin: float = 60.0,
    fmax: float = 7600.0,
) -> NDArray[np.float64]:
    """Triangular filters (n_mels, n_fft // 2 + 1) evenly spaced on the mel scale
    ``2595 log10(1 + f / 700)`` between ``fmin`` and ``fmax`` Hz, each of unit area."""
    if not 0 <= fmin < fmax <= rate / 2:
        raise ValueError(f"need 0 <= fmin < fmax <= rate / 2, got {fmin}, {fmax}, {rate}")
    mel = np.linspace(2595 * np.log10(1 + fmin / 700), 2595 * np.log10(1 + fmax / 700), n_mels + 2)
    hz = 700 * (10 ** (mel / 2595) - 1)
    bins = np.fft.rfftfreq(n_fft, 1.0 / rate)
    lo, mid, hi = hz[:-2, None], hz[1:-1, None], hz[2:, None]
    rising = (bins[None, :] - lo) / (mid - lo)
    falling = (hi - bins[None, :]) / (hi - mid)
    tri = np.clip(np.minimum(rising, falling), 0.0, None)
    return tri * (2.0 / (hi - lo))


_MEL = mel_filterbank()


def features(audio: NDArray[np.floating], rate: int) -> Features:
    """The :class:`Features` of ``audio`` (n,) sampled at ``rate`` Hz."""
    from scipy.fft import dct

    x = resample(audio, rate)
    x = np.append(x[:1], x[1:] - 0.97 * x[:-1])  # pre-emphasis
    frames = _frames(x)
    power = np.abs(np.fft.rfft(frames, n=N_FFT, axis=1)) ** 2
    floor = 1e-10 + 1e-7 * float(power.max(initial=0.0))
    log_mel = np.log(power @ _MEL.T + floor)
    ceps = dct(log_mel, type=2, axis=1, norm="ortho")[:, :N_CEPS]
    # Mean square of the windowed frame over that of the window: 0 dB for a full-scale
    # square wave, -3 dB for a full-scale sine (after pre-emphasis, which lifts fricatives).
    energy = 10.0 * np.log10(np.mean(frames**2, axis=1) / np.mean(np.hanning(_WIN) ** 2) + 1e-12)
    return Features(ceps[:, 1:], _delta(ceps[:, 1:]), ceps[:, 0], energy)


SPEECH_RANGE_DB = 15.0
"""A recording holds speech only if its loud frames stand this far above its quiet ones."""
SILENCE_DBFS = -60.0
"""... and its loud frames are above this level (dB relative to full scale)."""


def speech_span(
    energy_db: NDArray[np.float64], min_frames: int = 6, bridge: int = 30
) -> tuple[int, int] | None:
    """Frames [first, last) around all the speech of a recording (generously: the aligner's
    DTW has open ends inside it), or ``None`` when the recording holds no speech.

    The floor is the 5th percentile of frame energy and the top the 98th; there is speech at
    all when the top is :data:`SPEECH_RANGE_DB` above the floor and above
    :data:`SILENCE_DBFS`. Frames 6 dB above the floor form runs, runs closer than ``bridge``
    frames (150 ms) are joined, and a joined run is speech if it lasts ``min_frames`` and
    somewhere reaches half way from floor to top: so a click long before the speech is not
    taken for it, and quiet final syllables still count with the vowels before them.
    """
    e = np.asarray(energy_db, dtype=np.float64)
    if e.shape[0] < min_frames:
        return None
    floor, top = np.percentile(e, 5), np.percentile(e, 98)
    span = top - floor
    if span < SPEECH_RANGE_DB or top < SILENCE_DBFS:
        return None
    low = e > floor + 6.0
    high = e > floor + 0.5 * span
    edges = np.diff(np.concatenate(([0], low.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    # Join runs separated by short gaps.
    join = starts[1:] - ends[:-1] < bridge
    keep_start = np.concatenate(([True], ~join))
    keep_end = np.concatenate((~join, [True]))
    starts, ends = starts[keep_start], ends[keep_end]
    cum_high = np.concatenate(([0], np.cumsum(high)))
    keep = (ends - starts >= min_frames) & (cum_high[ends] > cum_high[starts])
    if not keep.any():
        return None
    return int(starts[keep][0]), int(ends[keep][-1])
