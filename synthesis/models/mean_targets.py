"""The context-free baseline: one mean target per phone, interpolated between segment centres.

Each phone gets the mean of the measured parameters at the centres of its occurrences; a
phone seen fewer than ``min_count`` times takes the mean of its phone-class group
(:func:`synthesis.models.base.backoff_group`), then the corpus mean. Unfitted
(``MeanTargets.default()``), the targets are those of the Cohen–Massaro table. Knots and ends
behave as :mod:`synthesis.models.knots` describes; interpolation is linear by default.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from synthesis import inventory
from synthesis.models.base import (
    PAUSE_HOLD,
    as_utterances,
    backoff_group,
    centre_values,
    frame_times,
    phone_times,
    training_pairs,
)
from synthesis.models.cm_table import table_entry
from synthesis.models.knots import centre_knots, interpolate
from synthesis.types import PARAMETERS, Trajectory, Utterance


class MeanTargets(BaseEstimator):
    """Mean measured target per phone + interpolation (sklearn-style estimator).

    Learned: ``targets_`` (symbol -> (4,)), ``group_targets_`` (group -> (4,)),
    ``global_target_`` (4,) or ``None`` for the table-backed default, ``counts_``.
    """

    def __init__(
        self, min_count: int = 3, interpolation: str = "linear", hold: float = PAUSE_HOLD
    ) -> None:
        self.min_count = min_count
        self.interpolation = interpolation
        self.hold = hold

    @classmethod
    def default(cls, interpolation: str = "linear") -> MeanTargets:
        """Untrained: the targets of the Cohen–Massaro table, context-free."""
        model = cls(interpolation=interpolation)
        model.targets_, model.group_targets_, model.counts_ = {}, {}, {}
        model.global_target_ = None
        return model

    def fit(self, X: Sequence[Any], y: Sequence[Trajectory] | None = None) -> MeanTargets:
        """Average the measured values at phone centres, per phone and per class group."""
        sums: dict[str, list[NDArray[np.float64]]] = defaultdict(list)
        groups: dict[str, list[NDArray[np.float64]]] = defaultdict(list)
        for utt, measured in training_pairs(X, y):
            phones = phone_times(utt)
            inside, values = centre_values(phones, measured)
            for info, ok, row in zip(phones.infos, inside, values, strict=True):
                if ok:
                    sums[info.symbol].append(row)
                    groups[backoff_group(info)].append(row)
        if not sums:
            raise ValueError("fit: no phone centre lies inside the measured frames")
        self.counts_ = {s: len(v) for s, v in sums.items()}
        self.targets_ = {s: np.mean(v, axis=0) for s, v in sums.items() if len(v) >= self.min_count}
        self.group_targets_ = {g: np.mean(v, axis=0) for g, v in groups.items()}
        self.global_target_ = np.mean(np.concatenate([np.array(v) for v in sums.values()]), axis=0)
        return self

    def target(self, symbol: str) -> NDArray[np.float64]:
        """The (4,) target of one phone, after back-off."""
        check_is_fitted(self, "targets_")
        info = inventory.get(symbol)
        if info.symbol in self.targets_:
            return np.asarray(self.targets_[info.symbol])
        if self.global_target_ is None:
            return np.asarray(table_entry(info.symbol).target, dtype=float)
        group = backoff_group(info)
        if group in self.group_targets_:
            return np.asarray(self.group_targets_[group])
        return np.asarray(self.global_target_)

    def values_at(self, utterance: Utterance, times: NDArray[np.float64]) -> NDArray[np.float64]:
        """Parameter values (m, 4) at ``times`` (m,)."""
        phones = phone_times(utterance)
        targets = np.array([self.target(s) for s in phones.symbols])
        kt, kv = centre_knots(phones, targets, self.hold)
        return interpolate(kt, kv, np.asarray(times, dtype=float), self.interpolation)

    def trajectory(self, utterance: Utterance, fps: float = 25.0) -> Trajectory:
        """The trajectory at ``fps`` covering the utterance."""
        times = frame_times(utterance.duration, fps)
        return Trajectory(times, self.values_at(utterance, times), PARAMETERS)

    def predict(self, X: Sequence[Any], fps: float = 25.0) -> list[Trajectory]:
        """Trajectories for utterances (or recordings) ``X``."""
        return [self.trajectory(u, fps) for u in as_utterances(X)]
