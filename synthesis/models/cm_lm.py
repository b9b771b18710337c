"""Levenberg–Marquardt with bounds, on the normal equations (the Cohen–Massaro fit's
minimizer: deterministic, no random element)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray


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
