"""The procedural skin of the default head: a signed-distance head shape, meshed by rays.

Lengths here are centimetres in a head frame: x to the subject's left (the viewer's right in
the frontal view), y up, z forward out of the face; y = 0 is eye level. The default head
converts to metres when it assembles the :class:`face.model.Head`.

Meshing: every vertex is a direction from a centre inside the head, and its position is where
that ray leaves the shape. Directions come from three sources: a coarse spherical lattice, a
finer one over the face, and structured rings around the mouth and the eyes (these make the
lips dense and give the mouth and eye openings exact borders). The triangulation is the
convex hull of the unit directions (a spherical Delaunay triangulation); triangles inside the
mouth slit, the eye openings and below the neck cut are removed. The lips get their
cross-section (vermilion bulge and the roll-in at the inner contour) from the ring
coordinate, not from the distance field, so the lip outline and its colour agree exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull

from face import sdf

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

CENTRE = np.array([0.0, -1.5, -0.5])
"""Ray origin inside the head (cm)."""

MOUTH_Y = -7.4
"""Height of the stomion (the lip junction) in cm."""
MOUTH_Z = 9.55
"""Depth of the stomion in cm (before the lip cross-section is added)."""
ARCH = 0.12
"""Dental-arch curvature: z falls by ARCH * x**2 (cm) away from the midline."""
INNER_HALF_WIDTH = 2.45
OUTER_HALF_WIDTH = 2.62
NEUTRAL_HALF_GAP = 0.004
"""Half the neutral gap between the inner lip contours at the midline (cm): lips at rest touch."""

EYE_CENTRES = ((3.15, 0.15, 6.95), (-3.15, 0.15, 6.95))
EYEBALL_RADIUS = 1.2
NECK_BOTTOM = -30.0

N_MOUTH = 144
"""Points on each mouth ring (so the inner lip contour is 144 vertices)."""
N_EYE = 72


def head_sdf(p: FloatArray) -> FloatArray:
    """Signed distance (n,) of points (n, 3) in cm to the head shape without lips."""
    s = sdf.ellipsoid(p, (0.0, 2.3, -0.9), (7.35, 9.9, 9.9))  # cranium
    s = sdf.smin(s, sdf.ellipsoid(p, (0.0, -2.8, 2.4), (6.6, 7.6, 7.0)), 2.0)  # midface
    s = sdf.smin(s, sdf.ellipsoid(p, (0.0, -7.0, 2.2), (5.9, 4.6, 6.6)), 1.8)  # jaw
    s = sdf.smin(s, sdf.ellipsoid(p, (0.0, -10.0, 7.5), (2.5, 1.7, 1.9)), 1.2)  # chin
    s = sdf.smin(s, sdf.ellipsoid(sdf.arch(p, ARCH), (0.0, -7.2, 6.0), (3.4, 2.6, 3.55)), 1.2)
    s = sdf.smin(s, sdf.ellipsoid(p, (0.0, -26.0, -1.4), (6.0, 20.0, 6.3)), 2.4)  # neck
    for sx in (1.0, -1.0):
        s = sdf.smin(s, sdf.ellipsoid(p, (4.3 * sx, -2.5, 5.3), (2.6, 2.2, 2.3)), 2.0)  # cheek
        s = sdf.smin(s, sdf.ellipsoid(p, (2.9 * sx, -3.3, 6.9), (1.7, 1.6, 1.5)), 1.4)  # malar pad
        s = sdf.smin(s, sdf.ellipsoid(p, (7.3 * sx, -1.4, -1.0), (0.9, 3.0, 1.9)), 0.5)  # ear
    s = sdf.smin(
        s, sdf.round_cone(sdf.arch(p, 0.1), (-4.2, 1.7, 7.7), (4.2, 1.7, 7.7), 0.95, 0.95), 1.0
    )
    for ex, ey, ez in EYE_CENTRES:
        socket = sdf.ellipsoid(p, (ex * 1.04, ey + 0.2, ez + 1.6), (1.75, 1.4, 1.25))
        s = sdf.smax(s, -socket, 1.0)
        s = sdf.smin(s, sdf.ellipsoid(p, (ex, ey, ez), (1.38, 1.32, 1.36)), 0.35)  # eyelids
    nose = sdf.round_cone(p, (0.0, 0.6, 8.45), (0.0, -3.2, 10.85), 0.62, 0.75)  # ridge
    nose = sdf.smin(nose, sdf.round_cone(p, (0.0, 0.3, 7.8), (0.0, -3.6, 9.5), 0.8, 1.35), 0.6)
    nose = sdf.smin(nose, sdf.ellipsoid(p, (0.0, -3.75, 10.75), (0.95, 0.9, 1.0)), 0.5)
    nose = sdf.smin(nose, sdf.ellipsoid(p, (0.0, -4.45, 9.75), (0.95, 0.6, 1.2)), 0.5)
    for sx in (1.0, -1.0):
        nose = sdf.smin(nose, sdf.ellipsoid(p, (1.2 * sx, -4.3, 9.25), (0.72, 0.62, 0.85)), 0.45)
    return sdf.smin(s, nose, 1.1)


def surface_z(xy: FloatArray) -> FloatArray:
    """The z (k,) of the head shape's front surface at frontal points ``xy`` (k, 2), in cm.

    This is the distance field's surface, without the lips' cross-section.
    """
    origins = np.column_stack([xy, np.zeros(len(xy))])
    forward = np.tile([0.0, 0.0, 1.0], (len(xy), 1))
    return sdf.ray_cast(head_sdf, origins, forward, far=20.0, step=0.15)


@dataclass(frozen=True)
class RingPatch:
    """Structured rings of frontal (x, y) points around an opening.

    ``points`` has shape (rings, n, 2); ring 0 is the opening's border. ``lam`` (rings,) is
    the ring coordinate: 0 on the border, 1 on the lip outline (mouth) or the lid crease.
    """

    points: FloatArray
    lam: FloatArray


def _spread(t: FloatArray) -> FloatArray:
    # Uniform t bunches points at the corners of a lens; this moves them toward the middle.
    return np.asarray(t - 0.22 * np.sin(2.0 * t))


def _lerp_rings(a: FloatArray, b: FloatArray, s: FloatArray) -> FloatArray:
    return np.asarray(a[None] + (b - a)[None] * s[:, None, None])


def lip_profiles(x: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Upper and lower vermilion heights (cm above / below the stomion) at frontal ``x``."""
    u = np.clip(np.abs(x) / OUTER_HALF_WIDTH, 0.0, 1.0)
    upper = 0.92 * (1.0 - u**2) ** 0.55
    upper += 0.12 * np.exp(-(((np.abs(x) - 0.55) / 0.32) ** 2))  # Cupid's bow peaks
    upper -= 0.10 * np.exp(-((x / 0.22) ** 2))  # the bow's dip
    lower = 1.02 * (1.0 - u**2.2) ** 0.7
    return np.asarray(upper), np.asarray(lower)


def mouth_patch() -> RingPatch:
    """Rings around the mouth: inner lip contour, vermilion, then skin out to an ellipse."""
    t = _spread(np.linspace(0.0, 2.0 * np.pi, N_MOUTH, endpoint=False))
    c, s = np.cos(t), np.sin(t)
    up = s >= 0
    xi = INNER_HALF_WIDTH * c
    gap = NEUTRAL_HALF_GAP * np.clip(1.0 - (xi / INNER_HALF_WIDTH) ** 2, 0.0, 1.0)
    inner = np.stack([xi, MOUTH_Y + np.where(up, gap, -gap) * np.abs(np.sign(s))], axis=1)
    xo = OUTER_HALF_WIDTH * c
    hu, hl = lip_profiles(xo)
    outer = np.stack([xo, MOUTH_Y + np.where(up, hu, -hl) * np.abs(s) ** 0.25], axis=1)
    ellipse = np.stack([4.3 * c, MOUTH_Y + 0.3 + np.where(up, 1.85, 3.05) * s], axis=1)
    lip_s = np.array([0.0, 0.04, 0.1, 0.18, 0.28, 0.4, 0.54, 0.7, 0.86, 1.0])
    skin_s = np.array([0.1, 0.22, 0.36, 0.52, 0.7, 0.86, 1.0])
    rings = np.concatenate([_lerp_rings(inner, outer, lip_s), _lerp_rings(outer, ellipse, skin_s)])
    lam = np.concatenate([lip_s, 1.0 + skin_s * 2.0])
    return RingPatch(rings, lam)


def eye_patch(centre: tuple[float, float, float]) -> RingPatch:
    """Rings around one eye: the palpebral fissure, then the lids out to an ellipse."""
    ex, ey, _ = centre
    side = np.sign(ex)
    t = np.linspace(0.0, 2.0 * np.pi, N_EYE, endpoint=False)
    c, s = np.cos(t), np.sin(t)
    # Almond: the outer corner a little higher than the inner one, the upper lid arched.
    x = ex + side * (1.45 * c + 0.1)
    height = np.where(s >= 0, 0.5, 0.36) * np.abs(s) ** 0.9
    fissure = np.stack([x, ey + 0.08 * side * (x - ex) / 1.45 + np.sign(s) * height], axis=1)
    ellipse = np.stack(
        [ex + side * (2.15 * c + 0.05), ey + 0.1 + np.where(s >= 0, 1.45, 1.25) * s], axis=1
    )
    ring_s = np.array([0.0, 0.08, 0.2, 0.36, 0.56, 0.78, 1.0])
    return RingPatch(_lerp_rings(fissure, ellipse, ring_s), ring_s * 2.0)


def _fibonacci(n: int) -> FloatArray:
    i = np.arange(n) + 0.5
    phi = np.arccos(1.0 - 2.0 * i / n)
    theta = np.pi * (1.0 + 5.0**0.5) * i
    return np.stack([np.sin(phi) * np.sin(theta), np.cos(phi), np.sin(phi) * np.cos(theta)], axis=1)


def _chart(d: FloatArray) -> FloatArray:
    """Azimuth and elevation (n, 2) in radians of unit directions (n, 3)."""
    return np.stack([np.arctan2(d[:, 0], d[:, 2]), np.arcsin(np.clip(d[:, 1], -1, 1))], axis=1)


def _inside(points: FloatArray, polygon: FloatArray) -> NDArray[np.bool_]:
    """Even-odd point-in-polygon test of points (n, 2) against a closed polygon (k, 2)."""
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    px, py = points[:, 0:1], points[:, 1:2]
    crosses = (a[None, :, 1] > py) != (b[None, :, 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = a[None, :, 0] + (py - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / (
            b[None, :, 1] - a[None, :, 1]
        )
    return np.asarray((crosses & (px < x_at)).sum(axis=1) % 2 == 1)


def _frontal_directions(xy: FloatArray) -> FloatArray:
    # A frontal (x, y) maps to the ray through it on a rough face surface.
    z = MOUTH_Z - ARCH * xy[:, 0] ** 2 + 0.4
    p = np.column_stack([xy, z]) - CENTRE
    return np.asarray(p / np.linalg.norm(p, axis=1, keepdims=True))


@dataclass(frozen=True)
class SkinMesh:
    """The meshed skin: vertices (n, 3) cm, faces (m, 3), and per-vertex labels.

    ``mouth_ring``/``eye_ring`` hold the ring index (-1 off the patch) and ``lam`` the ring
    coordinate; ``ring_t`` the index along the ring.
    """

    vertices: FloatArray
    faces: IntArray
    mouth_ring: IntArray
    mouth_index: IntArray
    mouth_lam: FloatArray
    eye_ring: IntArray
    eye_lam: FloatArray


REFINE_ROUNDS = 4
"""Rounds of splitting over-long stitching edges (where rays graze a steep side, the nose)."""
REFINE_LENGTH = 0.45
"""Stitching edges on the face longer than this (cm) get a new ray through their middle."""


def _lattice(patches: list[RingPatch], phi_min: float) -> FloatArray:
    """Background directions: a coarse spherical lattice, finer over the face, none in patches."""
    coarse = _fibonacci(5200)
    fine = _fibonacci(26000)

    def in_face(d: FloatArray) -> NDArray[np.bool_]:
        theta = np.degrees(np.arctan2(d[:, 0], d[:, 2]))
        phi = np.degrees(np.arcsin(d[:, 1]))
        return np.asarray((np.abs(theta) < 62) & (phi > -78) & (phi < 42))

    background = np.concatenate([coarse[~in_face(coarse)], fine[in_face(fine)], [[0.0, 1.0, 0.0]]])
    background = background[np.arcsin(np.clip(background[:, 1], -1, 1)) > phi_min]
    return background[_outside_patches(background, patches)]


def _outside_patches(d: FloatArray, patches: list[RingPatch]) -> NDArray[np.bool_]:
    """Directions (n, 3) not inside, nor right next to, any ring patch (in the chart)."""
    keep = np.ones(len(d), dtype=bool)
    chart = _chart(d)
    for patch in patches:
        ring = _chart(_frontal_directions(patch.points[-1]))
        centre = ring.mean(axis=0)
        grown = centre + (ring - centre) * 1.06 + np.sign(ring - centre) * 0.004
        keep &= ~_inside(chart, grown)
    return keep


def _stitch(
    directions: FloatArray,
    patch_id: IntArray,
    patch_ring: IntArray,
    outer_ring: IntArray,
    phi_min: float,
) -> IntArray:
    """Triangles joining the lattice and each patch's outermost ring (a convex hull of rays).

    Inside a patch the rings' own quads are used, so the openings' borders are exact and
    nothing spans the mouth slit; raises if the hull misses a patch border edge.
    """
    is_outer = (patch_id >= 0) & (patch_ring == outer_ring[np.maximum(patch_id, 0)])
    stitch = np.flatnonzero((patch_id < 0) | is_outer)
    hull = stitch[ConvexHull(directions[stitch]).simplices.astype(np.int64)]
    same = (patch_id[hull] == patch_id[hull][:, :1]).all(axis=1)
    hull = hull[~((patch_id[hull] >= 0).all(axis=1) & same)]
    have = {tuple(sorted(e)) for t in hull for e in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))}
    for k in range(len(outer_ring)):
        ring_idx = np.flatnonzero(is_outer & (patch_id == k))
        nxt = np.roll(ring_idx, -1)
        missing = sum(tuple(sorted((a, b))) not in have for a, b in zip(ring_idx, nxt, strict=True))
        if missing:
            raise ValueError(
                f"patch {k}: {missing} border edges are not in the stitching; "
                "widen the lattice margin"
            )
    centroid = directions[hull].mean(axis=1)
    return hull[np.arcsin(centroid[:, 1] / np.linalg.norm(centroid, axis=1)) >= phi_min]


def build_skin() -> SkinMesh:
    """Mesh the head: directions, hull triangulation, ray cast, lip cross-section."""
    mouth = mouth_patch()
    eyes = [eye_patch(c) for c in EYE_CENTRES]
    groups = [mouth, *eyes]
    phi_min = float(np.arctan2(NECK_BOTTOM - CENTRE[1], 5.6))
    ring_dirs = np.concatenate([_frontal_directions(g.points.reshape(-1, 2)) for g in groups])
    n_ring = len(ring_dirs)
    background = _lattice(groups, phi_min)
    directions = np.concatenate([ring_dirs, background])
    radius = sdf.ray_exit(head_sdf, CENTRE, directions, far=34.0, step=0.15)

    patch_id = np.full(n_ring, -1, dtype=np.int64)
    patch_ring = np.full(n_ring, -1, dtype=np.int64)
    patch_faces = []
    start = 0
    for k, g in enumerate(groups):
        r, per = g.points.shape[:2]
        patch_id[start : start + r * per] = k
        patch_ring[start : start + r * per] = np.repeat(np.arange(r), per)
        patch_faces.append(_ring_faces(r, per) + start)
        start += r * per
    outer_ring = np.array([g.points.shape[0] - 1 for g in groups])

    for round_ in range(REFINE_ROUNDS + 1):
        n = len(directions)
        pid = np.concatenate([patch_id, np.full(n - n_ring, -1)])
        pring = np.concatenate([patch_ring, np.full(n - n_ring, -1)])
        hull = _stitch(directions, pid, pring, outer_ring, phi_min)
        if round_ == REFINE_ROUNDS:
            break
        # Rays that graze a steep side (the nose) land far apart: split such edges.
        points = CENTRE + radius[:, None] * directions
        e = np.unique(
            np.sort(np.concatenate([hull[:, [0, 1]], hull[:, [1, 2]], hull[:, [2, 0]]]), axis=1),
            axis=0,
        )
        length = np.linalg.norm(points[e[:, 0]] - points[e[:, 1]], axis=1)
        on_face = (points[e].mean(axis=1)[:, 2] > 6.0) & (points[e].mean(axis=1)[:, 1] > -13.0)
        long = e[(length > REFINE_LENGTH) & on_face]
        if len(long) == 0:
            break
        mid = directions[long[:, 0]] + directions[long[:, 1]]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        mid = mid[_outside_patches(mid, groups)]
        directions = np.concatenate([directions, mid])
        radius = np.concatenate([radius, sdf.ray_exit(head_sdf, CENTRE, mid, far=34.0, step=0.15)])

    faces = np.concatenate([hull, *patch_faces])
    # Orient every triangle outward (seen from the centre the directions are star-shaped).
    tri = directions[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", normal, tri.mean(axis=1)) < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]

    n = len(directions)
    mouth_ring = np.full(n, -1, dtype=np.int64)
    mouth_index = np.full(n, -1, dtype=np.int64)
    mouth_lam = np.full(n, np.inf)
    eye_ring = np.full(n, -1, dtype=np.int64)
    eye_lam = np.full(n, np.inf)
    rings, per = mouth.points.shape[:2]
    n_mouth = rings * per
    mouth_ring[:n_mouth] = np.repeat(np.arange(rings), per)
    mouth_index[:n_mouth] = np.tile(np.arange(per), rings)
    mouth_lam[:n_mouth] = np.repeat(mouth.lam, per)
    start = n_mouth
    for eye in eyes:
        er, ep = eye.points.shape[:2]
        eye_ring[start : start + er * ep] = np.repeat(np.arange(er), ep)
        eye_lam[start : start + er * ep] = np.repeat(eye.lam, ep)
        start += er * ep

    vertices = CENTRE + radius[:, None] * directions
    vertices = _lip_cross_section(vertices, mouth_ring, mouth_lam)
    vertices = _eyelid_roll(vertices, eye_lam, eye_ring)
    used = np.zeros(n, dtype=bool)
    used[faces] = True
    if not used.all():
        remap = np.cumsum(used) - 1
        faces = remap[faces]
        vertices = vertices[used]
        mouth_ring, mouth_index, mouth_lam = mouth_ring[used], mouth_index[used], mouth_lam[used]
        eye_ring, eye_lam = eye_ring[used], eye_lam[used]
    return SkinMesh(vertices, faces, mouth_ring, mouth_index, mouth_lam, eye_ring, eye_lam)


def _ring_faces(rings: int, per: int) -> IntArray:
    """Two triangles per quad between consecutive closed rings of ``per`` points."""
    r, i = np.meshgrid(np.arange(rings - 1), np.arange(per), indexing="ij")
    a = r * per + i
    b = r * per + (i + 1) % per
    c, d = a + per, b + per
    quads = np.stack([a.ravel(), b.ravel(), d.ravel(), c.ravel()], axis=1)
    return np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]]).astype(np.int64)


def _lip_cross_section(v: FloatArray, ring: IntArray, lam: FloatArray) -> FloatArray:
    """Give the lips volume: a vermilion bulge and a roll-in toward the teeth at the border."""
    v = v.copy()
    on = ring >= 0
    la = lam[on]
    x = v[on, 0]
    fade = np.clip(1.0 - (np.abs(x) / (OUTER_HALF_WIDTH + 0.4)) ** 4, 0.0, 1.0)
    # Forward bulge peaking inside the vermilion, a small ridge at the border (the white
    # roll), fading out over the skin rings.
    bulge = np.where(
        la <= 1.0,
        0.32 * np.sin(np.pi * np.clip(0.15 + 0.85 * la, 0, 1)) ** 0.6 + 0.06 * la**6,
        0.06 * np.exp(-(((la - 1.0) / 0.35) ** 2)),
    )
    # Roll-in: near the inner contour the lip turns back toward the teeth.
    roll = 0.55 * np.clip(1.0 - la / 0.35, 0.0, 1.0) ** 2
    dz = (bulge - roll) * fade
    v[on, 2] += dz
    return v


def _eyelid_roll(v: FloatArray, lam: FloatArray, ring: IntArray) -> FloatArray:
    """Pull the lid border onto the eyeball so no gap shows between lid and eye."""
    v = v.copy()
    for centre in EYE_CENTRES:
        c = np.asarray(centre)
        near = (ring >= 0) & (np.sign(v[:, 0]) == np.sign(c[0]))
        d = v[near] - c
        r = np.linalg.norm(d, axis=1)
        target = EYEBALL_RADIUS + 0.04
        pull = np.clip(1.0 - lam[near] / 0.5, 0.0, 1.0) ** 1.5
        new_r = r + (target - r) * pull
        v[near] = c + d * (new_r / r)[:, None]
    return v
