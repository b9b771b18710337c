"""Inner parts of a head: teeth and gums, tongue, eyes.

Lengths are centimetres in a head frame with y up and z forward, where the front of the
upper teeth is at z = UPPER_TEETH_Z and their edge at y = UPPER_EDGE_Y; callers place them.
Each builder returns ``(vertices (n, 3), faces (m, 3), colors (n, 4))`` with faces
counter-clockwise from outside.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Part = tuple[FloatArray, IntArray, FloatArray]

ENAMEL = (0.95, 0.93, 0.86, 1.0)
GUM = (0.80, 0.42, 0.45, 1.0)
TONGUE = (0.66, 0.29, 0.32, 1.0)
TONGUE_BACK = (0.38, 0.14, 0.16, 1.0)
SCLERA = (0.93, 0.91, 0.87, 1.0)
IRIS = (0.33, 0.42, 0.50, 1.0)
PUPIL = (0.03, 0.03, 0.04, 1.0)

ARCH_QUADRATIC = 0.30
ARCH_QUARTIC = 0.05
"""Dental arch: the teeth's front surface is at z0 - arch_depth(x), a U rather than a V."""


def arch_depth(x: FloatArray | float) -> FloatArray:
    """How far (cm) the dental arch recedes at frontal ``x``."""
    xx = np.asarray(x, dtype=np.float64)
    return np.asarray(ARCH_QUADRATIC * xx**2 + ARCH_QUARTIC * xx**4)


def _arch_slope(x: float) -> float:
    return 2 * ARCH_QUADRATIC * x + 4 * ARCH_QUARTIC * x**3


UPPER_TEETH_Z = 8.72
LOWER_TEETH_Z = 8.42
UPPER_EDGE_Y = -7.47
LOWER_EDGE_Y = -7.3
"""Where the arch's front is (z) and the incisal edges are (y): the upper ones overlap the
lower ones by 1.7 mm and stand 3 mm in front of them."""


def uv_sphere(n_lat: int, n_lon: int) -> tuple[FloatArray, IntArray, FloatArray]:
    """A unit sphere with poles on ±y: vertices (n, 3), faces (m, 3), latitudes (n,)."""
    lat = np.linspace(-np.pi / 2, np.pi / 2, n_lat + 1)[1:-1]
    lon = np.linspace(-np.pi, np.pi, n_lon, endpoint=False)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    v = np.stack([np.cos(la) * np.sin(lo), np.sin(la), np.cos(la) * np.cos(lo)], axis=-1).reshape(
        -1, 3
    )
    v = np.vstack([v, [[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]]])
    lats = np.concatenate([la.ravel(), [-np.pi / 2, np.pi / 2]])
    rows, south, north = n_lat - 1, len(v) - 2, len(v) - 1
    faces = []
    for r in range(rows - 1):
        for c in range(n_lon):
            a, b = r * n_lon + c, r * n_lon + (c + 1) % n_lon
            a2, b2 = a + n_lon, b + n_lon
            faces += [(a, a2, b), (b, a2, b2)]
    for c in range(n_lon):
        faces.append((south, c, (c + 1) % n_lon))
        top = (rows - 1) * n_lon
        faces.append((north, top + (c + 1) % n_lon, top + c))
    return v, np.asarray(faces, dtype=np.int64), lats


def superellipsoid(
    radii: tuple[float, float, float],
    e_vertical: float,
    e_round: float,
    n_lat: int = 14,
    n_lon: int = 20,
) -> tuple[FloatArray, IntArray]:
    """A superellipsoid centred at 0: exponents below 1 make it boxier."""
    v, f, _ = uv_sphere(n_lat, n_lon)
    lat = np.arcsin(np.clip(v[:, 1], -1, 1))
    lon = np.arctan2(v[:, 0], v[:, 2])

    def sp(w: FloatArray, e: float) -> FloatArray:
        return np.asarray(np.sign(w) * np.abs(w) ** e)

    cl = sp(np.cos(lat), e_vertical)
    out = np.stack(
        [cl * sp(np.sin(lon), e_round), sp(np.sin(lat), e_vertical), cl * sp(np.cos(lon), e_round)],
        axis=1,
    )
    return out * np.asarray(radii), f


def _arch_frame(x: float) -> FloatArray:
    """Rotation (3, 3) turning a tooth's +z toward the outward normal of the arch at ``x``."""
    n = np.array([_arch_slope(x), 0.0, 1.0])
    n /= np.linalg.norm(n)
    side = np.cross([0.0, 1.0, 0.0], n)
    return np.stack([side, [0.0, 1.0, 0.0], n], axis=1)


def _arch_x(arc: float) -> float:
    """The x at which the arc length along the arch from the midline equals ``arc`` (signed)."""
    xs = np.linspace(0.0, 4.0, 4001)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(xs), np.diff(arch_depth(xs))))])
    return float(np.sign(arc) * np.interp(abs(arc), s, xs))


# (width, crown height, thickness) in cm, from the midline outward.
_UPPER = (
    (0.86, 1.05, 0.62),
    (0.68, 0.92, 0.55),
    (0.78, 0.98, 0.72),
    (0.70, 0.80, 0.85),
    (0.68, 0.74, 0.9),
)
_LOWER = (
    (0.54, 0.9, 0.55),
    (0.6, 0.9, 0.58),
    (0.7, 0.95, 0.7),
    (0.7, 0.8, 0.8),
    (0.72, 0.74, 0.85),
)


def teeth(upper: bool) -> Part:
    """A row of teeth along the dental arch, with a gum band, for one jaw."""
    table = _UPPER if upper else _LOWER
    z0 = UPPER_TEETH_Z if upper else LOWER_TEETH_Z
    edge_y = UPPER_EDGE_Y if upper else LOWER_EDGE_Y
    toward_gum = 1.0 if upper else -1.0
    verts, faces, colors = [], [], []
    count = 0
    for side in (1.0, -1.0):
        arc = 0.0
        for i, (w, h, d) in enumerate(table):
            centre_arc = side * (arc + w / 2 + 0.005)
            arc += w + 0.01
            x = _arch_x(centre_arc)
            v, f = superellipsoid((w / 2, h / 2, d / 2), 0.35, 0.6, n_lat=7, n_lon=11)
            # Thin toward the biting edge, as incisors are.
            t = (v[:, 1] / (h / 2)) * toward_gum  # -1 at the edge, +1 at the gum
            v[:, 2] *= 0.55 + 0.45 * (t + 1) / 2 if i < 3 else 1.0
            v[:, 2] -= d / 2  # the front face sits on the arch
            v = v @ _arch_frame(x).T
            v += [x, edge_y + toward_gum * h / 2, z0 - float(arch_depth(x))]
            verts.append(v)
            faces.append(f + count)
            colors.append(np.tile(ENAMEL, (len(v), 1)))
            count += len(v)
    gv, gf = _gum(upper, z0, edge_y)
    verts.append(gv)
    faces.append(gf + count)
    colors.append(np.tile(GUM, (len(gv), 1)))
    return np.concatenate(verts), np.concatenate(faces).astype(np.int64), np.concatenate(colors)


def _gum(upper: bool, z0: float, edge_y: float) -> tuple[FloatArray, IntArray]:
    """A tube along the arch just behind the teeth's roots."""
    n_along, n_round = 28, 10
    xs = np.linspace(-2.5, 2.5, n_along)
    ang = np.linspace(0.0, 2.0 * np.pi, n_round, endpoint=False)
    gy = edge_y + (1.12 if upper else -1.02)
    ring = np.stack([np.zeros(n_round), 0.32 * np.sin(ang), 0.45 * np.cos(ang) - 0.3], axis=1)
    verts = []
    for x in xs:
        frame = _arch_frame(x)
        verts.append(ring @ frame.T + [x, gy, z0 - float(arch_depth(x))])
    v = np.concatenate(verts)
    faces = []
    for a in range(n_along - 1):
        for b in range(n_round):
            p, q = a * n_round + b, a * n_round + (b + 1) % n_round
            faces += [(p, q, p + n_round), (q, q + n_round, p + n_round)]
    return v, np.asarray(faces, dtype=np.int64)


def eye(centre: tuple[float, float, float], radius: float) -> Part:
    """An eyeball looking along +z: sclera, iris and pupil as vertex colours."""
    v, f, _ = uv_sphere(40, 64)
    # Rotate so the sphere's +y pole looks forward, for round iris rings.
    v = v[:, [0, 2, 1]] * [1.0, -1.0, 1.0]
    f = f[:, [0, 2, 1]]
    angle = np.degrees(np.arccos(np.clip(v[:, 2], -1, 1)))
    colors = np.tile(SCLERA, (len(v), 1))
    colors[angle < 33] = IRIS
    ring = (angle >= 29) & (angle < 33)
    colors[ring] = np.asarray(IRIS) * 0.6 + [0, 0, 0, 0.4]
    colors[angle < 13] = PUPIL
    # The cornea bulges a little over the iris.
    v[angle < 33] *= 1.0 + 0.05 * np.cos(np.radians(angle[angle < 33]) * 2.7)[:, None]
    return v * radius + np.asarray(centre), f, colors
