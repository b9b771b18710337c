"""Scoring articulatory models against measured trajectories, on data they were not fitted to.

Every score is computed on recordings the model was not trained on. How the recordings are
held out (``by``):

- ``None``: k-fold by utterance (k = ``folds``, at most the number of recordings), shuffled
  with ``seed``;
- ``"recording"``: leave one recording out: each trajectory recording is predicted by a model
  trained on all the others (and on every vowel-midpoint token set);
- ``"speaker"``: leave one speaker out: each speaker's recordings and tokens are predicted by a
  model trained on the other speakers only.

Each fold's errors are pooled. A model is scored per parameter by the RMSE and the Pearson
correlation r of its prediction against the measured values, at the measured frames inside
the utterance (so both have the same time base and the corpus's own frame rate).

In the same call, on the same folds, the baselines:

- ``cohen-massaro``: Cohen–Massaro fitted per fold (what the shipped default is, trained on
  less), left out when it is the evaluated model itself;
- ``cohen-massaro-table``: the hand table (no training, scored on the same frames);
- ``mean-targets``: context-free mean target per phone, trained per fold, linear
  interpolation between segment centres.

Vowel-midpoint tokens (:mod:`synthesis.corpora.midpoints`) have no normalized units, so they
are scored, under ``by="speaker"`` where their speaker is held out, by r alone: the model's
value at the vowel's centre (in its three-phone context) against the raw measurement.

Numbers on a corpus of a handful of utterances say little (see the notes of
``talkinghead evaluate``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import clone
from sklearn.model_selection import KFold

from synthesis.corpora import Corpus, Recording
from synthesis.corpora.midpoints import TokenSet
from synthesis.models import TRAINABLE, CohenMassaro, MeanTargets, load_model
from synthesis.models.cm_fit import FitSettings, token_utterance
from synthesis.types import PARAMETERS

MODEL = "model"
"""The key of the evaluated model's score (its name is :attr:`Evaluation.model`)."""

BASELINES: tuple[str, ...] = ("cohen-massaro", "cohen-massaro-table", "mean-targets")

BY: tuple[str, ...] = ("recording", "speaker")
"""How ``evaluate`` can hold data out besides k-fold by utterance."""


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
    by: str | None = None
    token_r: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    n_tokens: int = 0

    @property
    def held_out(self) -> str:
        """How the folds held data out, in words."""
        if self.by == "recording":
            return "leave one recording out"
        if self.by == "speaker":
            return "leave one speaker out"
        return f"{self.folds}-fold by utterance"

    def to_dict(self) -> dict[str, Any]:
        """The JSON form printed by ``talkinghead evaluate --json``."""
        return {
            "model": self.model,
            "by": self.by or "utterance",
            "held_out": self.held_out,
            "folds": self.folds,
            "recordings": self.n_recordings,
            "frames": {k: (s.n_frames if s else 0) for k, s in self.scores.items()},
            "scores": {k: (s.to_dict() if s else None) for k, s in self.scores.items()},
            "vowel_midpoints": {
                "tokens": self.n_tokens,
                "r": {
                    k: {p: _num(v[i]) for i, p in enumerate(PARAMETERS)}
                    for k, v in self.token_r.items()
                },
            },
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
        for key, token_r in self.token_r.items():
            name = f"{self.model} (model)" if key == MODEL else key
            shown = "  ".join(
                f"{p} {'n/a' if not math.isfinite(v) else f'{v:.3f}'}"
                for p, v in zip(PARAMETERS, token_r, strict=True)
            )
            lines.append(f"{name:<26} vowel midpoints r: {shown}")
        frames = ", ".join(f"{k} {s.n_frames}" for k, s in self.scores.items() if s)
        tokens = f", {self.n_tokens} held-out vowel tokens" if self.token_r else ""
        lines.append(
            f"({self.n_recordings} recordings, {self.held_out}, {self.folds} folds{tokens}; "
            f"frames: {frames})"
        )
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


def _frames(rec: Recording) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Measured frame times inside the utterance and their values (m, 4)."""
    m = rec.measured.select(PARAMETERS)
    keep = (m.times >= 0.0) & (m.times <= rec.utterance.duration)
    return m.times[keep], m.values[keep]


def _resolve(model: Any, refit: bool, trust: bool) -> tuple[str, Any, bool]:
    """(display name, estimator, trainable?) for a model name, file or estimator."""
    if isinstance(model, str | Path) and str(model) in TRAINABLE:
        return str(model), TRAINABLE[str(model)](), True
    if isinstance(model, str | Path):
        loaded = load_model(model, trust=trust)
        return Path(model).name, (clone(loaded) if refit else loaded), refit
    if not refit:
        return type(model).__name__, model, False
    return type(model).__name__, clone(model), True


def _splits(
    corpus: Corpus, by: str | None, folds: int, seed: int
) -> list[tuple[list[int], list[int], list[int], list[int]]]:
    """(train recordings, test recordings, train token sets, test token sets) per fold."""
    n, sets = len(corpus), corpus.token_sets
    every_set = list(range(len(sets)))
    if by is None:
        if n < 2:
            return []
        k = min(folds, n)
        out: list[tuple[list[int], list[int], list[int], list[int]]] = []
        for tr, te in KFold(k, shuffle=True, random_state=seed).split(np.arange(n)):
            out.append(([int(i) for i in tr], [int(i) for i in te], every_set, []))
        return out
    if by == "recording":
        if n < 2:
            return []
        return [([j for j in range(n) if j != i], [i], every_set, []) for i in range(n)]
    if by != "speaker":
        raise ValueError(f"by must be one of {BY} or None, got {by!r}")
    out = []
    for speaker in corpus.speakers:
        test = [i for i, r in enumerate(corpus) if r.speaker == speaker]
        test_sets = [g for g, t in enumerate(sets) if t.speaker == speaker]
        train = [i for i in range(n) if i not in test]
        if not train:
            continue  # nothing left to train the trainable models on
        out.append((train, test, [g for g in every_set if g not in test_sets], test_sets))
    return out


def score_as_saved(
    corpus: Corpus, model: Any, name: str, by: str | None = None, folds: int = 5, seed: int = 0
) -> Evaluation:
    """Score a ready model (no training) beside the baselines, on the folds ``by`` gives."""
    result = evaluate(corpus, model, folds=folds, seed=seed, refit=False, by=by)
    return replace(result, model=name)


def _token_values(model: Any, ts: TokenSet, settings: FitSettings) -> NDArray[np.float64]:
    """A model's values (n, 4) at each token's vowel centre, in its three-phone context."""
    out = np.empty((len(ts), len(PARAMETERS)))
    for k, tok in enumerate(ts.tokens):
        utt = token_utterance(tok.previous, tok.vowel, tok.following, tok.duration, settings)
        out[k] = model.values_at(utt, np.array([utt.phones[1].centre]))[0]
    return out


def evaluate(
    corpus: Corpus,
    model: Any = "cart",
    folds: int = 5,
    seed: int = 0,
    refit: bool = True,
    by: str | None = None,
    trust: bool = False,
    baselines: tuple[str, ...] = BASELINES,
) -> Evaluation:
    """Score ``model`` and the ``baselines`` on ``corpus``, holding out as ``by`` says.

    ``model`` is a trainable name (``cart``, ``cohen-massaro``, ``mean-targets``), a model
    file (its hyperparameters are retrained per fold; with ``refit=False`` it is scored as
    saved, on every recording, which is only fair if none of them was in its training data;
    ``trust`` lets a pickle file load), or an unfitted estimator.
    """
    _check_arguments(corpus, folds, by)
    name, estimator, trainable = _resolve(model, refit, trust)
    n = len(corpus)
    frames = [_frames(r) for r in corpus]
    names = _model_names(baselines, isinstance(estimator, CohenMassaro) and trainable)
    preds: dict[str, list[NDArray[np.float64] | None]] = {m: [None] * n for m in names}
    reasons: dict[str, str] = {}
    table = CohenMassaro.table()
    for i, rec in enumerate(corpus):
        if "cohen-massaro-table" in preds:
            preds["cohen-massaro-table"][i] = table.values_at(rec.utterance, frames[i][0])
        if not trainable:
            preds[MODEL][i] = estimator.values_at(rec.utterance, frames[i][0])
    trained = [m for m in names if m != "cohen-massaro-table" and (m != MODEL or trainable)]
    splits = _splits(corpus, by, folds, seed)
    if not splits:
        for m in trained:
            reasons[m] = f"{by or 'k-fold by utterance'} needs at least 2 recordings to train on"
    fixed = {"cohen-massaro-table": table, **({} if trainable else {MODEL: estimator})}
    token_pred, token_meas = _cross_validate(
        corpus, splits, frames, preds, _makers(estimator, trained), fixed, names
    )
    scores = _scores(preds, frames, names, reasons)
    token_r: dict[str, NDArray[np.float64]] = {}
    if token_meas:
        meas = np.concatenate(token_meas)
        for m in names:
            pred = np.concatenate(token_pred[m])
            token_r[m] = np.array([_pearson(pred[:, k], meas[:, k]) for k in range(4)])
    return Evaluation(
        name,
        len(splits) if splits else 1,
        n,
        scores,
        reasons,
        _notes(corpus, name, trainable, by),
        by,
        token_r,
        len(token_meas and np.concatenate(token_meas)),
    )


def _check_arguments(corpus: Corpus, folds: int, by: str | None) -> None:
    if len(corpus) == 0:
        raise ValueError("evaluate: the corpus has no trajectory recordings to score")
    if by is None and folds < 2:
        raise ValueError(f"folds must be at least 2 (k-fold by utterance), got {folds}")
    if by is not None and by not in BY:
        raise ValueError(f"by must be one of {', '.join(BY)}, got {by!r}")


def _model_names(baselines: tuple[str, ...], trains_cm: bool) -> list[str]:
    """The model's column, then the baselines asked for (the Cohen–Massaro baseline is the
    model itself when the model is a trainable Cohen–Massaro)."""
    unknown = sorted(set(baselines) - set(BASELINES))
    if unknown:
        raise ValueError(f"unknown baselines {unknown}; choose from {BASELINES}")
    return [
        MODEL,
        *(b for b in BASELINES if b in baselines and not (trains_cm and b == "cohen-massaro")),
    ]


def _makers(estimator: Any, trained: list[str]) -> dict[str, Callable[[], Any]]:
    """A fresh unfitted estimator per trained column."""
    makers: dict[str, Callable[[], Any]] = {
        MODEL: lambda: clone(estimator),
        "cohen-massaro": CohenMassaro,
        "mean-targets": MeanTargets,
    }
    return {m: makers[m] for m in trained}


def _cross_validate(
    corpus: Corpus,
    splits: list[tuple[list[int], list[int], list[int], list[int]]],
    frames: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
    preds: dict[str, list[NDArray[np.float64] | None]],
    makers: dict[str, Callable[[], Any]],
    fixed: dict[str, Any],
    names: list[str],
) -> tuple[dict[str, list[NDArray[np.float64]]], list[NDArray[np.float64]]]:
    """Train ``makers`` on each split's training part and predict its held-out recordings
    into ``preds``; returns the token predictions per column and the measured tokens."""
    settings = FitSettings()
    token_pred: dict[str, list[NDArray[np.float64]]] = {m: [] for m in names}
    token_meas: list[NDArray[np.float64]] = []
    sets = corpus.token_sets
    for train_idx, test_idx, train_sets, test_sets in splits:
        items = [corpus[j] for j in train_idx]
        tokens = [sets[g] for g in train_sets]
        fitted = {}
        for m, make in makers.items():
            est = make()
            # Mean targets have no use for tokens; the others take them beside the frames.
            fitted[m] = est.fit(items if m == "mean-targets" else [*items, *tokens])
        for j in test_idx:
            rec = corpus[j]
            for m, est in fitted.items():
                preds[m][j] = est.values_at(rec.utterance, frames[j][0])
        for g in test_sets:
            token_meas.append(sets[g].raw)
            scored = {**fitted, **fixed}
            for m in names:
                token_pred[m].append(_token_values(scored[m], sets[g], settings))
    return token_pred, token_meas


def _scores(
    preds: dict[str, list[NDArray[np.float64] | None]],
    frames: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
    names: list[str],
    reasons: dict[str, str],
) -> dict[str, Score | None]:
    """Each column's score over every recording (None, with a reason, if one is missing)."""
    scores: dict[str, Score | None] = {}
    measured = np.concatenate([v for _, v in frames])
    for m in names:
        if any(p is None for p in preds[m]):
            scores[m] = None
            reasons.setdefault(m, "some recording could not be held out")
            continue
        scores[m] = Score.of(np.concatenate([p for p in preds[m] if p is not None]), measured)
    return scores


def _notes(corpus: Corpus, name: str, trainable: bool, by: str | None) -> tuple[str, ...]:
    notes = list(corpus.notes)
    if not trainable:
        notes.append(
            f"{name} was scored as saved, without retraining; fair only if no "
            f"recording here was in its training data"
        )
    sets = corpus.token_sets
    if sets and by != "speaker":
        notes.append(
            f"{sum(len(t) for t in sets)} vowel-midpoint tokens trained every fold; "
            f"--by speaker scores them held out"
        )
    return tuple(notes)
