"""The CART question set of paper §5.1 as feature columns, one row per phone occurrence.

For parameter p, the columns of a phone are:

- ``L=<s>`` / ``R=<s>``: the left and right phone identity (one-hot over the training
  vocabulary; outside the utterance counts as a pause, an unseen phone as none);
- ``L:vowel`` ``L:pause`` ``L:bilabial_stop`` ``L:labiodental`` ``L:fricative`` and the same
  for ``R``: the class questions;
- ``Lres=<s>`` / ``Rres=<s>``: the nearest articulatory-resistant phone for p to the left and
  to the right (one-hot over p's resistant phones, :func:`cm_table.resistant_phones`), and
  ``Lres:dist`` / ``Rres:dist``, its centre-to-centre distance in seconds (10 s when there is
  none) — the distance is an addition to the paper's question;
- ``dur``, ``L:dur``, ``R:dur``: durations of the segment and its neighbours (s);
- ``energy``: the acoustic energy at the segment centre, in dB below the utterance's loudest
  centre (RMS over 20 ms of audio; the per-phone RMS when only that is known; NaN, which the
  trees route as missing, when the utterance has no audio);
- for trees shared by several phones (class and global back-off trees) also ``self=<s>``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from synthesis.models.base import PhoneTimes
from synthesis.models.cm_table import resistant_phones
from synthesis.types import PARAMETERS, PAUSE, Utterance

CLASS_QUESTIONS: tuple[str, ...] = ("vowel", "pause", "bilabial_stop", "labiodental", "fricative")
"""The left/right class questions of paper §5.1."""

NO_RESISTANT_DISTANCE = 10.0
"""Distance (s) recorded when there is no resistant phone on that side."""

ENERGY_WINDOW = 0.02
"""Seconds of audio around a segment centre whose RMS is its energy."""


def centre_energy(utterance: Utterance, phones: PhoneTimes) -> NDArray[np.float64]:
    """Energy at each segment centre in dB re the loudest (shape (n,)); NaN if unknown."""
    n = len(phones)
    if utterance.audio is not None and utterance.audio.size:
        audio = utterance.audio.astype(np.float64)
        rate = utterance.sample_rate
        half = max(1, round(ENERGY_WINDOW * rate / 2))
        centre = np.round(phones.centres * rate).astype(np.int64)
        lo = np.clip(centre - half, 0, audio.size)
        hi = np.clip(centre + half, 0, audio.size)
        cum = np.concatenate(([0.0], np.cumsum(audio * audio)))
        rms = np.sqrt(np.maximum(cum[hi] - cum[lo], 0.0) / np.maximum(hi - lo, 1))
    elif utterance.energy is not None:
        rms = np.asarray(utterance.energy, dtype=np.float64)
    else:
        return np.full(n, np.nan)
    top = float(rms.max()) if rms.size else 0.0
    if top <= 0.0:
        return np.full(n, -120.0)
    return np.asarray(20.0 * np.log10(np.maximum(rms / top, 1e-6)))


@dataclass(frozen=True)
class FeatureSpace:
    """Column layout, fixed at training time by the vocabulary of phones seen."""

    vocabulary: tuple[str, ...]

    @classmethod
    def from_symbols(cls, symbols: Sequence[str]) -> FeatureSpace:
        """A feature space over ``symbols`` plus the pause (the utterance boundary)."""
        return cls(tuple(sorted(set(symbols) | {PAUSE})))

    def resistant(self, parameter: str) -> tuple[str, ...]:
        """The resistant phones of ``parameter`` that occur in the vocabulary."""
        res = resistant_phones(parameter)
        return tuple(s for s in self.vocabulary if s in res)

    def columns(self, parameter: str, with_self: bool) -> list[str]:
        """Column names, in matrix order."""
        v = self.vocabulary
        res = self.resistant(parameter)
        cols = [f"L={s}" for s in v] + [f"R={s}" for s in v]
        cols += [f"{side}:{q}" for side in "LR" for q in CLASS_QUESTIONS]
        cols += [f"Lres={s}" for s in res] + ["Lres:dist"]
        cols += [f"Rres={s}" for s in res] + ["Rres:dist"]
        cols += ["dur", "L:dur", "R:dur", "energy"]
        if with_self:
            cols += [f"self={s}" for s in v]
        return cols

    def matrix(
        self,
        phones: PhoneTimes,
        energy: NDArray[np.float64],
        parameter: str,
        with_self: bool,
    ) -> NDArray[np.float64]:
        """Feature rows (n, len(columns)) for every phone of one utterance."""
        if parameter not in PARAMETERS:
            raise ValueError(f"unknown parameter {parameter!r}; use one of {PARAMETERS}")
        n, v = len(phones), self.vocabulary
        index = {s: k for k, s in enumerate(v)}
        ids = np.array([index.get(s, -1) for s in phones.symbols])
        left_ids = np.concatenate(([index[PAUSE]], ids[:-1]))
        right_ids = np.concatenate((ids[1:], [index[PAUSE]]))
        blocks = [_one_hot(left_ids, len(v)), _one_hot(right_ids, len(v))]
        klass = np.array([[info.has(q) for q in CLASS_QUESTIONS] for info in phones.infos], float)
        boundary = np.array([[float(q == "pause") for q in CLASS_QUESTIONS]])
        blocks += [np.vstack([boundary, klass[:-1]]), np.vstack([klass[1:], boundary])]
        res = self.resistant(parameter)
        res_index = {s: k for k, s in enumerate(res)}
        left_res, left_dist = _nearest(phones, res_index, step=-1)
        right_res, right_dist = _nearest(phones, res_index, step=1)
        blocks += [_one_hot(left_res, len(res)), left_dist[:, None]]
        blocks += [_one_hot(right_res, len(res)), right_dist[:, None]]
        dur = phones.durations
        blocks.append(
            np.stack(
                [dur, np.concatenate(([0.0], dur[:-1])), np.concatenate((dur[1:], [0.0])), energy],
                axis=1,
            )
        )
        if with_self:
            blocks.append(_one_hot(ids, len(v)))
        out = np.hstack(blocks)
        assert out.shape == (n, len(self.columns(parameter, with_self)))
        return out


def _one_hot(ids: NDArray[np.int64], width: int) -> NDArray[np.float64]:
    """Rows of one-hot codes (n, width); an id of -1 gives a row of zeros."""
    out = np.zeros((ids.shape[0], width))
    ok = ids >= 0
    out[np.flatnonzero(ok), ids[ok]] = 1.0
    return out


def _nearest(
    phones: PhoneTimes, res_index: dict[str, int], step: int
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Index in ``res_index`` (or -1) and distance of the nearest resistant phone on one side."""
    n = len(phones)
    centres = phones.centres
    ids = np.full(n, -1, dtype=np.int64)
    dist = np.full(n, NO_RESISTANT_DISTANCE)
    symbols = phones.symbols
    last: int | None = None
    order = range(n) if step < 0 else range(n - 1, -1, -1)
    for i in order:
        if last is not None:
            ids[i] = res_index[symbols[last]]
            dist[i] = abs(centres[i] - centres[last])
        if symbols[i] in res_index:
            last = i
    return ids, dist
