"""Articulation informed by the recording: where the voice is known, its loudness and spectral
shape correct the text model's lip opening and jaw.

A recorded voice says when the mouth opens: loud, low-tilted frames are open vowels, quiet
ones closures. :class:`AcousticArticulator` wraps a text model (Cohen–Massaro by default) and
adds to its ``lip_opening`` and ``jaw_rotation``

    Δ(t) = [1, F_lip(t), F_jaw(t), a(t)] · W,

a ridge regression (penalty :attr:`ridge` per frame on every weight but the intercept) of the
measured minus the text model's values on the text model's own values and six acoustic cues
a(t) of the utterance's audio at t (:func:`acoustic_cues`): the frame level between its 5th
and 98th percentile, and the zeroth to fourth cepstra (log energy, spectral tilt and the
coarse shape that follows the first formants), each normalized over the utterance so that
neither the recording level nor the speaker's voice sets them, smoothed over 30 ms. Without
audio (text-only synthesis) the text model's values are returned unchanged.

Fitted on the Haskins recordings, the only shared ones with audio and measured articulation;
:func:`leave_one_recording_out` scores it against the text model on the same folds.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator, clone
from sklearn.utils.validation import check_is_fitted

from synthesis.align.features import HOP_S, features
from synthesis.models.cohen_massaro import CohenMassaro
from synthesis.types import PARAMETERS, Trajectory, Utterance

CORRECTED = ("lip_opening", "jaw_rotation")
"""The parameters the acoustics correct (the others are the text model's)."""
N_CUES = 6
_COLS = [PARAMETERS.index(p) for p in CORRECTED]
_SMOOTH_FRAMES = 6  # 30 ms at the 5 ms hop


def acoustic_cues(
    audio: NDArray[np.floating], rate: int, times: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The six cues (m, 6) of ``audio`` (n,) at ``times`` (m,) seconds (see the module
    docstring)."""
    f = features(np.asarray(audio, dtype=np.float64), rate)
    lo, hi = np.percentile(f.energy_db, 5), np.percentile(f.energy_db, 98)
    ceps = np.hstack([f.c0[:, None], f.cepstra[:, :4]])
    cols = [(f.energy_db - lo) / max(hi - lo, 1e-9)]
    cols += [(ceps[:, k] - ceps[:, k].mean()) / (ceps[:, k].std() + 1e-9) for k in range(5)]
    kernel = np.ones(_SMOOTH_FRAMES) / _SMOOTH_FRAMES
    smooth = np.stack([np.convolve(c, kernel, mode="same") for c in cols], axis=1)
    grid = np.arange(f.n_frames) * HOP_S
    return np.stack([np.interp(times, grid, smooth[:, j]) for j in range(N_CUES)], axis=1)


def _design(base: NDArray[np.float64], cues: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.hstack([np.ones((base.shape[0], 1)), base[:, _COLS], cues])


class AcousticArticulator(BaseEstimator):
    """A text model corrected by the audio (sklearn-style; see the module docstring).

    Parameters: ``base`` (a text model; unfitted, it is fitted in :meth:`fit` on the same
    data; ``None``: :class:`CohenMassaro`), ``ridge``. Learned: ``base_`` and ``weights_``
    (1 + 2 + 6, 2), ``n_frames_``.
    """

    def __init__(self, base: Any = None, ridge: float = 0.1) -> None:
        self.base = base
        self.ridge = ridge

    def fit(self, X: Sequence[Any], y: None = None) -> AcousticArticulator:
        """Fit the base (if unfitted) on ``X`` (recordings and token sets), then the
        correction on the recordings of ``X`` that have audio."""
        del y
        base = CohenMassaro() if self.base is None else self.base
        if not hasattr(base, "params_") and not hasattr(base, "trees_"):
            base = clone(base).fit(X)
        rows, targets = [], []
        for rec in X:
            utt = getattr(rec, "utterance", None)
            if utt is None or utt.audio is None:
                continue
            m = rec.measured.select(PARAMETERS)
            keep = (m.times >= 0.0) & (m.times <= utt.duration)
            t, measured = m.times[keep], m.values[keep]
            predicted = base.values_at(utt, t)
            rows.append(_design(predicted, acoustic_cues(utt.audio, utt.sample_rate, t)))
            targets.append(measured[:, _COLS] - predicted[:, _COLS])
        if not rows:
            raise ValueError("AcousticArticulator.fit: no recording with audio to fit on")
        a, b = np.concatenate(rows), np.concatenate(targets)
        penalty = float(self.ridge) * a.shape[0] * np.eye(a.shape[1])
        penalty[0, 0] = 0.0
        self.weights_ = np.linalg.solve(a.T @ a + penalty, a.T @ b)
        self.base_ = base
        self.n_frames_ = int(a.shape[0])
        return self

    def values_at(self, utterance: Utterance, times: NDArray[np.float64]) -> NDArray[np.float64]:
        """Values (m, 4) at ``times``: the base's, corrected where the utterance has audio."""
        check_is_fitted(self, "weights_")
        t = np.asarray(times, dtype=np.float64)
        out = np.array(self.base_.values_at(utterance, t), dtype=np.float64)
        if utterance.audio is None:
            return out
        cues = acoustic_cues(utterance.audio, utterance.sample_rate, t)
        out[:, _COLS] = np.clip(out[:, _COLS] + _design(out, cues) @ self.weights_, 0.0, 1.0)
        return out

    def trajectory(self, utterance: Utterance, fps: float = 25.0) -> Trajectory:
        """The trajectory at ``fps`` covering the utterance."""
        from synthesis.models.base import frame_times

        times = frame_times(utterance.duration, fps)
        return Trajectory(times, self.values_at(utterance, times), PARAMETERS)


def leave_one_recording_out(corpus: Any, ridge: float = 0.1) -> dict[str, Any]:
    """Text-only against audio-informed on every recording of ``corpus`` with audio, each
    predicted by models fitted without it (the Cohen–Massaro base on all the other
    recordings and token sets, the correction on the other recordings with audio).

    Returns ``{"held_out": [names], "text": Score, "audio": Score}`` over the pooled frames.
    """
    from synthesis.evaluation import Score

    with_audio = [r for r in corpus if r.utterance.audio is not None]
    preds: dict[str, list[NDArray[np.float64]]] = {"text": [], "audio": []}
    measured = []
    for test in with_audio:
        train = [r for r in corpus if r is not test]
        if not any(r.utterance.audio is not None for r in train):
            continue
        base = CohenMassaro().fit([*train, *corpus.token_sets])
        model = AcousticArticulator(base, ridge).fit(train)
        m = test.measured.select(PARAMETERS)
        keep = (m.times >= 0.0) & (m.times <= test.utterance.duration)
        preds["text"].append(base.values_at(test.utterance, m.times[keep]))
        preds["audio"].append(model.values_at(test.utterance, m.times[keep]))
        measured.append(m.values[keep])
    if not measured:
        raise ValueError("leave_one_recording_out needs two recordings with audio")
    y = np.concatenate(measured)
    return {
        "held_out": [r.name for r in with_audio],
        "text": Score.of(np.concatenate(preds["text"]), y),
        "audio": Score.of(np.concatenate(preds["audio"]), y),
    }
