"""3D cubic spline curves through feature points, as linear maps (paper §3).

A curve's knots are placed by chord length between its neutral feature points and stay fixed
when the points move. A cubic spline with fixed knots is linear in its control values, so the
approximation points are ``S = B @ P`` for a constant matrix ``B`` of shape (M, m): moving the
feature points by ``dP`` (m, 3) moves the approximation points by ``B @ dP``. That matrix is
what the animator precomputes.

Closed curves use periodic end conditions; open curves use natural ones (so two points give a
straight segment).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

FloatArray = NDArray[np.float64]

_DENSE = 64  # samples per segment when measuring arc length


def knots(points: FloatArray, kind: str) -> FloatArray:
    """Chord-length knot values: shape (m,) for open curves, (m + 1,) for closed ones."""
    pts = np.asarray(points, dtype=np.float64)
    if kind == "closed":
        pts = np.vstack([pts, pts[:1]])
    chords = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    if np.any(chords <= 0):
        bad = int(np.argmin(chords))
        raise ValueError(
            f"feature points {bad} and {bad + 1} of the curve coincide; "
            "a spline needs distinct points"
        )
    return np.concatenate([[0.0], np.cumsum(chords)])


def basis_matrix(points: FloatArray, kind: str, u: FloatArray) -> FloatArray:
    """The (M, m) matrix ``B`` with ``spline(u) = B @ points`` for the curve through ``points``."""
    pts = np.asarray(points, dtype=np.float64)
    m = len(pts)
    uu = np.asarray(u, dtype=np.float64)
    if kind == "point":
        return np.ones((len(uu), 1))
    k = knots(pts, kind)
    eye = np.eye(m)
    if kind == "closed":
        values = np.vstack([eye, eye[:1]])
        spline = CubicSpline(k, values, bc_type="periodic")
    else:
        spline = CubicSpline(k, eye, bc_type="natural")
    return np.asarray(spline(uu))


def approximation_points(
    points: FloatArray, kind: str, spacing: Callable[[FloatArray], FloatArray]
) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
    """Approximation points along the curve and their basis matrix.

    ``spacing(p)`` gives the local mesh edge length (k,) at points (k, 3). Each segment between
    two feature points is split into ``floor(∫ ds / h)`` pieces of equal ``∫ ds / h``, so the
    points follow the mesh density and are never closer than the local edge length; every
    feature point is itself an approximation point. Returns ``(S, B, segment)``: positions
    (M, 3), the (M, m) matrix with ``S = B @ points``, and for each approximation point the
    index (M,) of the segment it lies on (segment s runs from feature point s to s + 1; the
    last point of an open curve is given to the last segment).
    """
    pts = np.asarray(points, dtype=np.float64)
    if kind == "point":
        return pts.copy(), np.ones((1, 1)), np.zeros(1, dtype=np.int64)
    k = knots(pts, kind)
    n_seg = len(k) - 1
    u_all: list[FloatArray] = []
    seg_all: list[NDArray[np.int64]] = []
    for s in range(n_seg):
        dense_u = np.linspace(k[s], k[s + 1], _DENSE + 1)
        dense = basis_matrix(pts, kind, dense_u) @ pts
        ds = np.linalg.norm(np.diff(dense, axis=0), axis=1)
        h = spacing(0.5 * (dense[1:] + dense[:-1]))
        if np.any(~np.isfinite(h)) or np.any(h <= 0):
            raise ValueError("spacing must be positive and finite along the curve")
        cum = np.concatenate([[0.0], np.cumsum(ds / h)])
        pieces = max(1, int(np.floor(cum[-1])))
        targets = np.linspace(0.0, cum[-1], pieces + 1)[:-1]
        u_all.append(np.interp(targets, cum, dense_u))
        seg_all.append(np.full(len(targets), s, dtype=np.int64))
    if kind == "open":
        u_all.append(np.array([k[-1]]))
        seg_all.append(np.array([n_seg - 1], dtype=np.int64))
    u = np.concatenate(u_all)
    basis = basis_matrix(pts, kind, u)
    return basis @ pts, basis, np.concatenate(seg_all)
