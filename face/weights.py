"""Weight functions of the animation schema (paper eqs. 3, 5 and 6).

``d`` is the normalized distance D(i) / zone size: 0 on the curve-print, 1 on the zone's
boundary. Every weight is 1 at d = 0 and 0 at d = 1, and 0 beyond.

The paper prints w_alpha = 0.5 (cos d + 1), w_beta = (0.5 (cos d + 1))^2 and
w_gamma = cos(d) / 2; as printed none of them reaches 0 at d = 1 (nor is w_gamma 1 at 0).
The forms that do put pi inside the cosine for alpha and beta and pi/2 for gamma, which is
what is used here: w_alpha = 0.5 (cos(pi d) + 1), w_beta = w_alpha^2, w_gamma = cos(pi d / 2).

Overlapping zones (eq. 5) share a vertex among the curves by their w_b and shape each curve's
falloff with the eq. 6 sigmoid s(d) = 1 / (1 + exp(c1 d - c2)). Here s is rescaled to exactly
1 at d = 0 and 0 at d = 1, ``w_o = (s(d) - s(1)) / (s(0) - s(1))``, so that a vertex leaving
the last zone that holds it stops moving continuously instead of by a step of s(1), and a
curve-print vertex moves by exactly its shift.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def _d(d: ArrayLike) -> FloatArray:
    arr = np.asarray(d, dtype=np.float64)
    if np.any(np.isnan(arr)):
        raise ValueError("normalized distance contains NaN")
    return np.clip(arr, 0.0, 1.0)


def w_alpha(d: ArrayLike) -> FloatArray:
    """0.5 (cos(pi d) + 1): a raised cosine, 0.5 at d = 0.5."""
    x = _d(d)
    return np.asarray(0.5 * (np.cos(np.pi * x) + 1.0))


def w_beta(d: ArrayLike) -> FloatArray:
    """(0.5 (cos(pi d) + 1))^2: a sharper falloff, 0.25 at d = 0.5."""
    return np.asarray(w_alpha(d) ** 2)


def w_gamma(d: ArrayLike) -> FloatArray:
    """cos(pi d / 2): a broad falloff, sqrt(2)/2 at d = 0.5."""
    x = _d(d)
    return np.asarray(np.cos(0.5 * np.pi * x))


WEIGHTS: dict[str, Callable[[ArrayLike], FloatArray]] = {
    "alpha": w_alpha,
    "beta": w_beta,
    "gamma": w_gamma,
}
"""Weight functions by the name a :class:`face.model.Curve` uses."""

LIPSCHITZ: dict[str, float] = {
    "alpha": np.pi / 2,
    "beta": 0.75 * np.sqrt(3) * np.pi / 2,
    "gamma": np.pi / 2,
}
"""Largest |dw/dd| of each weight function (used to state continuity bounds).

alpha: (pi/2) sin(pi d) peaks at pi/2. beta: 2 w_alpha w_alpha' = (pi/2)(1 + cos x) sin x with
x = pi d, largest at x = pi/3, giving (3 sqrt(3) / 8) pi. gamma: (pi/2) sin(pi d / 2) <= pi/2.
"""


def sigmoid(d: ArrayLike, c1: float, c2: float) -> FloatArray:
    """The paper's eq. 6: 1 / (1 + exp(c1 d - c2)), unclipped."""
    x = np.asarray(d, dtype=np.float64)
    return np.asarray(1.0 / (1.0 + np.exp(c1 * x - c2)))


def w_overlap(d: ArrayLike, c1: float, c2: float) -> FloatArray:
    """Eq. 6 rescaled to 1 at d = 0 and 0 at d = 1 (see the module docstring)."""
    x = _d(d)
    s0, s1 = sigmoid(0.0, c1, c2), sigmoid(1.0, c1, c2)
    return np.asarray((sigmoid(x, c1, c2) - s1) / (s0 - s1))


def overlap_lipschitz(c1: float, c2: float) -> float:
    """Largest |dw_o/dd| on [0, 1]: c1 s (1 - s) peaks at 1/4 c1 where s = 1/2, if inside."""
    s0, s1 = float(sigmoid(0.0, c1, c2)), float(sigmoid(1.0, c1, c2))
    centre = np.clip(c2 / c1, 0.0, 1.0)
    s = float(sigmoid(centre, c1, c2))
    return c1 * s * (1.0 - s) / (s0 - s1)
