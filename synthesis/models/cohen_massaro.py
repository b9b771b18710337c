"""The Cohen–Massaro coarticulation model (the default articulatory model).

For phone s and parameter p, the dominance at time t is

    D_sp(t) = α_sp · exp(-θ_sp · |t - c_s|^c),  θ = θ_before for t < c_s, θ_after otherwise,

with c_s the segment centre, and the trajectory is the dominance-weighted mean of targets

    F_p(t) = Σ_s D_sp(t) T_sp / Σ_s D_sp(t).

θ comes from the table's spreads as θ = spread^-c. Two refinements, both documented in
:mod:`synthesis.models.base`: a long pause is held (its distance |t - c_s| is measured from the
edge of its held interior, so its dominance is α throughout that interior), and the sums are
computed in log space over the phones near each frame (phones more than eight segments and
beyond the reach of exp(-30) away are dropped; their weight is below 1e-13).

``CohenMassaro.default()`` is the model with the literature table of
:mod:`synthesis.models.cm_table`; :meth:`CohenMassaro.fit` learns the targets from a corpus by
least squares (ridge-regularized towards the table) and searches a per-parameter scale of θ.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from synthesis.models.base import (
    PAUSE_HOLD,
    PhoneTimes,
    frame_times,
    phone_times,
    training_pairs,
)
from synthesis.models.cm_table import EXPONENT_C, table_entry
from synthesis.types import PARAMETERS, Trajectory, Utterance

_NEIGHBOURS = 8  # phones either side of a chunk always included
_LOG_CUTOFF = 30.0  # dominance below exp(-30)·α is dropped
_CHUNK = 256  # frames per block


def dominance_arrays(
    phones: PhoneTimes,
    exponent: float = EXPONENT_C,
    theta_scale: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """log α, θ_before, θ_after of each phone from the table, each of shape (n, 4)."""
    entries = [table_entry(s) for s in phones.symbols]
    log_alpha = np.log(np.array([e.alpha for e in entries]))
    theta_b = np.array([e.spread_before for e in entries]) ** (-exponent)
    theta_a = np.array([e.spread_after for e in entries]) ** (-exponent)
    if theta_scale is not None:
        theta_b, theta_a = theta_b * theta_scale, theta_a * theta_scale
    return log_alpha, theta_b, theta_a


def _held_halfwidth(phones: PhoneTimes) -> NDArray[np.float64]:
    """Half-width (n,) of each phone's held interior: nonzero only for long pauses."""
    pause = np.array([i.is_pause for i in phones.infos])
    return np.where(pause, np.maximum(0.5 * phones.durations - PAUSE_HOLD, 0.0), 0.0)


def dominance_weights(
    times: NDArray[np.float64],
    phones: PhoneTimes,
    log_alpha: NDArray[np.float64],
    theta_before: NDArray[np.float64],
    theta_after: NDArray[np.float64],
    exponent: float = EXPONENT_C,
) -> Iterator[tuple[slice, slice, NDArray[np.float64]]]:
    """Normalized dominances D/ΣD in blocks: yields (frame slice, phone slice, W (m, n, 4))."""
    centres, held = phones.centres, _held_halfwidth(phones)
    n = len(phones)
    theta_min = float(np.min(np.minimum(theta_before, theta_after)))
    reach = float((_LOG_CUTOFF / theta_min) ** (1.0 / exponent)) + float(held.max(initial=0.0))
    for f0 in range(0, times.shape[0], _CHUNK):
        block = times[f0 : f0 + _CHUNK]
        lo_t, hi_t = float(block[0]), float(block[-1])
        first = int(np.searchsorted(phones.ends, lo_t, side="right"))
        last = int(np.searchsorted(phones.starts, hi_t, side="left"))
        p0 = min(max(first - _NEIGHBOURS, 0), int(np.searchsorted(centres, lo_t - reach)))
        p1 = max(min(last + _NEIGHBOURS, n), int(np.searchsorted(centres, hi_t + reach)))
        p0, p1 = max(p0, 0), min(max(p1, p0 + 1), n)
        tau = block[:, None] - centres[None, p0:p1]  # (m, k)
        dist = np.maximum(np.abs(tau) - held[None, p0:p1], 0.0) ** exponent
        theta = np.where(tau[:, :, None] < 0, theta_before[None, p0:p1], theta_after[None, p0:p1])
        log_d = log_alpha[None, p0:p1] - theta * dist[:, :, None]  # (m, k, 4)
        log_d -= log_d.max(axis=1, keepdims=True)
        w = np.exp(log_d)
        w /= w.sum(axis=1, keepdims=True)
        yield slice(f0, f0 + block.shape[0]), slice(p0, p1), w


def blend(
    times: NDArray[np.float64],
    phones: PhoneTimes,
    targets: NDArray[np.float64],
    log_alpha: NDArray[np.float64],
    theta_before: NDArray[np.float64],
    theta_after: NDArray[np.float64],
    exponent: float = EXPONENT_C,
) -> NDArray[np.float64]:
    """F_p(t) at ``times`` (m,) for per-phone ``targets`` (n, 4); returns (m, 4)."""
    out = np.empty((times.shape[0], targets.shape[1]))
    for fs, ps, w in dominance_weights(
        times, phones, log_alpha, theta_before, theta_after, exponent
    ):
        out[fs] = np.einsum("mkp,kp->mp", w, targets[ps])
    return out


class CohenMassaro(BaseEstimator):
    """Cohen–Massaro coarticulation (sklearn-style estimator).

    Parameters: ``exponent`` c; ``ridge`` λ pulling fitted targets towards the table (in units
    of frames); ``theta_scales`` the θ multipliers searched per parameter in :meth:`fit`;
    ``fit_fps`` the rate at which measured frames are used for fitting.

    Learned: ``targets_`` (symbol -> (4,) targets; phones not in it use the table),
    ``theta_scale_`` (4,), ``train_rmse_`` (4,), ``n_frames_``.
    """

    def __init__(
        self,
        exponent: float = EXPONENT_C,
        ridge: float = 1.0,
        theta_scales: Sequence[float] = (0.5, 0.7, 1.0, 1.4, 2.0),
        fit_fps: float = 50.0,
    ) -> None:
        self.exponent = exponent
        self.ridge = ridge
        self.theta_scales = theta_scales
        self.fit_fps = fit_fps

    @classmethod
    def default(cls) -> CohenMassaro:
        """The untrained model: targets and dominances of the literature table."""
        model = cls()
        model.targets_ = {}
        model.theta_scale_ = np.ones(len(PARAMETERS))
        model.train_rmse_ = np.full(len(PARAMETERS), np.nan)
        model.n_frames_ = 0
        return model

    def _targets(self, phones: PhoneTimes) -> NDArray[np.float64]:
        return np.array(
            [self.targets_.get(s, table_entry(s).target) for s in phones.symbols], dtype=float
        )

    def values_at(self, utterance: Utterance, times: NDArray[np.float64]) -> NDArray[np.float64]:
        """Parameter values (m, 4) at arbitrary ``times`` (m,) seconds."""
        check_is_fitted(self, "targets_")
        phones = phone_times(utterance)
        la, tb, ta = dominance_arrays(phones, self.exponent, self.theta_scale_)
        return blend(np.asarray(times, dtype=float), phones, self._targets(phones), la, tb, ta,
                     self.exponent)  # fmt: skip

    def trajectory(self, utterance: Utterance, fps: float = 25.0) -> Trajectory:
        """The trajectory at ``fps`` covering the utterance (see :class:`ArticulatoryModel`)."""
        times = frame_times(utterance.duration, fps)
        return Trajectory(times, self.values_at(utterance, times), PARAMETERS)

    def predict(self, X: Sequence[Any], fps: float = 25.0) -> list[Trajectory]:
        """Trajectories for utterances (or recordings) ``X``."""
        from synthesis.models.base import as_utterances

        return [self.trajectory(u, fps) for u in as_utterances(X)]

    def fit(self, X: Sequence[Any], y: Sequence[Trajectory] | None = None) -> CohenMassaro:
        """Least-squares targets for the phones of ``X`` (recordings, or utterances with ``y``).

        For each parameter and each θ scale, the weights W = D/ΣD are fixed, so F = W·T is
        linear in the targets: T = argmin |W T - y|² + λ|T - T_table|². The scale with the
        lowest training error is kept.
        """
        pairs = training_pairs(X, y)
        prepared = []
        symbols: dict[str, int] = {}
        for utt, measured in pairs:
            phones = phone_times(utt)
            t0 = max(float(measured.times[0]), 0.0)
            t1 = min(float(measured.times[-1]), utt.duration)
            if t1 <= t0:
                continue
            times = np.arange(t0, t1, 1.0 / self.fit_fps)
            values = measured.select(PARAMETERS).at(times)
            for s in phones.symbols:
                symbols.setdefault(s, len(symbols))
            prepared.append((phones, times, values))
        if not prepared:
            raise ValueError("fit: no recording has measured frames inside its phones")
        order = list(symbols)
        prior = np.array([table_entry(s).target for s in order])  # (K, 4)
        n_frames = sum(t.shape[0] for _, t, _ in prepared)
        lam = float(self.ridge)
        best_err = np.full(len(PARAMETERS), np.inf)
        best_t = prior.copy()
        best_scale = np.ones(len(PARAMETERS))
        for scale in self.theta_scales:
            gram, rhs, sq = self._normal_equations(prepared, symbols, float(scale))
            for p in range(len(PARAMETERS)):
                lhs = gram[p] + lam * np.eye(len(order))
                sol = np.linalg.solve(lhs, rhs[p] + lam * prior[:, p])
                sse = sol @ gram[p] @ sol - 2.0 * sol @ rhs[p] + sq[p]
                err = float(np.sqrt(max(sse, 0.0) / n_frames))
                if err < best_err[p]:
                    best_err[p], best_t[:, p], best_scale[p] = err, sol, scale
        self.targets_ = {s: best_t[k].copy() for s, k in symbols.items()}
        self.theta_scale_ = best_scale
        self.train_rmse_ = best_err
        self.n_frames_ = int(n_frames)
        return self

    def _normal_equations(
        self,
        prepared: list[tuple[PhoneTimes, NDArray[np.float64], NDArray[np.float64]]],
        symbols: dict[str, int],
        scale: float,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """AᵀA (4, K, K), Aᵀy (4, K) and yᵀy (4,), A the summed normalized dominance of each
        phone type at each frame, accumulated recording by recording (A is never stored)."""
        k = len(symbols)
        gram = np.zeros((len(PARAMETERS), k, k))
        rhs = np.zeros((len(PARAMETERS), k))
        sq = np.zeros(len(PARAMETERS))
        scales = np.full(len(PARAMETERS), scale)
        for phones, times, values in prepared:
            la, tb, ta = dominance_arrays(phones, self.exponent, scales)
            cols = np.array([symbols[s] for s in phones.symbols])
            for fs, ps, w in dominance_weights(times, phones, la, tb, ta, self.exponent):
                onehot = np.zeros((ps.stop - ps.start, k))
                onehot[np.arange(ps.stop - ps.start), cols[ps]] = 1.0
                a = np.einsum("mnp,nk->pmk", w, onehot)  # (4, m, K)
                y = values[fs]
                gram += np.einsum("pmk,pml->pkl", a, a)
                rhs += np.einsum("pmk,mp->pk", a, y)
                sq += np.sum(y * y, axis=0)
        return gram, rhs, sq
