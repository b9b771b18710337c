"""Signed-distance primitives and a radial ray caster for the procedural head.

All functions are vectorized over points of shape (n, 3); distances are approximate (the
ellipsoid bound of Quilez), which is enough to find a surface by bisection along rays.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
Sdf = Callable[[FloatArray], FloatArray]


def _norm(q: FloatArray) -> FloatArray:
    return np.sqrt(np.einsum("ij,ij->i", q, q))


def ellipsoid(
    p: FloatArray, centre: tuple[float, float, float], radii: tuple[float, ...]
) -> FloatArray:
    """Approximate signed distance (n,) from points ``p`` (n, 3) to an axis-aligned ellipsoid."""
    r = np.asarray(radii, dtype=np.float64)
    q = (p - np.asarray(centre)) / r
    k0 = _norm(q)
    k1 = _norm(q / r)
    return np.asarray(k0 * (k0 - 1.0) / np.maximum(k1, 1e-12))


def round_cone(
    p: FloatArray,
    a: tuple[float, float, float],
    b: tuple[float, float, float],
    ra: float,
    rb: float,
) -> FloatArray:
    """Signed distance (n,) to a capsule from ``a`` (radius ``ra``) to ``b`` (radius ``rb``)."""
    pa = p - np.asarray(a)
    ba = np.asarray(b, dtype=np.float64) - np.asarray(a)
    h = np.clip(pa @ ba / float(ba @ ba), 0.0, 1.0)
    return np.asarray(_norm(pa - h[:, None] * ba) - (ra + (rb - ra) * h))


def smin(a: FloatArray, b: FloatArray, k: float) -> FloatArray:
    """Polynomial smooth minimum (smooth union) with blend radius ``k``."""
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return np.asarray(b * (1.0 - h) + a * h - k * h * (1.0 - h))


def smax(a: FloatArray, b: FloatArray, k: float) -> FloatArray:
    """Smooth maximum (smooth intersection; ``smax(a, -b, k)`` subtracts ``b``)."""
    return -smin(-a, -b, k)


def arch(p: FloatArray, curvature: float) -> FloatArray:
    """Points with z shifted by ``curvature * x**2``, so a straight shape follows a dental arch."""
    q = p.copy()
    q[:, 2] += curvature * q[:, 0] ** 2
    return q


def ray_cast(
    sdf: Sdf,
    origin: FloatArray,
    directions: FloatArray,
    far: float,
    step: float,
    iterations: int = 30,
) -> FloatArray:
    """Distances (n,) along unit ``directions`` (n, 3) from ``origin`` to the outermost surface.

    ``origin`` is one point (3,) or one per ray (n, 3).

    Sphere-traces inward from ``far``, moving by half the (approximate) distance to the shape
    and at least ``0.2 * step``, until the first point inside the shape, then bisects. The
    outermost crossing is taken so that a ray through a hollow keeps the skin,
    not an inner wall. Rays that never enter the shape raise ``ValueError``.
    """
    n = directions.shape[0]
    t = np.full(n, float(far))
    prev = t.copy()
    todo = np.ones(n, dtype=bool)
    while todo.any():
        idx = np.flatnonzero(todo)
        o = origin if origin.ndim == 1 else origin[idx]
        d = sdf(o + t[idx, None] * directions[idx])
        hit = d <= 0
        done = idx[hit]
        todo[done] = False
        go = idx[~hit]
        prev[go] = t[go]
        t[go] -= np.maximum(0.5 * d[~hit], 0.2 * step)
        dead = go[t[go] <= 0]
        if dead.size:
            raise ValueError(f"{dead.size} rays never entered the shape")
    return _bisect(sdf, origin, directions, inside=t, outside=prev, iterations=iterations)


def ray_exit(
    sdf: Sdf,
    origin: FloatArray,
    directions: FloatArray,
    far: float,
    step: float,
    iterations: int = 30,
) -> FloatArray:
    """Distances (n,) along unit ``directions`` from ``origin`` (inside) to where rays leave.

    The innermost crossing: a ray that leaves the shape and would enter it again further out
    (beside the nose, say) stops at the first exit, so steep sides facing the origin are
    sampled continuously. Marches outward by half the distance to the surface, at least
    ``0.2 * step``, then bisects. ``ValueError`` if the origin is outside or a ray never leaves.
    """
    n = directions.shape[0]
    if np.any(sdf(np.atleast_2d(origin)) > 0):
        raise ValueError("ray_exit needs an origin inside the shape")
    t = np.zeros(n)
    prev = t.copy()
    todo = np.ones(n, dtype=bool)
    while todo.any():
        idx = np.flatnonzero(todo)
        d = sdf(origin + t[idx, None] * directions[idx])
        out = d > 0
        todo[idx[out]] = False
        go = idx[~out]
        prev[go] = t[go]
        t[go] += np.maximum(0.5 * -d[~out], 0.2 * step)
        if np.any(t[go] > far):
            raise ValueError(f"{int(np.sum(t[go] > far))} rays never left the shape")
    return _bisect(sdf, origin, directions, inside=prev, outside=t, iterations=iterations)


def _bisect(
    sdf: Sdf,
    origin: FloatArray,
    directions: FloatArray,
    inside: FloatArray,
    outside: FloatArray,
    iterations: int,
) -> FloatArray:
    """Ray distances (n,) of the surface, bisected between bracketing ``inside`` and
    ``outside`` distances (n,) along unit ``directions``."""
    lo, hi = inside, outside
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        d = sdf(origin + mid[:, None] * directions)
        inner = d <= 0
        lo = np.where(inner, mid, lo)
        hi = np.where(inner, hi, mid)
    return np.asarray(0.5 * (lo + hi))
