"""PCA parameterization of feature-point tracks (paper §3–4): markers -> four parameters.

For one speaker, every frame's marker coordinates (d = 2 or 3 per marker) are stacked into a
vector; PCA (:class:`sklearn.decomposition.PCA`) reduces them to four components. The
components are then named with the phones known to move each parameter
(:data:`CONTRASTS`): for parameter p, the contrast

    c_p = mean PCA score at centres of p's "high" phones - mean at its "low" phones  (4,)

points, in the 4-D component space, the way p moves. The four unit contrasts u_p are matched
to an orthonormal set of directions r_p by orthogonal Procrustes (maximize Σ_p u_p·r_p, the
SVD solution R = U Vᵀ of C = [u_1 .. u_4] = U Σ Vᵀ). Where a contrast lies along one
component this is that component with the right sign; where PCA mixed two parameters of
similar variance (its eigenvectors are then any rotation of their plane) the rotation
separates them again. Parameter p is the score projected on r_p; its marker-space direction
is Σ_k R_kp · component_k, so the :class:`MarkerBasis` maps markers to raw parameters and
back (it can drive a face's feature points). A parameter whose phones do not occur gets the
direction left orthogonal to the others (noted).

Limitation: if two parameters truly move together in the data (the same marker motion), no
rotation of the components separates them; the alignment of each parameter (u_p·r_p, 1 =
perfect) is kept in the basis to show how well it was identified.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from sklearn.decomposition import PCA

from synthesis import inventory
from synthesis.inventory import PhoneInfo
from synthesis.types import PARAMETERS, Phone

Test = Callable[[PhoneInfo], bool]

CONTRASTS: dict[str, tuple[Test, Test]] = {
    "lip_opening": (
        lambda i: i.has("vowel"),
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
"""(high phones, low phones) of each parameter: vowels vs bilabials for the opening,
rounded vowels and post-alveolars vs spread front vowels for the protrusion, labiodentals vs
bilabials for the upper lip, open vowels vs sibilants and high vowels for the jaw."""


@dataclass(frozen=True)
class MarkerBasis:
    """A speaker's marker PCA: ``mean`` (d,), ``directions`` (4, d) in PARAMETERS order.

    ``alignment`` (4,) is u_p·r_p, how well each parameter's phone contrast matches its
    direction (1 = exactly; 0 where the contrast phones were absent).
    """

    markers: tuple[str, ...]
    mean: NDArray[np.float64]
    directions: NDArray[np.float64]
    explained_variance_ratio: NDArray[np.float64]
    alignment: NDArray[np.float64]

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
    offset = 0
    centre_scores: dict[str, list[NDArray[np.float64]]] = {}
    for times, f, phones in tracks:
        for row, symbol in _centre_rows(times, phones):
            centre_scores.setdefault(symbol, []).append(scores[offset + row])
        offset += f.shape[0]
    contrasts = np.zeros((len(PARAMETERS), len(PARAMETERS)))  # columns u_p
    notes = []
    for p, name in enumerate(PARAMETERS):
        high, low = CONTRASTS[name]
        hi = [s for sym, v in centre_scores.items() if high(inventory.get(sym)) for s in v]
        lo = [s for sym, v in centre_scores.items() if low(inventory.get(sym)) for s in v]
        c = np.mean(hi, axis=0) - np.mean(lo, axis=0) if hi and lo else np.zeros(len(PARAMETERS))
        norm = float(np.linalg.norm(c))
        if norm > 0:
            contrasts[:, p] = c / norm
        else:
            notes.append(f"PCA: no phones to identify {name}; it gets the direction left over")
    u, _, vt = np.linalg.svd(contrasts)
    rotation = u @ vt  # columns r_p, orthonormal
    alignment = np.einsum("kp,kp->p", contrasts, rotation)
    directions = rotation.T @ pca.components_  # (4, d)
    basis = MarkerBasis(
        tuple(markers),
        pca.mean_.copy(),
        directions,
        pca.explained_variance_ratio_.copy(),
        alignment,
    )
    return basis, notes
