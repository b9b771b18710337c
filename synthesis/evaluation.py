"""Scoring articulatory models against measured trajectories, k-fold by utterance.

Every score is computed on utterances the model was not trained on: the recordings are split
into k folds (k = ``folds``, at most the number of recordings); each fold is predicted by a
model trained on the other folds, and the errors of all folds are pooled. A model is scored
per parameter by the RMSE and the Pearson correlation r of its prediction against the
measured values, at the measured frames inside the utterance (so both have the same time
base and the corpus's own frame rate).

Two baselines run in the same call, on the same folds:

- ``mean-targets``: context-free mean target per phone, trained per fold, linear
  interpolation between segment centres;
- ``cohen-massaro-default``: the untrained Cohen–Massaro model with its literature table
  (no training, so no folds are needed, but it is scored on the same frames).

Numbers on a corpus of a handful of utterances say little (see the report of
``talkinghead evaluate``): with two recordings, 2 folds train on one speaker's single
utterance and test on another's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import clone
from sklearn.model_selection import KFold

from synthesis.corpora import Corpus, Recording
from synthesis.models import TRAINABLE, CohenMassaro, MeanTargets, load_model
from synthesis.types import PARAMETERS

MODEL = "model"
"""The key of the evaluated model's score (its name is :attr:`Evaluation.model`)."""

BASELINES: tuple[str, ...] = ("mean-targets", "cohen-massaro-default")


@dataclass(frozen=True)
class Score:
    """Per-parameter RMSE and Pearson r (NaN where undefined), over ``n_frames`` frames."""

    rmse: NDArray[np.float64]
    r: NDArray[np.float64]
    n_frames: int

    @classmethod
    def of(cls, predicted: NDArray[np.float64], measured: NDArray[np.float64]) -> Score:
        """Score predictions (n, 4) against measurements (n, 4)."""
        err = predicted - measured
        rmse = np.sqrt(np.mean(err * err, axis=0))
        r = np.array([_pearson(predicted[:, k], measured[:, k]) for k in range(err.shape[1])])
        return cls(rmse, r, int(err.shape[0]))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: {parameter: {"rmse", "r"}}, ``null`` for an undefined r."""
        return {
            name: {"rmse": _num(self.rmse[k]), "r": _num(self.r[k])}
            for k, name in enumerate(PARAMETERS)
        }


def _pearson(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    if a.size < 2 or np.std(a) < 1e-12 or np.std(b) < 1e-12:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def _num(x: float) -> float | None:
    return None if not math.isfinite(float(x)) else round(float(x), 6)


@dataclass(frozen=True)
class Evaluation:
    """Scores of the model and the baselines; ``None`` where a model could not be scored."""

    model: str
    folds: int
    n_recordings: int
    scores: dict[str, Score | None]
    reasons: dict[str, str] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The JSON form printed by ``talkinghead evaluate --json``."""
        return {
            "model": self.model,
            "folds": self.folds,
            "recordings": self.n_recordings,
            "frames": {k: (s.n_frames if s else 0) for k, s in self.scores.items()},
            "scores": {k: (s.to_dict() if s else None) for k, s in self.scores.items()},
            "not_scored": self.reasons,
            "notes": list(self.notes),
        }

    def table(self) -> str:
        """A plain-text table: one row per model and parameter."""
        lines = [
            f"{'model':<26} {'parameter':<16} {'rmse':>8} {'r':>7}",
            "-" * 60,
        ]
        for key, score in self.scores.items():
            name = f"{self.model} (model)" if key == MODEL else key
            if score is None:
                lines.append(f"{name:<26} not scored: {self.reasons.get(key, '')}")
                continue
            for k, p in enumerate(PARAMETERS):
                r = "n/a" if not math.isfinite(score.r[k]) else f"{score.r[k]:.3f}"
                lines.append(f"{name:<26} {p:<16} {score.rmse[k]:>8.4f} {r:>7}")
        lines.append(
            f"({self.n_recordings} recordings, {self.folds}-fold by utterance; "
            f"frames: {', '.join(f'{k} {s.n_frames}' for k, s in self.scores.items() if s)})"
        )
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


def _frames(rec: Recording) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Measured frame times inside the utterance and their values (m, 4)."""
    m = rec.measured.select(PARAMETERS)
    keep = (m.times >= 0.0) & (m.times <= rec.utterance.duration)
    return m.times[keep], m.values[keep]


def _resolve(model: Any, refit: bool) -> tuple[str, Any, bool]:
    """(display name, estimator, trainable?) for a model name, file or estimator."""
    if isinstance(model, str | Path) and str(model) in TRAINABLE:
        return str(model), TRAINABLE[str(model)](), True
    if isinstance(model, str | Path):
        loaded = load_model(model)
        return Path(model).name, (clone(loaded) if refit else loaded), refit
    return type(model).__name__, clone(model), True


def evaluate(
    corpus: Corpus, model: Any = "cart", folds: int = 5, seed: int = 0, refit: bool = True
) -> Evaluation:
    """Score ``model`` and the baselines on ``corpus``, k-fold by utterance.

    ``model`` is a trainable name (``cart``, ``cohen-massaro``, ``mean-targets``), a model
    file (its hyperparameters are retrained per fold; with ``refit=False`` it is scored as
    saved, on every recording, which is only fair if none of them was in its training data),
    or an unfitted estimator.
    """
    if len(corpus) == 0:
        raise ValueError("evaluate: the corpus is empty")
    if folds < 2:
        raise ValueError(f"folds must be at least 2 (k-fold by utterance), got {folds}")
    name, estimator, trainable = _resolve(model, refit)
    n = len(corpus)
    k = min(folds, n)
    frames = [_frames(r) for r in corpus]
    names = [MODEL, *BASELINES]
    preds: dict[str, list[NDArray[np.float64] | None]] = {m: [None] * n for m in names}
    reasons: dict[str, str] = {}
    default = CohenMassaro.default()
    for i, rec in enumerate(corpus):
        preds["cohen-massaro-default"][i] = default.values_at(rec.utterance, frames[i][0])
        if not trainable:
            preds[MODEL][i] = estimator.values_at(rec.utterance, frames[i][0])
    trained = [m for m, t in ((MODEL, trainable), ("mean-targets", True)) if t]
    if n < 2:
        for m in trained:
            reasons[m] = "k-fold by utterance needs at least 2 recordings; the corpus has 1"
    else:
        splits = KFold(k, shuffle=True, random_state=seed).split(np.arange(n))
        for train_idx, test_idx in splits:
            train = [corpus[int(j)] for j in train_idx]
            fitted = {
                m: (clone(estimator) if m == MODEL else MeanTargets()).fit(train) for m in trained
            }
            for j in test_idx:
                rec = corpus[int(j)]
                for m, est in fitted.items():
                    preds[m][int(j)] = est.values_at(rec.utterance, frames[int(j)][0])
    scores: dict[str, Score | None] = {}
    measured = np.concatenate([v for _, v in frames])
    for m in names:
        if any(p is None for p in preds[m]):
            scores[m] = None
            continue
        scores[m] = Score.of(np.concatenate([p for p in preds[m] if p is not None]), measured)
    notes = list(corpus.notes)
    if not trainable:
        notes.append(f"{name} was scored as saved, without retraining; fair only if no "
                     f"recording here was in its training data")  # fmt: skip
    return Evaluation(name, k if n >= 2 else 1, n, scores, reasons, tuple(notes))
