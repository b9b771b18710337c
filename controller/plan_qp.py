"""The planner's quadratic program: track an ideal through a first-order lag, within bounds.

For ``m`` independent servos over ``n`` frames (all arrays ``(m, n)`` unless said):

    minimize   1/2 sum w (x - y)^2 + 1/2 smoothing sum (d2g)^2
    subject to low <= g <= high, |dg| <= step, |d2g| <= accel,

where ``x_1..x_n`` are the unknown horn positions, ``g_j = (x_{j+1} - a x_j) / (1 - a)``
the goals that produce them through ``x_{k+1} = a x_k + (1 - a) g_k``, ``dg`` and ``d2g``
their first and second differences (continuing the start state's last two goals), and, if
the window ends at rest, ``REST_WEIGHT`` times the last two steps squared is added.

With the horn positions as unknowns every row is banded: a goal, step or step change
touches at most four consecutive unknowns (x_j .. x_{j-3}), so the Hessian and every
normal-equation matrix are banded with 3 sub-diagonals; the servos' blocks do not couple
and are solved as one banded system. The method is a primal-dual interior point with
Mehrotra's predictor-corrector (Nocedal & Wright, *Numerical Optimization*, 2nd ed.,
§16.6): one banded Cholesky factorization and two solves per iteration, about ten
iterations from a start near the feasible set.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_solve_banded, cholesky_banded

Array = NDArray[np.float64]

SMOOTHING = 1e-3
"""Weight of the goal's second difference squared: only breaks ties between equal fits."""

REST_WEIGHT = 1e4
"""Weight of each of a resting window's last two steps squared."""

MAX_ITERATIONS = 60
GAP_TOL = 1e-3  # mean complementarity (ticks x multiplier) at which the plan is optimal
FEAS_TOL = 1e-3  # ticks
STEP_BACK = 0.995  # fraction of the way to the boundary an interior step may go
START_SLACK = 10.0  # ticks: least slack of a bound at the start
START_GAP = 1000.0  # slack x multiplier at the start

_BAND = 4  # unknowns a row touches: x_j .. x_{j-3}
_PAIRS = [(o1, o2) for o1 in range(_BAND) for o2 in range(o1, _BAND)]


def coefficients(lag: Array) -> Array:
    """Row coefficients (3, m, 4) of g_j, dg_j and d2g_j on x_j, x_{j-1}, x_{j-2}, x_{j-3}."""
    b0 = 1.0 / (1.0 - lag)
    b1 = -lag / (1.0 - lag)
    zero = np.zeros_like(b0)
    return np.stack(
        [
            np.stack([b0, b1, zero, zero], axis=1),
            np.stack([b0, b1 - b0, -b1, zero], axis=1),
            np.stack([b0, b1 - 2.0 * b0, b0 - 2.0 * b1, b1], axis=1),
        ]
    )


def rows(z: Array, lag: Array, position: Array, goal: Array, step: Array) -> Array:
    """Row values (3, m, n) for horn positions z (m, n): goals, steps, step changes.

    ``position`` (m,) is x_0, ``goal`` and ``step`` (m,) the last goal and step before.
    """
    out = np.empty((3, *z.shape))
    g = out[0]
    g[:, 0] = z[:, 0] - lag * position
    g[:, 1:] = z[:, 1:] - lag[:, None] * z[:, :-1]
    g /= (1.0 - lag)[:, None]
    d1 = out[1]
    d1[:, 0] = g[:, 0] - goal
    d1[:, 1:] = g[:, 1:] - g[:, :-1]
    out[2, :, 0] = d1[:, 0] - step
    out[2, :, 1:] = d1[:, 1:] - d1[:, :-1]
    return out


class BandedRows:
    """The stacked rows' coefficients, arranged for the two products the solver needs."""

    def __init__(self, lag: Array) -> None:
        coef = coefficients(lag)  # (3, m, 4)
        self.pairs = np.stack([coef[:, :, o1] * coef[:, :, o2] for o1, o2 in _PAIRS])
        self.by_offset = coef.transpose(2, 0, 1).copy()  # (4, 3, m)

    def add_outer(self, ab: Array, scale: Array) -> None:
        """ab (m, 4, n) lower-banded += sum over families and rows j of scale c_j c_j^T.

        ``scale`` (3, m, n). Row j touches columns j - o1 >= j - o2; in lower storage
        ``ab[:, d, col] = H[col + d, col]``.
        """
        n = ab.shape[2]
        terms = np.einsum("pfm,fmn->pmn", self.pairs, scale)
        for p, (o1, o2) in enumerate(_PAIRS):
            if o2 < n:
                ab[:, o2 - o1, : n - o2] += terms[p, :, o2:]

    def add_transposed(self, rhs: Array, r: Array) -> None:
        """rhs (m, n) += C^T r for row values ``r`` (3, m, n)."""
        n = rhs.shape[1]
        terms = np.einsum("ofm,fmn->omn", self.by_offset, r)
        for o in range(min(_BAND, n)):
            rhs[:, : n - o] += terms[o, :, o:]


@dataclass(frozen=True)
class QPResult:
    """The solution: real ``goals`` (m, n), Newton ``iterations``, whether it ``converged``
    and the worst bound excess ``violation`` (ticks)."""

    goals: Array
    iterations: int
    converged: bool
    violation: float


def _longest(v: Array, dv: Array) -> float:
    """The largest step in (0, 1] keeping v + a dv >= 0 (v > 0 throughout)."""
    worst = float(np.max(-dv / v))
    return 1.0 if worst <= 1.0 else 1.0 / worst


class TrackingQP:
    """One window's problem (see the module docstring).

    ``y``, ``w`` (m, n) targets and weights; ``lag`` (m,) the factor ``a``; ``bounds`` the
    (m,) arrays low, high, step, accel; ``state`` the (m,) arrays x_0, last goal, last step.
    Everything is shifted to x_0 = 0 internally (goals shift with the horn: b0 + b1 = 1).
    """

    def __init__(
        self,
        y: Array,
        w: Array,
        *,
        lag: Array,
        bounds: tuple[Array, Array, Array, Array],
        state: tuple[Array, Array, Array],
        end_at_rest: bool,
        smoothing: float = SMOOTHING,
    ) -> None:
        position, goal, step = state
        self.origin = position.copy()
        m, n = y.shape
        self.shape = (m, n)
        self.lag = lag
        self.y = y - self.origin[:, None]
        self.zero = np.zeros(m)
        self.start = (self.zero, goal - self.origin, step.copy())
        low, high, vmax, amax = bounds
        self.high = np.empty((3, m, n))
        self.high[0] = (high - self.origin)[:, None]
        self.high[1] = vmax[:, None]
        self.high[2] = amax[:, None]
        self.low = -self.high
        self.low[0] = (low - self.origin)[:, None]
        self.banded = BandedRows(lag)
        consts = rows(np.zeros((m, n)), lag, *self.start)  # the rows' constant parts
        quad = np.zeros((3, m, n))
        quad[2] = smoothing
        if end_at_rest:
            quad[1, :, max(n - 2, 0) :] = REST_WEIGHT
        self.hess = np.zeros((m, _BAND, n))
        self.hess[:, 0, :] = w
        self.banded.add_outer(self.hess, quad)
        self.lin = w * self.y
        self.banded.add_transposed(self.lin, -quad * consts)

    def rows(self, z: Array) -> Array:
        """Row values (3, m, n) at horn positions z (m, n), shifted coordinates."""
        return rows(z, self.lag, *self.start)

    def _hess_times(self, z: Array) -> Array:
        h = self.hess
        out = h[:, 0, :] * z
        for d in range(1, _BAND):
            out[:, d:] += h[:, d, :-d] * z[:, :-d]
            out[:, :-d] += h[:, d, :-d] * z[:, d:]
        return out

    def solve(self, start: Array) -> QPResult:
        """Solve from horn positions ``start`` (m, n) (absolute ticks, any, ideally near the
        feasible set). Interior point on rows + s_hi = high, rows - s_lo = low, s >= 0,
        multipliers lam >= 0; upper/lower stacked on a leading axis of 2."""
        m, n = self.shape
        z = start - self.origin[:, None]
        r = self.rows(z)
        s = np.maximum(np.stack([self.high - r, r - self.low]), START_SLACK)
        lam = START_GAP / s
        converged = False
        iterations = 0
        while iterations < MAX_ITERATIONS:
            r_dual = self._hess_times(z) - self.lin
            self.banded.add_transposed(r_dual, lam[0] - lam[1])
            r_p = np.stack([r + s[0] - self.high, r - s[1] - self.low])
            gap = float(np.sum(lam * s)) / s.size
            if (
                gap < GAP_TOL
                and float(np.max(np.abs(r_p))) < FEAS_TOL
                and float(np.max(np.abs(r_dual))) < FEAS_TOL
            ):
                converged = True
                break
            iterations += 1
            d = lam / s
            ab = self.hess.copy()
            self.banded.add_outer(ab, d[0] + d[1])
            factor = cholesky_banded(ab.transpose(1, 0, 2).reshape(_BAND, m * n), lower=True)
            newton = _Newton(self, factor, r_dual, r_p, s, lam, d)
            # Predictor (affine scaling: aim at lam s = 0), then the corrector, centred at
            # sigma * gap with the predictor's second-order term cancelled.
            dz, ds, dl = newton.direction(-lam * s)
            a_p, a_d = _longest(s, ds), _longest(lam, dl)
            gap_aff = float(np.sum((lam + a_d * dl) * (s + a_p * ds))) / s.size
            sigma = (gap_aff / gap) ** 3
            dz, ds, dl = newton.direction(sigma * gap - lam * s - dl * ds)
            a_p = STEP_BACK * _longest(s, ds)
            a_d = STEP_BACK * _longest(lam, dl)
            z = z + a_p * dz
            s = s + a_p * ds
            lam = lam + a_d * dl
            r = self.rows(z)
        violation = float(np.max(np.maximum(r - self.high, self.low - r), initial=0.0))
        return QPResult(r[0] + self.origin[:, None], iterations, converged, violation)


@dataclass
class _Newton:
    """One interior-point iteration's linearization, with its factorized normal matrix."""

    qp: TrackingQP
    factor: Array
    r_dual: Array
    r_p: Array
    s: Array
    lam: Array
    d: Array

    def direction(self, comp: Array) -> tuple[Array, Array, Array]:
        """Newton step (dz, ds, dl) toward lam s = current + ``comp``; ds and dl eliminated
        into the banded normal equations."""
        qp, s, d, r_p = self.qp, self.s, self.d, self.r_p
        m, n = qp.shape
        rhs = -self.r_dual
        qp.banded.add_transposed(
            rhs, comp[1] / s[1] - comp[0] / s[0] - d[0] * r_p[0] - d[1] * r_p[1]
        )
        dz = cho_solve_banded((self.factor, True), rhs.reshape(-1), check_finite=False)
        dz = dz.reshape(m, n)
        drow = rows(dz, qp.lag, qp.zero, qp.zero, qp.zero)
        ds = np.stack([-(r_p[0] + drow), drow + r_p[1]])
        dl = (comp - self.lam * ds) / s
        return dz, ds, dl
