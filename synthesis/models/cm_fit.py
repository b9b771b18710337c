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

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from synthesis.corpora.midpoints import TokenSet
from synthesis.inventory.czech_map import NOT_TRANSFERRED, transfers
from synthesis.models.base import PAUSE_HOLD, PhoneTimes, Series, phone_times
from synthesis.models.cm_params import MAX_REACH, THETA_FLOOR, CMParameters, fit_class
from synthesis.types import PARAMETER_RANGES, PARAMETERS, PAUSE, Phone, Utterance

TARGET_BOUND = 0.5
"""A fitted class or key target shift stays within ±this (normalized units)."""

LOG_BOUND = 2.0
"""Fitted log shifts of α and θ stay within ±this (a factor of e² ≈ 7.4)."""


@dataclass(frozen=True)
class FitSettings:
    """Weights and prior widths of the objective (see the module docstring)."""

    fit_fps: float = 50.0
    effective_rate: float = 10.0
    frame_sigma: float = 0.1
    token_weight: float = 1.0
    target_prior: float = 0.2
    key_prior: float = 0.1
    alpha_prior: float = 0.3
    theta_prior: float = 0.5
    context_duration: float = 0.08
    pause_duration: float = 0.2
    max_nfev: int = 200

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                raise ValueError(f"fit setting {name} must be a positive number, got {value!r}")


@dataclass
class _Pairs:
    """Every (row, phone occurrence) pair within reach, sorted by row (P pairs, R rows, O
    occurrences); the table's values are stored per occurrence, (O, 4) each."""

    row: NDArray[np.int32]
    occ: NDArray[np.int32]
    cls: NDArray[np.int32]
    key: NDArray[np.int32]
    dist: NDArray[np.float64]
    before: NDArray[np.bool_]
    occ_target: NDArray[np.float64]
    occ_log_alpha: NDArray[np.float64]
    occ_theta_b: NDArray[np.float64]
    occ_theta_a: NDArray[np.float64]
    starts: NDArray[np.int64]  # (R,) first pair of each row
    n_rows: int


def held_halfwidths(phones: PhoneTimes) -> NDArray[np.float64]:
    """Half-width (n,) of each phone's held interior: nonzero only for long pauses."""
    pause = np.array([i.is_pause for i in phones.infos])
    return np.where(pause, np.maximum(0.5 * phones.durations - PAUSE_HOLD, 0.0), 0.0)


def token_utterance(
    previous: str, vowel: str, following: str, duration: float, settings: FitSettings
) -> Utterance:
    """The three-phone utterance a vowel token stands for (its centre is the vowel's)."""

    def length(symbol: str) -> float:
        return settings.pause_duration if symbol == PAUSE else settings.context_duration

    t0 = length(previous)
    t1 = t0 + duration
    phones = (
        Phone(previous, 0.0, t0),
        Phone(vowel, t0, t1),
        Phone(following, t1, t1 + length(following)),
    )
    return Utterance(f"{previous} {vowel} {following}", "en", phones)


class _Design:
    """The rows (frames and tokens) of one fit, with their phone occurrences."""

    def __init__(
        self,
        series: Sequence[Series],
        token_sets: Sequence[TokenSet],
        params: CMParameters,
        settings: FitSettings,
    ) -> None:
        self.settings = settings
        self.classes: dict[str, int] = {}
        self.keys: dict[str, int] = {}
        self.class_keys: dict[str, set[str]] = {}  # the keys seen in each class
        self._n_occ = 0
        chunks: list[dict[str, NDArray]] = []
        rows = 0
        frames_y = []
        # (speaker, parameter) -> frame rows whose parameter is right up to an affine map
        self.unanchored: dict[tuple[str, int], list[NDArray[np.int64]]] = {}
        for item in series:
            utt, measured = item.utterance, item.measured
            t0 = max(float(measured.times[0]), 0.0)
            t1 = min(float(measured.times[-1]), utt.duration)
            if t1 <= t0:
                continue
            times = np.arange(t0, t1, 1.0 / settings.fit_fps)
            chunks.append(self._pairs(phone_times(utt), times, rows, params))
            frames_y.append(measured.select(PARAMETERS).at(times))
            block = np.arange(rows, rows + times.shape[0])
            for name in item.unanchored:
                key = (item.speaker, PARAMETERS.index(name))
                self.unanchored.setdefault(key, []).append(block)
            rows += times.shape[0]
        self.n_frames = rows
        self.y = np.concatenate(frames_y) if frames_y else np.zeros((0, len(PARAMETERS)))
        self.frame_weight = settings.effective_rate / settings.fit_fps
        self.token_group: list[NDArray[np.int64]] = []
        self.token_y: list[NDArray[np.float64]] = []
        for ts in token_sets:
            first = rows
            for tok in ts.tokens:
                utt = token_utterance(
                    tok.previous, tok.vowel, tok.following, tok.duration, settings
                )
                pt = phone_times(utt)
                chunks.append(self._pairs(pt, pt.centres[1:2], rows, params))
                rows += 1
            self.token_group.append(np.arange(first, rows))
            self.token_y.append(ts.raw)
        if not chunks:
            raise ValueError("fit: no recording has measured frames inside its phones")
        pair_keys = ("row", "occ", "cls", "key", "dist", "before")
        cat = {k: np.concatenate([c[k] for c in chunks]) for k in pair_keys}
        occ = {
            k: np.concatenate([c[k] for c in chunks])
            for k in ("target", "log_alpha", "theta_b", "theta_a")
        }
        chunks.clear()
        # Rows grow chunk by chunk and np.nonzero lists each chunk's pairs row by row.
        assert np.all(np.diff(cat["row"]) >= 0)
        starts = np.searchsorted(cat["row"], np.arange(rows))
        self.pairs = _Pairs(
            cat["row"],
            cat["occ"],
            cat["cls"],
            cat["key"],
            cat["dist"],
            cat["before"].astype(bool),
            occ["target"],
            occ["log_alpha"],
            occ["theta_b"],
            occ["theta_a"],
            starts,
            rows,
        )
        self.n_rows = rows

    def _pairs(
        self, phones: PhoneTimes, times: NDArray[np.float64], row0: int, params: CMParameters
    ) -> dict[str, NDArray]:
        centres, held = phones.centres, held_halfwidths(phones)
        tau = times[:, None] - centres[None, :]
        gap = np.maximum(np.abs(tau) - held[None, :], 0.0)
        near = gap <= MAX_REACH
        near[np.arange(near.shape[0]), np.argmin(gap, axis=1)] = True  # as the model does
        i, j = np.nonzero(near)
        keys = [params.key(s) for s in phones.symbols]
        cls = np.array([self.classes.setdefault(fit_class(k), len(self.classes)) for k in keys])
        for k in keys:
            self.class_keys.setdefault(fit_class(k), set()).add(k)
        key = np.array([self.keys.setdefault(k, len(self.keys)) for k in keys])
        target, log_alpha, theta_b, theta_a = CMParameters.table().arrays(keys)
        occ0 = self._n_occ
        self._n_occ += len(keys)
        return {
            "row": (row0 + i).astype(np.int32),
            "occ": (occ0 + j).astype(np.int32),
            "cls": cls[j].astype(np.int32),
            "key": key[j].astype(np.int32),
            "dist": gap[i, j] ** params.exponent,
            "before": tau[i, j] < 0,
            "target": target,
            "log_alpha": log_alpha,
            "theta_b": theta_b,
            "theta_a": theta_a,
        }


class _Layout:
    """Where each group of unknowns sits in the vector x of one parameter's problem."""

    def __init__(self, n_classes: int, n_keys: int, n_groups: int) -> None:
        c, k = n_classes, n_keys
        self.class_target = slice(0, c)
        self.key_target = slice(c, c + k)
        self.log_alpha = slice(c + k, 2 * c + k)
        self.theta_b = slice(2 * c + k, 3 * c + k)
        self.theta_a = slice(3 * c + k, 4 * c + k)
        self.global_b = 4 * c + k
        self.global_a = 4 * c + k + 1
        self.n_priors = 4 * c + k + 2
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
        self._index: NDArray[np.int64] | None = None  # Jacobian scatter positions, built once
        self.frame_scale = float(frame_scale)
        self.layout = _Layout(len(design.classes), len(design.keys), len(self.groups))
        self.lo, self.hi = PARAMETER_RANGES[PARAMETERS[p]]
        self.base_t = pr.occ_target[pr.occ, p]
        self.base_la = pr.occ_log_alpha[pr.occ, p]
        self.base_th = np.where(pr.before, pr.occ_theta_b[pr.occ, p], pr.occ_theta_a[pr.occ, p])
        lay = self.layout
        self.widths = np.empty(lay.n_priors)
        self.widths[lay.class_target] = settings.target_prior
        self.widths[lay.key_target] = settings.key_prior
        self.widths[lay.log_alpha] = settings.alpha_prior
        self.widths[lay.theta_b] = settings.theta_prior
        self.widths[lay.theta_a] = settings.theta_prior
        self.widths[[lay.global_b, lay.global_a]] = settings.theta_prior

    def forward(
        self, x: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """F per row, and per pair: w, T, and whether θ is above its floor."""
        pr, lay = self.d.pairs, self.layout
        target = self.base_t + x[lay.class_target][pr.cls] + x[lay.key_target][pr.key]
        log_alpha = self.base_la + x[lay.log_alpha][pr.cls]
        shift = np.where(
            pr.before,
            x[lay.global_b] + x[lay.theta_b][pr.cls],
            x[lay.global_a] + x[lay.theta_a][pr.cls],
        )
        theta_raw = self.base_th * np.exp(shift)
        free = theta_raw > THETA_FLOOR
        theta = np.where(free, theta_raw, THETA_FLOOR)
        log_d = log_alpha - theta * pr.dist
        log_d -= _segment_max(log_d, pr.starts)[pr.row]
        e = np.exp(log_d)
        w = e / np.add.reduceat(e, pr.starts)[pr.row]
        f = np.add.reduceat(w * target, pr.starts)
        self._theta_d = theta * pr.dist
        return f, w, target, free

    def dF(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """F (R,) and ∂F/∂x (R, n_priors) (the affine unknowns do not enter F)."""
        pr, lay = self.d.pairs, self.layout
        f, w, target, free = self.forward(x)
        g = w * (target - f[pr.row])
        h = -g * self._theta_d * free
        n = lay.n_priors
        if self._index is None:
            base = pr.row.astype(np.int64) * n
            b, a = pr.before, ~pr.before
            self._index = np.concatenate(
                [
                    base + lay.class_target.start + pr.cls,
                    base + lay.key_target.start + pr.key,
                    base + lay.log_alpha.start + pr.cls,
                    base[b] + lay.theta_b.start + pr.cls[b],
                    base[b] + lay.global_b,
                    base[a] + lay.theta_a.start + pr.cls[a],
                    base[a] + lay.global_a,
                ]
            )
        hb, ha = h[pr.before], h[~pr.before]
        index = self._index
        values = np.concatenate([w, w, g, hb, hb, ha, ha])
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
        for sl in (lay.class_target, lay.key_target):
            lo[sl], hi[sl] = -TARGET_BOUND, TARGET_BOUND
        lo[lay.affine], hi[lay.affine] = -np.inf, np.inf
        lo[lay.affine.start + 1 :: 2] = 1e-6  # b > 0: more of the parameter is more of it
        self._freeze(lo, hi)
        x0 = np.clip(x0, lo, hi)
        x0[lay.affine.start + 1 :: 2] = np.maximum(x0[lay.affine.start + 1 :: 2], 1e-3)
        return x0, lo, hi

    def _freeze(self, lo: NDArray[np.float64], hi: NDArray[np.float64]) -> None:
        """Hold at 0 what English data may not move for Czech phones (czech_map)."""
        name = PARAMETERS[self.p]
        if name not in NOT_TRANSFERRED:
            return
        lay = self.layout
        lo[[lay.global_b, lay.global_a]] = hi[[lay.global_b, lay.global_a]] = 0.0
        for klass, c in self.d.classes.items():
            members = self.d.class_keys.get(klass, ())
            if members and not any(transfers(name, k) for k in members):
                for sl in (lay.class_target, lay.log_alpha, lay.theta_b, lay.theta_a):
                    lo[sl.start + c] = hi[sl.start + c] = 0.0
        for key, k in self.d.keys.items():
            if not transfers(name, key):
                lo[lay.key_target.start + k] = hi[lay.key_target.start + k] = 0.0


def levenberg_marquardt(
    residuals: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    normal_equations: Callable[
        [NDArray[np.float64]], tuple[NDArray[np.float64], NDArray[np.float64]]
    ],
    x0: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    max_iterations: int = 200,
    tolerance: float = 1e-10,
) -> NDArray[np.float64]:
    """Minimize |residuals(x)|² for lo <= x <= hi: damped Gauss–Newton steps
    (JᵀJ + μ·diag(JᵀJ)) δ = -Jᵀr, with ``normal_equations(x)`` giving (JᵀJ, Jᵀr), projected
    onto the bounds; a variable at a bound whose gradient points outwards is held there for
    the step. Stops when a step lowers the cost by less than ``tolerance`` (relative) or after
    ``max_iterations`` Jacobians."""
    x = np.clip(np.asarray(x0, dtype=np.float64), lo, hi)
    r = residuals(x)
    cost = float(r @ r)
    mu = 1e-3
    for _ in range(max_iterations):
        jtj, grad = normal_equations(x)
        held = ((x <= lo) & (grad > 0)) | ((x >= hi) & (grad < 0))
        free = np.flatnonzero(~held)
        if free.size == 0:
            break
        a = jtj[np.ix_(free, free)]
        diag = np.maximum(np.diag(a), 1e-12)
        improved = False
        while mu < 1e12:
            try:
                step = np.linalg.solve(a + mu * np.diag(diag), -grad[free])
            except np.linalg.LinAlgError:
                mu *= 10.0
                continue
            trial = x.copy()
            trial[free] = np.clip(x[free] + step, lo[free], hi[free])
            r_trial = residuals(trial)
            c_trial = float(r_trial @ r_trial)
            if c_trial < cost:
                improved = True
                break
            mu *= 4.0
        if not improved:
            break
        gain = (cost - c_trial) / max(cost, 1e-300)
        x, r, cost = trial, r_trial, c_trial
        mu = max(mu / 3.0, 1e-9)
        if gain < tolerance:
            break
    return x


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
        glob_b[p], glob_a[p] = x[lay.global_b], x[lay.global_a]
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
