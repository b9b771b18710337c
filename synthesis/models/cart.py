"""CART target selection (paper §5.1): a pruned regression tree per phone and parameter.

Training: every occurrence of a phone in the corpus gives one pair (x_n, y_n): x_n the
question set of :mod:`synthesis.models.features`, y_n the measured parameters at the segment
centre. A phone with at least ``min_occurrences`` occurrences gets its own tree per parameter
(:func:`synthesis.models.pruning.fit_pruned_tree`); rarer phones back off to a tree for their
phone-class group (:func:`synthesis.models.base.backoff_group`), and a group that is itself
too rare to the global tree. Phones never seen in training use their group's tree or the global
one, so any inventory phone can be synthesized.

Synthesis: the predicted targets are placed at the segment centres (long pauses held) and
interpolated with the shape-preserving PCHIP spline at any frame rate
(:mod:`synthesis.models.knots`).
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from synthesis import inventory
from synthesis.models.base import (
    PAUSE_HOLD,
    PhoneTimes,
    as_utterances,
    backoff_group,
    centre_values,
    frame_times,
    phone_times,
    training_pairs,
)
from synthesis.models.features import FeatureSpace, centre_energy
from synthesis.models.knots import centre_knots, interpolate
from synthesis.models.pruning import PrunedTree, fit_pruned_tree
from synthesis.types import PARAMETERS, Trajectory, Utterance

GLOBAL = "global"


def _phone_key(symbol: str) -> str:
    return f"phone:{symbol}"


def _group_key(group: str) -> str:
    return f"class:{group}"


class CartArticulator(BaseEstimator):
    """Regression-tree target selection (sklearn estimator; persist with ``save_model``).

    Parameters: ``min_samples_leaf`` N_min; ``min_occurrences`` below which a phone backs off
    to its class tree; ``cv_folds`` (10 in the paper); ``max_alphas`` pruning-path points
    cross-validated at most; ``fps`` of :meth:`predict`; ``interpolation`` ("pchip");
    ``hold`` for long pauses; ``random_state`` for the CV folds.

    Learned: ``feature_space_``, ``trees_`` ({(tree key, parameter): PrunedTree}),
    ``phone_trees_`` (symbol -> tree key), ``fell_back_`` (symbol -> class or global key, for
    the phones that backed off), ``counts_`` (occurrences per phone), ``skipped_`` (phones
    whose centre lay outside the measured frames).
    """

    def __init__(
        self,
        min_samples_leaf: int = 5,
        min_occurrences: int = 20,
        cv_folds: int = 10,
        max_alphas: int = 30,
        fps: float = 25.0,
        interpolation: str = "pchip",
        hold: float = PAUSE_HOLD,
        random_state: int = 0,
    ) -> None:
        self.min_samples_leaf = min_samples_leaf
        self.min_occurrences = min_occurrences
        self.cv_folds = cv_folds
        self.max_alphas = max_alphas
        self.fps = fps
        self.interpolation = interpolation
        self.hold = hold
        self.random_state = random_state

    # --- training ---------------------------------------------------------------------------

    def fit(self, X: Sequence[Any], y: Sequence[Trajectory] | None = None) -> CartArticulator:
        """Grow and prune the trees on recordings ``X`` (or utterances ``X`` with ``y``)."""
        if self.min_samples_leaf < 1 or self.min_occurrences < 1 or self.cv_folds < 2:
            raise ValueError(
                "min_samples_leaf and min_occurrences must be >= 1 and cv_folds >= 2, got "
                f"{self.min_samples_leaf}, {self.min_occurrences}, {self.cv_folds}"
            )
        data: list[tuple[PhoneTimes, NDArray[np.float64], NDArray[np.bool_], NDArray[Any]]] = []
        counts: Counter[str] = Counter()
        skipped = 0
        for utt, measured in training_pairs(X, y):
            phones = phone_times(utt)
            inside, values = centre_values(phones, measured)
            data.append((phones, centre_energy(utt, phones), inside, values))
            counts.update(s for s, ok in zip(phones.symbols, inside, strict=True) if ok)
            skipped += int((~inside).sum())
        if not counts:
            raise ValueError("fit: no phone centre lies inside the measured frames")
        space = FeatureSpace.from_symbols(list(counts))
        keys, fell_back = self._assign_trees(counts)
        self.feature_space_ = space
        self.phone_trees_ = keys
        self.fell_back_ = fell_back
        self.counts_ = dict(counts)
        self.skipped_ = skipped
        self.trees_: dict[tuple[str, str], PrunedTree] = {}
        for p, parameter in enumerate(PARAMETERS):
            rows: dict[str, list[NDArray[np.float64]]] = defaultdict(list)
            targets: dict[str, list[NDArray[np.float64]]] = defaultdict(list)
            for phones, energy, inside, values in data:
                shared = space.matrix(phones, energy, parameter, with_self=True)
                own_width = len(space.columns(parameter, with_self=False))
                for i, info in enumerate(phones.infos):
                    if not inside[i]:
                        continue
                    key = keys[info.symbol]
                    row = shared[i, :own_width] if key.startswith("phone:") else shared[i]
                    rows[key].append(row)
                    targets[key].append(values[i, p])
                    if key != GLOBAL:  # the global tree learns from every occurrence
                        rows[GLOBAL].append(shared[i])
                        targets[GLOBAL].append(values[i, p])
            for key in rows:
                self.trees_[(key, parameter)] = fit_pruned_tree(
                    np.array(rows[key]),
                    np.array(targets[key]),
                    min_samples_leaf=self.min_samples_leaf,
                    cv_folds=self.cv_folds,
                    max_alphas=self.max_alphas,
                    random_state=self.random_state,
                )
        return self

    def _assign_trees(self, counts: Counter[str]) -> tuple[dict[str, str], dict[str, str]]:
        """Tree key of each seen phone, and the phones that backed off (with their key)."""
        group_counts: Counter[str] = Counter()
        for s, c in counts.items():
            if c < self.min_occurrences:
                group_counts[backoff_group(inventory.get(s))] += c
        keys: dict[str, str] = {}
        fell_back: dict[str, str] = {}
        for s, c in counts.items():
            if c >= self.min_occurrences:
                keys[s] = _phone_key(s)
                continue
            group = backoff_group(inventory.get(s))
            keys[s] = _group_key(group) if group_counts[group] >= self.min_occurrences else GLOBAL
            fell_back[s] = keys[s]
        return keys, fell_back

    # --- synthesis --------------------------------------------------------------------------

    def _key_for(self, symbol: str, parameter: str) -> str:
        key = self.phone_trees_.get(symbol)
        if key is None:  # unseen in training: its class tree if there is one
            key = _group_key(backoff_group(inventory.get(symbol)))
        return key if (key, parameter) in self.trees_ else GLOBAL

    def predict_targets(self, utterance: Utterance) -> NDArray[np.float64]:
        """The selected target of every phone, shape (n_phones, 4)."""
        check_is_fitted(self, "trees_")
        phones = phone_times(utterance)
        energy = centre_energy(utterance, phones)
        space: FeatureSpace = self.feature_space_
        out = np.empty((len(phones), len(PARAMETERS)))
        for p, parameter in enumerate(PARAMETERS):
            shared = space.matrix(phones, energy, parameter, with_self=True)
            own_width = len(space.columns(parameter, with_self=False))
            keys = [self._key_for(s, parameter) for s in phones.symbols]
            for key in set(keys):
                idx = np.flatnonzero([k == key for k in keys])
                x = shared[idx, :own_width] if key.startswith("phone:") else shared[idx]
                out[idx, p] = self.trees_[(key, parameter)].predict(x)
        return out

    def values_at(self, utterance: Utterance, times: NDArray[np.float64]) -> NDArray[np.float64]:
        """Parameter values (m, 4) at ``times`` (m,): targets at centres, interpolated."""
        targets = self.predict_targets(utterance)
        kt, kv = centre_knots(phone_times(utterance), targets, self.hold)
        return interpolate(kt, kv, np.asarray(times, dtype=float), self.interpolation)

    def trajectory(self, utterance: Utterance, fps: float | None = None) -> Trajectory:
        """The trajectory at ``fps`` (default the model's ``fps``) covering the utterance."""
        times = frame_times(utterance.duration, self.fps if fps is None else fps)
        return Trajectory(times, self.values_at(utterance, times), PARAMETERS)

    def predict(self, X: Sequence[Any]) -> list[Trajectory]:
        """Trajectories at ``fps`` for utterances (or recordings) ``X``."""
        return [self.trajectory(u) for u in as_utterances(X)]

    # --- reporting and persistence ----------------------------------------------------------

    def report(self) -> dict[str, Any]:
        """What was learned: per parameter the trees (samples, leaves, α, CV error), and the
        phones that fell back to a class or the global tree."""
        check_is_fitted(self, "trees_")
        per_param: dict[str, Any] = {}
        for parameter in PARAMETERS:
            trees = {k: t for (k, p), t in self.trees_.items() if p == parameter}
            cv = [t.cv_mse for t in trees.values() if np.isfinite(t.cv_mse)]
            weights = [t.n_samples for t in trees.values() if np.isfinite(t.cv_mse)]
            per_param[parameter] = {
                "trees": {
                    k: {
                        "samples": t.n_samples,
                        "leaves": t.n_leaves,
                        "alpha": None if not np.isfinite(t.alpha) else t.alpha,
                        "cv_mse": None if not np.isfinite(t.cv_mse) else t.cv_mse,
                    }
                    for k, t in sorted(trees.items())
                },
                "cv_rmse": float(np.sqrt(np.average(cv, weights=weights))) if cv else None,
                "total_leaves": int(sum(t.n_leaves for t in trees.values())),
            }
        return {
            "phones": len(self.counts_),
            "own_trees": sorted(s for s, k in self.phone_trees_.items() if k.startswith("phone:")),
            "fell_back": dict(sorted(self.fell_back_.items())),
            "n_fell_back": len(self.fell_back_),
            "occurrences": int(sum(self.counts_.values())),
            "skipped_outside_measurement": int(self.skipped_),
            "parameters": per_param,
        }
