"""Fitting Cohen–Massaro to measured articulation: penalized nonlinear least squares.

What is fitted, per parameter p independently (the model's parameters never couple two of the
four articulatory parameters), as adjustments of the hand table (:mod:`cm_params`):

- a target shift per table class and per target key (a Czech phone, or an English phone with
  no Czech counterpart; :mod:`synthesis.inventory.czech_map`);
- a log-dominance shift ε per class (α = α_table · e^ε);
- log-rate shifts per class, before and after the centre, and one global pair (θ before and
  θ after: how fast dominance decays in anticipation and in carry-over).

The objective, all terms squared and summed:

- **frames** of the trajectory recordings, sampled at ``fit_fps``:
  ``(F(t) - y(t)) / frame_sigma``, each weighted ``effective_rate / fit_fps`` so that one second
  of speech counts as ``effective_rate`` independent observations however densely it is
  sampled (neighbouring frames of a 100 Hz recording are not independent). F is clipped to
  the nominal range as the model's output is.
- **vowel midpoints** (token sets, raw mm, one speaker each): for token k of a speaker,
  ``(y_k - a - b·F_k) / sd(y)``, weighted ``token_weight``. F_k is the model at the vowel's
  centre in a three-phone utterance (previous, vowel, next; the vowel's measured duration,
  ``context_duration`` for a consonant neighbour, ``pause_duration`` for a pause); a and b > 0
  are fitted per speaker and parameter. At the best a, b this term is n·(1 - r²): the tokens
  constrain the *pattern* of vowel targets and their context effects, never the units, which a
  speaker with only vowel midpoints cannot give.
- **unanchored frames** (a parameter a recording marks ``unanchored``, such as lip opening of a
  speaker with no bilabial closure in the data): as frames, but ``y - a - b·F`` with a, b per
  speaker, in units of the speaker's own spread rescaled to that of the anchored frames.
- **what does not transfer** (:data:`synthesis.inventory.czech_map.NOT_TRANSFERRED`): the
  adjustments of a class or key all of whose phones are Czech phones that English data may not
  move for that parameter (the protrusion of Czech vowels) are held at 0, and so is that
  parameter's global rate shift, which would move them too.
- **priors**: every adjustment divided by its prior width (``target_prior`` for class targets,
  ``key_prior`` for key targets, ``alpha_prior``, ``theta_prior``): a ridge towards the table.

The minimizer (:func:`levenberg_marquardt`) is Levenberg–Marquardt on the normal equations
with the exact Jacobian (derived below) and the bounds held by projection, started from the
table; it has no random element, so a fit is deterministic. The unknowns are few (a hundred
or so per parameter) and the rows many, so each step solves a small dense system.

For the Jacobian, with w_ij = D_ij / Σ_j D_ij the normalized dominance of occurrence j at row
i and L_ij = log α_j - θ_ij·d_ij its log dominance (d_ij the distance to the centre, to the
power c): ∂F_i/∂T_j = w_ij, ∂F_i/∂L_ij = w_ij (T_j - F_i), ∂L_ij/∂ε = 1 and ∂L_ij/∂log θ =
-θ_ij d_ij (zero where the floor holds θ).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from synthesis.corpora.midpoints import TokenSet
from synthesis.inventory.czech_map import NOT_TRANSFERRED, transfers
from synthesis.models.base import Series
from synthesis.models.cm_design import (
    LOG_BOUND,
    TARGET_BOUND,
    FitSettings,
    _Design,
    held_halfwidths,
    token_utterance,
)
from synthesis.models.cm_lm import levenberg_marquardt
from synthesis.models.cm_params import MAX_LEAD, THETA_FLOOR, CMParameters, fit_class
from synthesis.types import PARAMETER_RANGES, PARAMETERS, PAUSE

__all__ = [
    "FitResult",
    "FitSettings",
    "fit_parameters",
    "held_halfwidths",
    "levenberg_marquardt",
    "token_utterance",
]


class _Layout:
    """Where each group of unknowns sits in the vector x of one parameter's problem.

    x holds ``n_blocks`` blocks of adjustments, each laid out as the slices below say (block
    0 the model's own, shared by every speaker; block 1 + s speaker s's deviation from it,
    where several speakers are fitted), then the affine maps (a, b) of each group."""

    def __init__(self, n_classes: int, n_keys: int, n_groups: int, n_blocks: int = 1) -> None:
        c, k = n_classes, n_keys
        self.class_target = slice(0, c)
        self.key_target = slice(c, c + k)
        self.log_alpha = slice(c + k, 2 * c + k)
        self.theta_b = slice(2 * c + k, 3 * c + k)
        self.theta_a = slice(3 * c + k, 4 * c + k)
        self.global_b = 4 * c + k
        self.global_a = 4 * c + k + 1
        self.lead = 4 * c + k + 2
        self.block = 4 * c + k + 3
        self.n_blocks = n_blocks
        self.n_priors = self.block * n_blocks
        self.affine = slice(self.n_priors, self.n_priors + 2 * n_groups)  # (a, b) per group
        self.size = self.n_priors + 2 * n_groups


def _segment_max(values: NDArray[np.float64], starts: NDArray[np.int64]) -> NDArray[np.float64]:
    return np.maximum.reduceat(values, starts)


class _Problem:
    """One parameter's least-squares problem: residuals and their Jacobian."""

    def __init__(self, design: _Design, p: int, settings: FitSettings) -> None:
        self.d, self.p, self.s = design, p, settings
        pr = design.pairs
        # Rows known only up to an affine map, one (a, b) each: (rows, y, residual scale).
        self.groups: list[tuple[NDArray[np.int64], NDArray[np.float64], float]] = []
        frame_scale = np.sqrt(design.frame_weight) / settings.frame_sigma
        relative = np.zeros(design.n_frames, dtype=bool)
        blocks_p = [np.concatenate(b) for (_s, q), b in sorted(design.unanchored.items()) if q == p]
        for rows in blocks_p:
            relative[rows] = True
        absolute_y = design.y[~relative, p]
        for rows in blocks_p:
            # In units of the group's own spread, rescaled to that of the anchored frames:
            # an unanchored recording weighs as an anchored one that correlates as well.
            sd = max(float(np.std(design.y[rows, p])), 1e-9)
            ref = float(np.std(absolute_y)) if absolute_y.size >= 10 else sd
            self.groups.append((rows, design.y[rows, p], float(frame_scale * ref / sd)))
        for rows, y in zip(design.token_group, design.token_y, strict=True):
            sd = max(float(np.std(y[:, p])), 1e-9)
            self.groups.append((rows, y[:, p], float(np.sqrt(settings.token_weight) / sd)))
        self.absolute = np.flatnonzero(~relative)
        self.frame_scale = float(frame_scale)
        # Several speakers: each gets a deviation of their own from the model's adjustments
        # (a random effect), so the model keeps what the speakers share.
        n_speakers = len(design.speakers) if len(design.speakers) > 1 else 0
        self.layout = _Layout(
            len(design.classes), len(design.keys), len(self.groups), 1 + n_speakers
        )
        self.lo, self.hi = PARAMETER_RANGES[PARAMETERS[p]]
        self.base_t = pr.occ_target[pr.occ, p]
        self.base_la = pr.occ_log_alpha[pr.occ, p]
        self._theta_b = pr.occ_theta_b[pr.occ, p]
        self._theta_a = pr.occ_theta_a[pr.occ, p]
        self.exponent = design.exponent
        lay = self.layout
        shared = np.empty(lay.block)
        shared[lay.class_target] = settings.target_prior
        shared[lay.key_target] = settings.key_prior
        shared[lay.log_alpha] = settings.alpha_prior
        shared[lay.theta_b] = settings.theta_prior
        shared[lay.theta_a] = settings.theta_prior
        shared[[lay.global_b, lay.global_a]] = settings.theta_prior
        shared[lay.lead] = settings.lead_prior
        # A speaker's own deviation: as wide as the shared shift for targets and dominance,
        # wider for timing (rates and lead), which speaking rate and style set.
        own = shared * settings.speaker_prior
        timing = [*range(lay.theta_b.start, lay.theta_a.stop), lay.global_b, lay.global_a, lay.lead]
        own[timing] = shared[timing] * settings.speaker_timing_prior
        self.widths = np.concatenate([shared, *[own] * n_speakers])
        # Per pair, the column of each adjustment in block 0 (those of θ depend on the side of
        # the centre, which the lead may change: see _columns), and the offset of its
        # speaker's block (None: no speaker blocks).
        self._cols = {
            "target_class": lay.class_target.start + pr.cls.astype(np.int64),
            "target_key": lay.key_target.start + pr.key.astype(np.int64),
            "alpha": lay.log_alpha.start + pr.cls.astype(np.int64),
            "lead": np.full(pr.cls.shape[0], lay.lead, dtype=np.int64),
        }
        self._offset = (1 + pr.spk.astype(np.int64)) * lay.block if n_speakers else None

    def _value(self, x: NDArray[np.float64], col: NDArray[np.int64]) -> NDArray[np.float64]:
        """The adjustment in column ``col`` (per pair) of block 0, plus the pair's speaker's."""
        return x[col] if self._offset is None else x[col] + x[col + self._offset]

    def _columns(self, before: NDArray[np.bool_]) -> dict[str, NDArray[np.int64]]:
        """Every adjustment's column per pair, given which side of its centre each pair is."""
        lay, cls = self.layout, self.d.pairs.cls
        return {
            **self._cols,
            "theta_class": (np.where(before, lay.theta_b.start, lay.theta_a.start) + cls).astype(
                np.int64
            ),
            "theta_global": np.where(before, lay.global_b, lay.global_a).astype(np.int64),
        }

    def forward(
        self, x: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """F per row, and per pair: w, T, and whether θ is above its floor."""
        pr = self.d.pairs
        tau = pr.tau + self._value(x, self._cols["lead"])  # read at t + lead
        gap = np.maximum(np.abs(tau) - pr.held, 0.0)
        before = tau < 0
        cols = self._columns(before)
        target = self.base_t + self._value(x, cols["target_class"])
        target += self._value(x, cols["target_key"])
        log_alpha = self.base_la + self._value(x, cols["alpha"])
        shift = self._value(x, cols["theta_global"]) + self._value(x, cols["theta_class"])
        theta_raw = np.where(before, self._theta_b, self._theta_a) * np.exp(shift)
        free = theta_raw > THETA_FLOOR
        theta = np.where(free, theta_raw, THETA_FLOOR)
        c = self.exponent
        dist = gap**c
        log_d = log_alpha - theta * dist
        log_d -= _segment_max(log_d, pr.starts)[pr.row]
        e = np.exp(log_d)
        w = e / np.add.reduceat(e, pr.starts)[pr.row]
        f = np.add.reduceat(w * target, pr.starts)
        self._theta_d = theta * dist
        # ∂log D/∂lead = -θ · c·gap^(c-1) · sign(τ) outside the held interior
        slope = np.where(gap > 0, c * np.maximum(gap, 1e-12) ** (c - 1.0), 0.0) * np.sign(tau)
        self._dlead = -theta * slope
        self._cols_now = cols
        return f, w, target, free

    def dF(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """F (R,) and ∂F/∂x (R, n_priors) (the affine unknowns do not enter F)."""
        pr, lay = self.d.pairs, self.layout
        f, w, target, free = self.forward(x)
        g = w * (target - f[pr.row])
        h = -g * self._theta_d * free
        n = lay.n_priors
        order = ("target_class", "target_key", "alpha", "theta_class", "theta_global", "lead")
        base = pr.row.astype(np.int64) * n
        cols = [self._cols_now[k] for k in order]
        if self._offset is not None:  # the speaker's copy of each column, same derivative
            cols += [c + self._offset for c in cols]
        index = np.concatenate([base + c for c in cols])
        values = np.concatenate([w, w, g, h, h, g * self._dlead] * (len(cols) // len(order)))
        flat = np.bincount(index, weights=values, minlength=self.d.n_rows * n)
        return f, np.asarray(flat, dtype=np.float64).reshape(self.d.n_rows, n)

    def residuals(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Frames, tokens, priors (see the module docstring)."""
        return np.concatenate([r for r, _ in self._blocks(x, jacobian=False)])

    def jacobian(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """∂residuals/∂x, dense (rows in the order of :meth:`residuals`)."""
        return np.vstack([j for _, j in self._blocks(x, jacobian=True) if j is not None])

    def normal_equations(
        self, x: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """JᵀJ and Jᵀr, summed block by block (the full J is never stacked)."""
        n = self.layout.size
        jtj, grad = np.zeros((n, n)), np.zeros(n)
        for r, j in self._blocks(x, jacobian=True):
            assert j is not None
            jtj += j.T @ j
            grad += j.T @ r
        return jtj, grad

    def _blocks(
        self, x: NDArray[np.float64], jacobian: bool
    ) -> Iterator[tuple[NDArray[np.float64], NDArray[np.float64] | None]]:
        """(residuals, their Jacobian or None) for the anchored frames, each affine group and
        the priors, in that order."""
        lay, d = self.layout, self.d
        if jacobian:
            f, df = self.dF(x)
        else:
            f, df = self.forward(x)[0], None
        rows, scale = self.absolute, self.frame_scale
        residual = scale * (np.clip(f[rows], self.lo, self.hi) - d.y[rows, self.p])
        block = None
        if df is not None:
            inside = (f[rows] > self.lo) & (f[rows] < self.hi)
            block = np.zeros((rows.shape[0], lay.size))
            block[:, : lay.n_priors] = df[rows]
            block *= (scale * inside)[:, None]
        yield residual, block
        for g, (rows, y, k) in enumerate(self.groups):
            a, b = x[lay.affine][2 * g], x[lay.affine][2 * g + 1]
            block = None
            if df is not None:
                block = np.zeros((rows.shape[0], lay.size))
                block[:, : lay.n_priors] = -k * b * df[rows]
                block[:, lay.affine.start + 2 * g] = -k
                block[:, lay.affine.start + 2 * g + 1] = -k * f[rows]
            yield k * (y - a - b * f[rows]), block
        block = None
        if df is not None:
            block = np.zeros((lay.n_priors, lay.size))
            block[:, : lay.n_priors] = np.diag(1.0 / self.widths)
        yield x[: lay.n_priors] / self.widths, block

    def start(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """x0 (the table, with each speaker's affine map fitted to it) and the bounds."""
        lay = self.layout
        x0 = np.zeros(lay.size)
        f = self.forward(x0)[0]
        for g, (rows, y, _k) in enumerate(self.groups):
            fr = f[rows]
            var = float(np.var(fr))
            b = max(float(np.cov(fr, y, bias=True)[0, 1]) / var, 1e-3) if var > 1e-12 else 1e-3
            x0[lay.affine][2 * g : 2 * g + 2] = (float(np.mean(y)) - b * float(np.mean(fr)), b)
        lo = np.full(lay.size, -LOG_BOUND)
        hi = np.full(lay.size, LOG_BOUND)
        for at in range(0, lay.n_priors, lay.block):
            for sl in (lay.class_target, lay.key_target):
                lo[at + sl.start : at + sl.stop] = -TARGET_BOUND
                hi[at + sl.start : at + sl.stop] = TARGET_BOUND
            lo[at + lay.lead], hi[at + lay.lead] = -MAX_LEAD, MAX_LEAD
        lo[lay.affine], hi[lay.affine] = -np.inf, np.inf
        lo[lay.affine.start + 1 :: 2] = 1e-6  # b > 0: more of the parameter is more of it
        for at in range(0, lay.n_priors, lay.block):
            self._freeze(lo[at : at + lay.block], hi[at : at + lay.block])
        if lay.n_blocks > 1:
            # Each speaker's rest posture is their own (F01 waits with the jaw half open, JW11
            # with it closed): the model's pause target stays the table's rest.
            pause = self.d.classes.get(fit_class(PAUSE))
            if pause is not None:
                lo[lay.class_target.start + pause] = hi[lay.class_target.start + pause] = 0.0
            key = self.d.keys.get(PAUSE)
            if key is not None:
                lo[lay.key_target.start + key] = hi[lay.key_target.start + key] = 0.0
        x0 = np.clip(x0, lo, hi)
        x0[lay.affine.start + 1 :: 2] = np.maximum(x0[lay.affine.start + 1 :: 2], 1e-3)
        return x0, lo, hi

    def _freeze(self, lo: NDArray[np.float64], hi: NDArray[np.float64]) -> None:
        """Hold at 0 what English data may not move for Czech phones (czech_map), in one
        block of adjustments (``lo``, ``hi``: views of that block's bounds)."""
        name = PARAMETERS[self.p]
        if name not in NOT_TRANSFERRED:
            return
        lay = self.layout
        frozen = [lay.global_b, lay.global_a, lay.lead]  # they would move every phone
        lo[frozen] = hi[frozen] = 0.0
        for klass, c in self.d.classes.items():
            members = self.d.class_keys.get(klass, ())
            if members and not any(transfers(name, k) for k in members):
                for sl in (lay.class_target, lay.log_alpha, lay.theta_b, lay.theta_a):
                    lo[sl.start + c] = hi[sl.start + c] = 0.0
        for key, k in self.d.keys.items():
            if not transfers(name, key):
                lo[lay.key_target.start + k] = hi[lay.key_target.start + k] = 0.0


@dataclass(frozen=True)
class FitResult:
    """The fitted parameters and what the fit saw."""

    params: CMParameters
    train_rmse: NDArray[np.float64]  # (4,) on the frames
    n_frames: int
    n_tokens: int
    token_r: NDArray[np.float64]  # (4,) Pearson r of F against the tokens (NaN: none)
    classes: tuple[str, ...]
    keys: tuple[str, ...]


def fit_parameters(
    series: Sequence[Series],
    token_sets: Sequence[TokenSet] = (),
    settings: FitSettings | None = None,
    exponent: float = 1.0,
) -> FitResult:
    """Fit the adjustments of :class:`CMParameters` (mapped) to measured frames and tokens."""
    settings = settings or FitSettings()
    start = CMParameters(mapped=True, exponent=exponent)
    design = _Design(series, token_sets, start, settings)
    classes, keys = list(design.classes), list(design.keys)
    fitted: dict[str, dict[str, list[float]]] = {
        name: {}
        for name in (
            "class_target",
            "key_target",
            "class_log_alpha",
            "class_log_theta_before",
            "class_log_theta_after",
        )
    }
    glob_b, glob_a = np.zeros(len(PARAMETERS)), np.zeros(len(PARAMETERS))
    lead = np.zeros(len(PARAMETERS))
    rmse = np.full(len(PARAMETERS), np.nan)
    token_r = np.full(len(PARAMETERS), np.nan)
    for p in range(len(PARAMETERS)):
        prob = _Problem(design, p, settings)
        x0, lo, hi = prob.start()
        # The systems are small: one BLAS thread is faster (no contention) and reproducible.
        with threadpool_limits(limits=1):
            x = levenberg_marquardt(
                prob.residuals, prob.normal_equations, x0, lo, hi, settings.max_nfev
            )
        f = prob.forward(x)[0]
        if prob.absolute.size:
            rows = prob.absolute
            err = np.clip(f[rows], prob.lo, prob.hi) - design.y[rows, p]
            rmse[p] = float(np.sqrt(np.mean(err * err)))
        if design.token_group:
            rows = np.concatenate(design.token_group)
            y = np.concatenate([t[:, p] for t in design.token_y])
            token_r[p] = float(np.corrcoef(f[rows], y)[0, 1]) if np.std(f[rows]) > 0 else np.nan
        lay = prob.layout
        glob_b[p], glob_a[p], lead[p] = x[lay.global_b], x[lay.global_a], x[lay.lead]
        for name, sl, names in (
            ("class_target", lay.class_target, classes),
            ("key_target", lay.key_target, keys),
            ("class_log_alpha", lay.log_alpha, classes),
            ("class_log_theta_before", lay.theta_b, classes),
            ("class_log_theta_after", lay.theta_a, classes),
        ):
            for idx, label in enumerate(names):
                fitted[name].setdefault(label, [0.0] * len(PARAMETERS))[p] = float(x[sl][idx])
    params = CMParameters(
        mapped=True,
        exponent=exponent,
        log_theta_before=tuple(float(v) for v in glob_b),  # type: ignore[arg-type]
        log_theta_after=tuple(float(v) for v in glob_a),  # type: ignore[arg-type]
        lead=tuple(float(v) for v in lead),  # type: ignore[arg-type]
        **{k: {n: tuple(v) for n, v in d.items()} for k, d in fitted.items()},  # type: ignore[arg-type]
    )
    return FitResult(
        params,
        rmse,
        design.n_frames,
        sum(len(t) for t in token_sets),
        token_r,
        tuple(classes),
        tuple(keys),
    )
