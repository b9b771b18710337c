"""CART target selection (paper §5.1): a pruned regression tree per phone and parameter.

Training: every occurrence of a phone in the corpus gives one pair (x_n, y_n): x_n the
question set of :mod:`synthesis.models.features`, y_n the measured parameters at the segment
centre. A phone with at least ``min_occurrences`` occurrences gets its own tree per parameter
(:func:`synthesis.models.pruning.fit_pruned_tree`); rarer phones back off to a tree for their
phone-class group (:func:`synthesis.models.base.backoff_group`). What a group too rare for a
tree of its own backs off to is ``prior``:

- ``"cohen-massaro"`` (the default): a Cohen–Massaro model fitted on the same training data
  (:meth:`CohenMassaro.fit`, its default settings). The trees then learn the **residual**
  y_n - F(c_n) of the measured value against that model at the segment centre, and the last
  back-off is the residual 0: the fitted Cohen–Massaro value itself. A tree refines the prior
  where it has data; where it has none the model is the prior, so a small corpus degrades to
  the fitted Cohen–Massaro model instead of to a constant. Synthesis adds the residuals
  (placed at the centres, interpolated as below) to the prior's trajectory.
- ``"none"``: paper §5.1 as it stands: the trees learn y_n itself and the last back-off is one
  global tree over every occurrence. Phones never seen use their group's tree or the global
  one; synthesis interpolates the selected targets.

Phone trees are keyed by the phone's target key (:func:`synthesis.inventory.czech_map.
target_key`, with the Cohen–Massaro prior), so English ``ɑː`` and ``ʌ`` occurrences train the
tree Czech ``a`` and ``aː`` use.

Interpolation: the targets (or residuals) are placed at the segment centres (long pauses held)
and interpolated with the shape-preserving PCHIP spline at any frame rate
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
from synthesis.inventory.czech_map import target_key
from synthesis.models.base import (
    PAUSE_HOLD,
    PhoneTimes,
    as_utterances,
    backoff_group,
    centre_values,
    frame_times,
    phone_times,
    split_training,
)
from synthesis.models.cohen_massaro import CohenMassaro
from synthesis.models.features import FeatureSpace, centre_energy
from synthesis.models.knots import centre_knots, interpolate
from synthesis.models.pruning import PrunedTree, fit_pruned_tree
from synthesis.types import PARAMETER_RANGES, PARAMETERS, Trajectory, Utterance

GLOBAL = "global"
PRIORS: tuple[str, ...] = ("cohen-massaro", "none")
"""What the last back-off is (see the module docstring)."""

_LOW = np.array([PARAMETER_RANGES[p][0] for p in PARAMETERS])
_HIGH = np.array([PARAMETER_RANGES[p][1] for p in PARAMETERS])


def _phone_key(symbol: str) -> str:
    return f"phone:{symbol}"


def _group_key(group: str) -> str:
    return f"class:{group}"


class CartArticulator(BaseEstimator):
    """Regression-tree target selection (sklearn estimator; persist with ``save_model``).

    Parameters: ``min_samples_leaf`` N_min; ``min_occurrences`` below which a phone backs off
    to its class tree; ``cv_folds`` (10 in the paper); ``max_alphas`` pruning-path points
    cross-validated at most; ``fps`` of :meth:`predict`; ``interpolation`` ("pchip");
    ``hold`` for long pauses; ``random_state`` for the CV folds; ``prior`` the last back-off
    (:data:`PRIORS`).

    Learned: ``prior_`` (the fitted :class:`CohenMassaro`, or ``None``), ``feature_space_``,
    ``trees_`` ({(tree key, parameter): PrunedTree}), ``phone_trees_`` (symbol -> tree key),
    ``fell_back_`` (symbol -> class key, global key or ``"prior"``, for the phones that backed
    off), ``counts_`` (occurrences per phone), ``skipped_`` (phones whose centre lay outside
    the measured frames).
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
        prior: str = "cohen-massaro",
    ) -> None:
        self.min_samples_leaf = min_samples_leaf
        self.min_occurrences = min_occurrences
        self.cv_folds = cv_folds
        self.max_alphas = max_alphas
        self.fps = fps
        self.interpolation = interpolation
        self.hold = hold
        self.random_state = random_state
        self.prior = prior

    # --- training ---------------------------------------------------------------------------

    def fit(self, X: Sequence[Any], y: Sequence[Trajectory] | None = None) -> CartArticulator:
        """Grow and prune the trees on recordings ``X`` (or utterances ``X`` with ``y``);
        vowel-midpoint token sets in ``X`` train the Cohen–Massaro prior only."""
        if self.min_samples_leaf < 1 or self.min_occurrences < 1 or self.cv_folds < 2:
            raise ValueError(
                "min_samples_leaf and min_occurrences must be >= 1 and cv_folds >= 2, got "
                f"{self.min_samples_leaf}, {self.min_occurrences}, {self.cv_folds}"
            )
        if self.prior not in PRIORS:
            raise ValueError(f"unknown CART prior {self.prior!r}; use one of {PRIORS}")
        series, token_sets = split_training(X, y)
        if not series:
            raise ValueError("CART needs recordings with measured trajectories, not only tokens")
        prior = None
        if self.prior == "cohen-massaro":
            prior = CohenMassaro().fit([*series, *token_sets])
        data, counts, skipped = _centre_data(series, prior)
        self.prior_ = prior
        space = FeatureSpace.from_symbols(list(counts))
        keys, fell_back = self._assign_trees(counts)
        self.feature_space_ = space
        self.phone_trees_ = keys
        self.fell_back_ = fell_back
        self.counts_ = dict(counts)
        self.skipped_ = skipped
        self.trees_: dict[tuple[str, str], PrunedTree] = {}
        for p, parameter in enumerate(PARAMETERS):
            rows, targets = _tree_rows(data, space, keys, p, global_sees_all=prior is None)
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

    def _tree_symbol(self, symbol: str) -> str:
        """The symbol a phone's own tree is named by: its target key with the C–M prior."""
        return target_key(symbol) if self.prior == "cohen-massaro" else symbol

    def _assign_trees(self, counts: Counter[str]) -> tuple[dict[str, str], dict[str, str]]:
        """Tree key of each seen phone, and the phones that backed off (with their key)."""
        by_key: Counter[str] = Counter()
        for s, c in counts.items():
            by_key[self._tree_symbol(s)] += c
        group_counts: Counter[str] = Counter()
        for s, c in counts.items():
            if by_key[self._tree_symbol(s)] < self.min_occurrences:
                group_counts[backoff_group(inventory.get(s))] += c
        last = GLOBAL if self.prior == "none" else "prior"
        keys: dict[str, str] = {}
        fell_back: dict[str, str] = {}
        for s in counts:
            if by_key[self._tree_symbol(s)] >= self.min_occurrences:
                keys[s] = _phone_key(self._tree_symbol(s))
                continue
            group = backoff_group(inventory.get(s))
            keys[s] = _group_key(group) if group_counts[group] >= self.min_occurrences else last
            fell_back[s] = keys[s]
        return keys, fell_back

    # --- synthesis --------------------------------------------------------------------------

    def _key_for(self, symbol: str, parameter: str) -> str | None:
        """The tree a phone uses for ``parameter``; ``None`` is the prior (residual 0)."""
        key = self.phone_trees_.get(symbol)
        if key is None:  # unseen in training: a tree of its target key, else its class's
            own = _phone_key(self._tree_symbol(symbol))
            key = own if (own, parameter) in self.trees_ else None
        if key is None or (key, parameter) not in self.trees_:
            key = _group_key(backoff_group(inventory.get(symbol)))
        if (key, parameter) in self.trees_:
            return key
        return GLOBAL if self.prior_ is None else None

    def predict_targets(self, utterance: Utterance) -> NDArray[np.float64]:
        """The selected target of every phone (its value at the segment centre), (n, 4)."""
        selected = self.predict_selected(utterance)
        if self.prior_ is None:
            return selected
        centres = phone_times(utterance).centres
        return np.clip(self.prior_.values_at(utterance, centres) + selected, _LOW, _HIGH)

    def predict_selected(self, utterance: Utterance) -> NDArray[np.float64]:
        """What the trees select for every phone, shape (n_phones, 4): the target itself
        without a prior, the residual on top of the prior's centre value with one (0 where
        a phone backs off to the prior)."""
        check_is_fitted(self, "trees_")
        phones = phone_times(utterance)
        energy = centre_energy(utterance, phones)
        space: FeatureSpace = self.feature_space_
        out = np.zeros((len(phones), len(PARAMETERS)))
        for p, parameter in enumerate(PARAMETERS):
            shared = space.matrix(phones, energy, parameter, with_self=True)
            own_width = len(space.columns(parameter, with_self=False))
            keys = [self._key_for(s, parameter) for s in phones.symbols]
            for key in set(keys):
                if key is None:
                    continue
                idx = np.flatnonzero([k == key for k in keys])
                x = shared[idx, :own_width] if key.startswith("phone:") else shared[idx]
                out[idx, p] = self.trees_[(key, parameter)].predict(x)
        return out

    def values_at(self, utterance: Utterance, times: NDArray[np.float64]) -> NDArray[np.float64]:
        """Parameter values (m, 4) at ``times`` (m,): targets (or the prior plus residuals)
        at the centres, interpolated."""
        selected = self.predict_selected(utterance)
        times = np.asarray(times, dtype=float)
        kt, kv = centre_knots(phone_times(utterance), selected, self.hold)
        curve = interpolate(kt, kv, times, self.interpolation)
        if self.prior_ is None:
            return curve
        return np.clip(self.prior_.values_at(utterance, times) + curve, _LOW, _HIGH)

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
        phones that fell back to a class tree, the global tree or the prior."""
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
            "prior": self.prior if self.prior_ is not None else "none",
            "phones": len(self.counts_),
            "own_trees": sorted(s for s, k in self.phone_trees_.items() if k.startswith("phone:")),
            "fell_back": dict(sorted(self.fell_back_.items())),
            "n_fell_back": len(self.fell_back_),
            "occurrences": int(sum(self.counts_.values())),
            "skipped_outside_measurement": int(self.skipped_),
            "parameters": per_param,
        }


_CentreData = list[tuple[PhoneTimes, NDArray[np.float64], NDArray[np.bool_], NDArray[Any]]]


def _centre_data(
    series: Sequence[Any], prior: CohenMassaro | None
) -> tuple[_CentreData, Counter[str], int]:
    """Per recording (phone times, centre energies, centre-inside mask, the values at the
    centres less the prior's), the count of each phone with its centre inside the measured
    frames, and how many centres fell outside; ``ValueError`` if none fell inside."""
    data: _CentreData = []
    counts: Counter[str] = Counter()
    skipped = 0
    for item in series:
        utt, measured = item.utterance, item.measured
        phones = phone_times(utt)
        inside, values = centre_values(phones, measured)
        if prior is not None:
            values = values - prior.values_at(utt, phones.centres)
        data.append((phones, centre_energy(utt, phones), inside, values))
        counts.update(s for s, ok in zip(phones.symbols, inside, strict=True) if ok)
        skipped += int((~inside).sum())
    if not counts:
        raise ValueError("fit: no phone centre lies inside the measured frames")
    return data, counts, skipped


def _tree_rows(
    data: _CentreData,
    space: FeatureSpace,
    keys: dict[str, str],
    p: int,
    global_sees_all: bool,
) -> tuple[dict[str, list[NDArray[np.float64]]], dict[str, list[NDArray[np.float64]]]]:
    """The feature rows and targets of parameter ``p`` for each tree key: a phone's own tree
    sees its own columns only, a group tree all; without a prior the global tree sees every
    centre."""
    parameter = PARAMETERS[p]
    own_width = len(space.columns(parameter, with_self=False))
    rows: dict[str, list[NDArray[np.float64]]] = defaultdict(list)
    targets: dict[str, list[NDArray[np.float64]]] = defaultdict(list)
    for phones, energy, inside, values in data:
        shared = space.matrix(phones, energy, parameter, with_self=True)
        for i, info in enumerate(phones.infos):
            if not inside[i]:
                continue
            key = keys[info.symbol]
            if key.startswith("phone:"):
                rows[key].append(shared[i, :own_width])
            elif key != "prior":
                rows[key].append(shared[i])
            if key != "prior":
                targets[key].append(values[i, p])
            if global_sees_all and key != GLOBAL:  # the global tree sees everything
                rows[GLOBAL].append(shared[i])
                targets[GLOBAL].append(values[i, p])
    return rows, targets
