"""PCA parameterization of feature-point tracks (paper §3–4): markers -> four parameters.

For one speaker, every frame's marker coordinates (d = 2 or 3 per marker) are stacked into a
vector; PCA (:class:`sklearn.decomposition.PCA`) reduces them to four components. The
components are then named with the phones known to move each parameter
(:data:`CONTRASTS`): for parameter p and component k, the effect

    e_pk = (mean score_k at centres of p's "high" phones - mean at its "low" phones) / sd_k

is computed, each parameter gets the component of largest |e| under a one-to-one assignment
(Hungarian method, :func:`scipy.optimize.linear_sum_assignment`), and the component's sign is
flipped where needed so the "high" phones score higher. A parameter whose phones do not occur
gets the component left over (noted). The learned :class:`MarkerBasis` maps markers to raw
parameters and back, so it can drive a face's feature points.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment
from sklearn.decomposition import PCA

from synthesis import inventory
from synthesis.inventory import PhoneInfo
from synthesis.types import PARAMETERS, Phone

Test = Callable[[PhoneInfo], bool]

CONTRASTS: dict[str, tuple[Test, Test]] = {
    "lip_opening": (
        lambda i: i.has("vowel") and i.has("low"),
        lambda i: i.has("bilabial_stop"),
    ),
    "lip_protrusion": (
        lambda i: (i.has("vowel") and i.has("rounded")) or i.has("post_alveolar"),
        lambda i: i.has("vowel") and i.has("front") and not i.has("rounded") and not i.has("low"),
    ),
    "upper_lip_raise": (
        lambda i: i.has("labiodental"),
        lambda i: i.has("bilabial_stop"),
    ),
    "jaw_rotation": (
        lambda i: i.has("vowel") and i.has("low"),
        lambda i: i.has("sibilant") or (i.has("vowel") and i.has("high")),
    ),
}
"""(high phones, low phones) of each parameter: open vowels vs bilabials for the opening,
rounded vowels and post-alveolars vs spread front vowels for the protrusion, labiodentals vs
bilabials for the upper lip, open vowels vs sibilants and high vowels for the jaw."""


@dataclass(frozen=True)
class MarkerBasis:
    """A speaker's marker PCA: ``mean`` (d,), ``directions`` (4, d) in PARAMETERS order."""

    markers: tuple[str, ...]
    mean: NDArray[np.float64]
    directions: NDArray[np.float64]
    explained_variance_ratio: NDArray[np.float64]
    effects: NDArray[np.float64]  # (4 parameters, 4 components) before assignment
    component_of: tuple[int, int, int, int]

    def transform(self, frames: NDArray[np.float64]) -> NDArray[np.float64]:
        """Raw parameters (n, 4) from marker frames (n, d)."""
        return (np.asarray(frames) - self.mean) @ self.directions.T

    def inverse(self, params: NDArray[np.float64]) -> NDArray[np.float64]:
        """Marker frames (n, d) from raw parameters (n, 4): the basis driving feature points."""
        return np.asarray(params) @ self.directions + self.mean


def _centre_rows(times: NDArray[np.float64], phones: Sequence[Phone]) -> list[tuple[int, str]]:
    """(frame index nearest the centre, symbol) for the phones whose centre lies in ``times``."""
    out = []
    for p in phones:
        if times[0] <= p.centre <= times[-1]:
            out.append((int(np.argmin(np.abs(times - p.centre))), p.symbol))
    return out


def fit_marker_basis(
    tracks: Sequence[tuple[NDArray[np.float64], NDArray[np.float64], Sequence[Phone]]],
    markers: Sequence[str],
) -> tuple[MarkerBasis, list[str]]:
    """Fit the basis on ``tracks`` of (times (n,), frames (n, d), phones); returns it and notes."""
    frames = np.concatenate([f for _, f, _ in tracks])
    if frames.shape[1] < len(PARAMETERS) or frames.shape[0] <= len(PARAMETERS):
        raise ValueError(
            f"PCA needs at least {len(PARAMETERS)} coordinates and more frames than that; got "
            f"{frames.shape[1]} coordinates and {frames.shape[0]} frames (use more markers)"
        )
    pca = PCA(n_components=len(PARAMETERS)).fit(frames)
    scores = pca.transform(frames)
    sd = scores.std(axis=0)
    sd[sd == 0] = 1.0
    offset = 0
    centre_scores: dict[str, list[NDArray[np.float64]]] = {}
    for times, f, phones in tracks:
        for row, symbol in _centre_rows(times, phones):
            centre_scores.setdefault(symbol, []).append(scores[offset + row])
        offset += f.shape[0]
    effects = np.zeros((len(PARAMETERS), len(PARAMETERS)))
    notes = []
    for p, name in enumerate(PARAMETERS):
        high, low = CONTRASTS[name]
        hi = [s for sym, v in centre_scores.items() if high(inventory.get(sym)) for s in v]
        lo = [s for sym, v in centre_scores.items() if low(inventory.get(sym)) for s in v]
        if hi and lo:
            effects[p] = (np.mean(hi, axis=0) - np.mean(lo, axis=0)) / sd
        else:
            notes.append(f"PCA: no phones to identify {name}; it gets the component left over")
    rows, cols = linear_sum_assignment(-np.abs(effects))
    component_of = [0] * len(PARAMETERS)
    for p, k in zip(rows, cols, strict=True):
        component_of[p] = int(k)
    directions = np.empty((len(PARAMETERS), frames.shape[1]))
    for p, k in enumerate(component_of):
        sign = -1.0 if effects[p, k] < 0 else 1.0
        directions[p] = sign * pca.components_[k]
    basis = MarkerBasis(
        tuple(markers),
        pca.mean_.copy(),
        directions,
        pca.explained_variance_ratio_.copy(),
        effects,
        tuple(component_of),  # type: ignore[arg-type]
    )
    return basis, notes
