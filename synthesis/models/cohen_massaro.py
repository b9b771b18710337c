"""The Cohen–Massaro coarticulation model (the default articulatory model).

For phone s and parameter p, the dominance at time t is

    D_sp(t) = α_sp · exp(-θ_sp · |t - c_s|^c),  θ = θ_before for t < c_s, θ_after otherwise,

with c_s the segment centre, and the trajectory is the dominance-weighted mean of targets

    F_p(t) = Σ_s D_sp(t) T_sp / Σ_s D_sp(t),

clipped to the parameter's nominal range (a target may lie beyond it: lips aim past contact in
a closure, Löfqvist & Gracco 1997; the lips themselves stop at contact). Targets, α and θ
come from :class:`synthesis.models.cm_params.CMParameters`: the hand table of
:mod:`synthesis.models.cm_table` plus fitted adjustments. Two refinements: a long pause is held
(its distance |t - c_s| is measured from the edge of its held interior, so its dominance is α
throughout that interior), and the sums run in log space over the phones near each frame
(phones more than :data:`cm_params.MAX_REACH` beyond their held interior count for nothing).

Three ready models:

- :meth:`CohenMassaro.table` (``cohen-massaro-table``): the hand table, no fitted adjustment;
- :meth:`CohenMassaro.default` (``cohen-massaro``, the product's default): the parameters
  fitted to the shared measured articulation, shipped as
  ``synthesis/data/cohen_massaro_default.json`` (its model card beside it);
- :meth:`CohenMassaro.fit`: fit them to any corpus (:mod:`synthesis.models.cm_fit`).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from synthesis.models.base import (
    PhoneTimes,
    frame_times,
    phone_times,
    split_diphthongs,
    split_training,
)
from synthesis.models.cm_fit import FitSettings, fit_parameters, held_halfwidths
from synthesis.models.cm_params import MAX_REACH, CMParameters
from synthesis.models.cm_table import EXPONENT_C
from synthesis.types import PARAMETER_RANGES, PARAMETERS, Trajectory, Utterance

_NEIGHBOURS = 8  # phones either side of a chunk always included
_LOG_CUTOFF = 30.0  # dominance below exp(-30)·α is dropped
_CHUNK = 256  # frames per block

_LOW = np.array([PARAMETER_RANGES[p][0] for p in PARAMETERS])
_HIGH = np.array([PARAMETER_RANGES[p][1] for p in PARAMETERS])


def dominance_weights(
    times: NDArray[np.float64],
    phones: PhoneTimes,
    log_alpha: NDArray[np.float64],
    theta_before: NDArray[np.float64],
    theta_after: NDArray[np.float64],
    exponent: float = EXPONENT_C,
    lead: NDArray[np.float64] | None = None,
) -> Iterator[tuple[slice, slice, NDArray[np.float64]]]:
    """Normalized dominances D/ΣD in blocks: yields (frame slice, phone slice, W (m, n, 4)).

    ``lead`` (4,) seconds: parameter p is read at t + lead[p] (its gestures run ahead of the
    phones' times); ``None`` is no lead."""
    centres, held = phones.centres, held_halfwidths(phones)
    n = len(phones)
    shift = np.zeros(log_alpha.shape[1]) if lead is None else np.asarray(lead, dtype=np.float64)
    theta_min = float(np.min(np.minimum(theta_before, theta_after)))
    reach = min(float((_LOG_CUTOFF / theta_min) ** (1.0 / exponent)), MAX_REACH)
    reach += float(held.max(initial=0.0)) + float(np.abs(shift).max(initial=0.0))
    for f0 in range(0, times.shape[0], _CHUNK):
        block = times[f0 : f0 + _CHUNK]
        lo_t, hi_t = float(block[0]), float(block[-1])
        first = int(np.searchsorted(phones.ends, lo_t, side="right"))
        last = int(np.searchsorted(phones.starts, hi_t, side="left"))
        p0 = min(max(first - _NEIGHBOURS, 0), int(np.searchsorted(centres, lo_t - reach)))
        p1 = max(min(last + _NEIGHBOURS, n), int(np.searchsorted(centres, hi_t + reach)))
        p0, p1 = max(p0, 0), min(max(p1, p0 + 1), n)
        tau = block[:, None, None] + shift[None, None, :] - centres[None, p0:p1, None]  # (m, k, 4)
        gap = np.maximum(np.abs(tau) - held[None, p0:p1, None], 0.0)
        dist = gap**exponent
        theta = np.where(tau < 0, theta_before[None, p0:p1], theta_after[None, p0:p1])
        log_d = log_alpha[None, p0:p1] - theta * dist  # (m, k, 4)
        # Out of reach counts for nothing, as in the fit; the nearest phone always counts.
        far = gap > MAX_REACH
        rows = np.arange(far.shape[0])[:, None]
        cols = np.arange(far.shape[2])[None, :]
        far[rows, np.argmin(gap, axis=1), cols] = False
        log_d[far] = -np.inf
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
    lead: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """F_p(t) at ``times`` (m,) for per-phone ``targets`` (n, 4) (parameter p read at
    t + ``lead``[p]); returns (m, 4), unclipped."""
    out = np.empty((times.shape[0], targets.shape[1]))
    for fs, ps, w in dominance_weights(
        times, phones, log_alpha, theta_before, theta_after, exponent, lead
    ):
        out[fs] = np.einsum("mkp,kp->mp", w, targets[ps])
    return out


class CohenMassaro(BaseEstimator):
    """Cohen–Massaro coarticulation (sklearn-style estimator).

    Parameters: ``exponent`` c; the objective's weights and prior widths of
    :class:`synthesis.models.cm_fit.FitSettings` (``fit_fps``, ``effective_rate``,
    ``frame_sigma``, ``token_weight``, ``target_prior``, ``key_prior``, ``alpha_prior``,
    ``theta_prior``).

    Learned: ``params_`` (:class:`CMParameters`), ``train_rmse_`` (4,), ``token_r_`` (4,),
    ``n_frames_``, ``n_tokens_``, ``classes_`` and ``keys_`` (what the data reached).
    """

    params_: CMParameters  # learned (annotated only: an unfitted model has none)

    def __init__(
        self,
        exponent: float = EXPONENT_C,
        fit_fps: float = 50.0,
        effective_rate: float = 10.0,
        frame_sigma: float = 0.1,
        token_weight: float = 1.0,
        target_prior: float = 0.2,
        key_prior: float = 0.1,
        alpha_prior: float = 0.3,
        theta_prior: float = 0.5,
        speaker_prior: float = 1.0,
        speaker_timing_prior: float = 3.0,
        lead_prior: float = 0.02,
    ) -> None:
        self.exponent = exponent
        self.fit_fps = fit_fps
        self.effective_rate = effective_rate
        self.frame_sigma = frame_sigma
        self.token_weight = token_weight
        self.target_prior = target_prior
        self.key_prior = key_prior
        self.alpha_prior = alpha_prior
        self.theta_prior = theta_prior
        self.speaker_prior = speaker_prior
        self.speaker_timing_prior = speaker_timing_prior
        self.lead_prior = lead_prior

    @classmethod
    def from_parameters(cls, params: CMParameters, **info: Any) -> CohenMassaro:
        """A ready model with the given parameters (``info`` sets learned attributes)."""
        model = cls(exponent=params.exponent)
        model.params_ = params
        model.train_rmse_ = np.asarray(info.get("train_rmse", [np.nan] * 4), dtype=float)
        model.token_r_ = np.asarray(info.get("token_r", [np.nan] * 4), dtype=float)
        model.n_frames_ = int(info.get("n_frames", 0))
        model.n_tokens_ = int(info.get("n_tokens", 0))
        model.classes_ = tuple(info.get("classes", ()))
        model.keys_ = tuple(info.get("keys", ()))
        return model

    @classmethod
    def table(cls) -> CohenMassaro:
        """The hand table (``cohen-massaro-table``): targets and dominances as reasoned."""
        return cls.from_parameters(CMParameters.table())

    @classmethod
    def default(cls) -> CohenMassaro:
        """The shipped default (``cohen-massaro``): fitted to the shared measured data."""
        from synthesis.models.files import default_model

        return default_model()

    def settings(self) -> FitSettings:
        """The fit settings these hyperparameters give."""
        return FitSettings(
            fit_fps=self.fit_fps,
            effective_rate=self.effective_rate,
            frame_sigma=self.frame_sigma,
            token_weight=self.token_weight,
            target_prior=self.target_prior,
            key_prior=self.key_prior,
            alpha_prior=self.alpha_prior,
            theta_prior=self.theta_prior,
            speaker_prior=self.speaker_prior,
            speaker_timing_prior=self.speaker_timing_prior,
            lead_prior=self.lead_prior,
        )

    def values_at(self, utterance: Utterance, times: NDArray[np.float64]) -> NDArray[np.float64]:
        """Parameter values (m, 4) at arbitrary ``times`` (m,) seconds."""
        check_is_fitted(self, "params_")
        phones = split_diphthongs(phone_times(utterance))
        params = self._params()
        targets, la, tb, ta = params.arrays(phones.symbols)
        raw = blend(
            np.asarray(times, dtype=float),
            phones,
            targets,
            la,
            tb,
            ta,
            params.exponent,
            np.asarray(params.lead),
        )
        return np.clip(raw, _LOW, _HIGH)

    def _params(self) -> CMParameters:
        """The learned parameters, with the exponent c this model has now."""
        params = self.params_
        if float(self.exponent) != params.exponent:
            params = replace(params, exponent=float(self.exponent))
            self.params_ = params
        return params

    def targets(self, utterance: Utterance) -> NDArray[np.float64]:
        """The target of every phone of ``utterance``, (n, 4) (before coarticulation)."""
        check_is_fitted(self, "params_")
        return self._params().arrays(phone_times(utterance).symbols)[0]

    def trajectory(self, utterance: Utterance, fps: float = 25.0) -> Trajectory:
        """The trajectory at ``fps`` covering the utterance (see :class:`ArticulatoryModel`)."""
        times = frame_times(utterance.duration, fps)
        return Trajectory(times, self.values_at(utterance, times), PARAMETERS)

    def predict(self, X: Sequence[Any], fps: float = 25.0) -> list[Trajectory]:
        """Trajectories for utterances (or recordings) ``X``."""
        from synthesis.models.base import as_utterances

        return [self.trajectory(u, fps) for u in as_utterances(X)]

    def fit(self, X: Sequence[Any], y: Sequence[Trajectory] | None = None) -> CohenMassaro:
        """Fit targets, dominance and rates (:mod:`synthesis.models.cm_fit`) to ``X``.

        ``X`` holds corpus recordings and vowel-midpoint token sets (or utterances, with the
        measured trajectories in ``y``).
        """
        series, token_sets = split_training(X, y)
        result = fit_parameters(series, token_sets, self.settings(), float(self.exponent))
        self.params_ = result.params
        self.train_rmse_ = result.train_rmse
        self.token_r_ = result.token_r
        self.n_frames_ = result.n_frames
        self.n_tokens_ = result.n_tokens
        self.classes_ = result.classes
        self.keys_ = result.keys
        return self
