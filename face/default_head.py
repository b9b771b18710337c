"""The default head, built procedurally (no downloaded asset), and its animation data.

Geometry comes from :mod:`face.skin` (skin) and :mod:`face.parts` (teeth, tongue, eyes, mouth
cavity) in centimetres and is converted to metres here. Feature points sit on skin vertices
found from the mouth's ring structure, so the inner and outer lip contours are exact vertex
rows. The curve layout follows paper §3.3; the hand-set parameter basis below gives each
feature point's displacement at parameter value 1 (a PCA basis can replace it with
:meth:`face.model.Head.with_basis`).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import NDArray

from face import parts, skin
from face.model import (
    Curve,
    FeaturePoint,
    Framing,
    Head,
    JawRotation,
    Material,
    MeshPart,
    Overlap,
    Vec3,
    vec3,
)
from synthesis.types import PARAMETERS

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

CM = 0.01
SKIN = (0.82, 0.61, 0.51)
LIP = (0.74, 0.38, 0.40)
LIP_INNER = (0.58, 0.26, 0.29)
BROW = (0.24, 0.16, 0.12)
HAIR = (0.22, 0.15, 0.11)
NOSTRIL = (0.32, 0.17, 0.16)

JAW_PIVOT_CM = (0.0, -2.3, 0.2)
JAW_MAX_DEG = 10.0
EXTRA_PARAMETERS = ("tongue_tip_raise",)
"""Beyond the four standard parameters: 0 = tongue at rest ... 1 = tip at the alveolar ridge."""

OVERLAP = Overlap(c1=6.0, c2=3.6)
"""A curve's falloff w_o halves at c2 / c1 = 60 % of its zone; below about 30 % it is nearly 1."""


def _nearest(
    points: FloatArray, target: tuple[float, float, float], mask: NDArray[np.bool_] | None = None
) -> int:
    cand = np.flatnonzero(mask) if mask is not None else np.arange(len(points))
    d = np.linalg.norm(points[cand] - np.asarray(target), axis=1)
    return int(cand[np.argmin(d)])


def _ring_vertex(sk: skin.SkinMesh, ring: int, upper: bool | None, x: float) -> int:
    """The vertex on mouth ring ``ring`` nearest frontal ``x``, on the upper or lower half."""
    half = skin.N_MOUTH // 2
    on = sk.mouth_ring == ring
    if upper is True:
        on &= (sk.mouth_index > 0) & (sk.mouth_index < half)
    elif upper is False:
        on &= sk.mouth_index > half
    cand = np.flatnonzero(on)
    return int(cand[np.argmin(np.abs(sk.vertices[cand, 0] - x))])


def _skin_colors(sk: skin.SkinMesh) -> NDArray[np.float32]:
    v = sk.vertices
    n = len(v)
    col = np.tile(np.asarray(SKIN), (n, 1))

    def mix(target: tuple[float, float, float], amount: FloatArray) -> None:
        a = np.clip(amount, 0.0, 1.0)[:, None]
        col[:] = col * (1 - a) + np.asarray(target) * a

    lam = sk.mouth_lam
    mix(LIP, np.clip((1.1 - lam) / 0.16, 0, 1))
    mix(LIP_INNER, np.clip((0.3 - lam) / 0.25, 0, 1))
    front = np.clip((v[:, 2] - 4.0) / 1.5, 0, 1)
    for ex, ey, _ in skin.EYE_CENTRES:
        side = math.copysign(1.0, ex)
        u = (v[:, 0] - ex) * side  # + toward the temple
        centre = ey + 1.55 + 0.25 * (1 - ((u - 0.1) / 1.9) ** 2) - 0.1 * np.clip(u, 0, None)
        half = 0.34 * np.clip(1.0 - (u + 0.2) / 2.6, 0.35, 1.0)
        band = np.clip((half - np.abs(v[:, 1] - centre)) / 0.12, 0, 1)
        along = np.clip((2.0 - np.abs(u - 0.15)) / 0.35, 0, 1)
        mix(BROW, 0.92 * band * along * front)
    for sx in (1.0, -1.0):
        d = np.linalg.norm((v - [0.6 * sx, -4.78, 9.72]) / [0.33, 0.22, 0.5], axis=1)
        mix(NOSTRIL, np.clip((1.0 - d) / 0.4, 0, 1) * (v[:, 1] < -4.4))
    theta = np.arctan2(v[:, 0], v[:, 2])
    hairline = 7.2 - 2.2 * np.abs(np.sin(theta)) ** 1.5 - 6.0 * np.clip(-np.cos(theta), 0, 1) ** 2
    hairline -= 1.5 * np.exp(-(((np.abs(theta) - 1.35) / 0.25) ** 2))  # sideburn dip above the ears
    mix(HAIR, np.clip((v[:, 1] - hairline) / 0.5, 0, 1))
    rgba = np.ones((n, 4), dtype=np.float32)
    rgba[:, :3] = col
    return rgba


def _tongue_points(v: FloatArray) -> dict[str, int]:
    _, cy, cz = parts.TONGUE_CENTRE
    rx, _, rz = parts.TONGUE_RADII
    top = v[:, 1] > cy
    pts = {
        "6.1": (0.0, cy + 0.5, cz + rz),
        "tongue.s2": (0.0, cy + 0.9, cz + 0.55 * rz),
        "6.2": (0.0, cy + 1.0, cz),
        "tongue.s4": (0.0, cy + 0.9, cz - 0.45 * rz),
        "tongue.s5": (0.0, cy + 0.6, cz - 0.8 * rz),
        "6.3": (0.78 * rx, cy + 0.3, cz + 0.45 * rz),
        "tongue.t2": (0.45 * rx, cy + 0.7, cz + 0.75 * rz),
        "tongue.t4": (-0.45 * rx, cy + 0.7, cz + 0.75 * rz),
        "6.4": (-0.78 * rx, cy + 0.3, cz + 0.45 * rz),
    }
    return {name: _nearest(v, p, top) for name, p in pts.items()}


def _basis(fp: dict[str, FeaturePoint], jaw: JawRotation) -> dict[str, dict[str, Vec3]]:
    """The hand-set basis in metres (the tables below are in cm at parameter value 1)."""

    # Displacements in cm at parameter 1. Left (+x) and right points mirror each other.
    def sym(
        left: str, right: str, d: tuple[float, float, float]
    ) -> dict[str, tuple[float, float, float]]:
        return {left: d, right: (-d[0], d[1], d[2])}

    # lip_opening is the aperture between the inner contours, whatever the jaw does.
    opening = {
        "2.2": (0.0, 0.6, 0.03),
        **sym("2.6", "2.7", (0.0, 0.52, 0.02)),
        "2.3": (0.0, -1.05, 0.0),
        **sym("2.8", "2.9", (0.0, -0.88, 0.0)),
        **sym("2.4", "2.5", (-0.12, -0.1, -0.02)),
        **sym("8.10", "8.9", (0.0, 0.48, 0.03)),
        **sym("8.5", "8.6", (0.0, 0.4, 0.02)),
        "8.2": (0.0, -0.98, 0.0),
        **sym("8.7", "8.8", (0.0, -0.8, 0.0)),
        **sym("8.3", "8.4", (-0.1, -0.08, -0.02)),
    }
    protrusion = {
        "2.2": (0.0, 0.0, 0.35),
        **sym("2.6", "2.7", (-0.3, 0.0, 0.33)),
        "2.3": (0.0, 0.0, 0.35),
        **sym("2.8", "2.9", (-0.3, 0.0, 0.33)),
        **sym("2.4", "2.5", (-0.62, 0.0, 0.22)),
        **sym("8.10", "8.9", (-0.1, 0.08, 0.5)),
        **sym("8.5", "8.6", (-0.32, 0.08, 0.46)),
        "8.2": (0.0, -0.08, 0.5),
        **sym("8.7", "8.8", (-0.32, -0.08, 0.46)),
        **sym("8.3", "8.4", (-0.6, 0.0, 0.25)),
        **sym("5.1", "5.2", (-0.18, 0.0, 0.0)),
    }
    raise_ = {
        "2.2": (0.0, 0.32, 0.04),
        **sym("2.6", "2.7", (0.0, 0.28, 0.03)),
        **sym("2.4", "2.5", (0.0, 0.05, 0.0)),
        **sym("8.10", "8.9", (0.0, 0.28, 0.06)),
        **sym("8.5", "8.6", (0.0, 0.24, 0.05)),
        **sym("8.3", "8.4", (0.0, 0.06, 0.0)),
    }
    tongue = {
        "6.1": (0.0, 0.95, 0.25),
        "tongue.s2": (0.0, 0.55, 0.1),
        "6.2": (0.0, 0.15, 0.0),
        **sym("6.3", "6.4", (0.0, 0.45, 0.1)),
        **sym("tongue.t2", "tongue.t4", (0.0, 0.75, 0.2)),
    }
    cm = {
        "lip_opening": opening,
        "lip_protrusion": protrusion,
        "upper_lip_raise": raise_,
        "tongue_tip_raise": tongue,
    }
    out = {p: {k: vec3(np.asarray(d) * CM) for k, d in table.items()} for p, table in cm.items()}
    # The jaw carries the chin and the jaw line rigidly. The lips ride on it half way, both of
    # them, so the jaw alone moves the closed mouth down without parting the lips (aperture is
    # lip_opening's); the skin between lips and chin stretches.
    carried = {
        "2.1": 1.0,
        "2.13": 0.3,
        "2.14": 0.3,
        "5.1": 0.3,
        "5.2": 0.3,
        "cavity.floor_l": 1.0,
        "cavity.floor": 1.0,
        "cavity.floor_r": 1.0,
    }
    for name in (
        "2.2",
        "2.3",
        "2.6",
        "2.7",
        "2.8",
        "2.9",
        "8.2",
        "8.7",
        "8.8",
        "8.5",
        "8.6",
        "8.9",
        "8.10",
    ):
        carried[name] = 0.5
    for name in ("2.4", "2.5", "8.3", "8.4"):
        carried[name] = 0.4
    jaw_basis = {}
    for name, share in carried.items():
        p = np.asarray(fp[name].position)[None]
        d = (jaw.rotate(p, 1.0) - p)[0] * share
        jaw_basis[name] = vec3(d)
    out["jaw_rotation"] = jaw_basis
    return out


@functools.lru_cache(maxsize=1)
def load_default_head() -> Head:
    """Build (once per process) and return the procedural default head."""
    sk = skin.build_skin()
    v = sk.vertices
    half = skin.N_MOUTH // 2
    outer_ring = int(np.argmin(np.abs(skin.mouth_patch().lam - 1.0)))
    hw_i, hw_o = skin.INNER_HALF_WIDTH, skin.OUTER_HALF_WIDTH
    idx = {
        "2.2": _ring_vertex(sk, 0, True, 0.0),
        "2.3": _ring_vertex(sk, 0, False, 0.0),
        "2.4": _ring_vertex(sk, 0, None, hw_i),
        "2.5": _ring_vertex(sk, 0, None, -hw_i),
        "2.6": _ring_vertex(sk, 0, True, hw_i / 2),
        "2.7": _ring_vertex(sk, 0, True, -hw_i / 2),
        "2.8": _ring_vertex(sk, 0, False, hw_i / 2),
        "2.9": _ring_vertex(sk, 0, False, -hw_i / 2),
        "8.1": _ring_vertex(sk, outer_ring, True, 0.0),
        "8.2": _ring_vertex(sk, outer_ring, False, 0.0),
        "8.3": _ring_vertex(sk, outer_ring, None, hw_o),
        "8.4": _ring_vertex(sk, outer_ring, None, -hw_o),
        "8.5": _ring_vertex(sk, outer_ring, True, hw_o / 2),
        "8.6": _ring_vertex(sk, outer_ring, True, -hw_o / 2),
        "8.7": _ring_vertex(sk, outer_ring, False, hw_o / 2),
        "8.8": _ring_vertex(sk, outer_ring, False, -hw_o / 2),
        "8.10": _ring_vertex(sk, outer_ring, True, 0.55),
        "8.9": _ring_vertex(sk, outer_ring, True, -0.55),
    }
    front = v[:, 2] > 3.0
    idx["2.1"] = _nearest(v, (0.0, -11.9, 7.4), front)
    idx["2.10"] = _nearest(v, (0.0, -10.4, 9.6), front)
    idx["2.13"] = _nearest(v, (5.0, -9.2, 1.8))
    idx["2.14"] = _nearest(v, (-5.0, -9.2, 1.8))
    idx["5.1"] = _nearest(v, (3.9, -5.4, 8.0), front)
    idx["5.2"] = _nearest(v, (-3.9, -5.4, 8.0), front)
    idx["9.3"] = _nearest(v, (0.0, -3.8, 12.0), front)

    tv, tf, tc = parts.tongue()
    t_idx = _tongue_points(tv)
    cavity = parts.cavity(skin.surface_z)
    cv = cavity[0]
    rim = cv[: parts.CAVITY_RIM_POINTS]
    c_idx = {
        "cavity.floor_l": _nearest(rim, (2.3, -10.4, 9.0)),
        "cavity.floor": _nearest(rim, (0.0, -11.4, 9.0)),
        "cavity.floor_r": _nearest(rim, (-2.3, -10.4, 9.0)),
    }

    def fpoint(name: str, mesh: str, verts: FloatArray, i: int) -> FeaturePoint:
        return FeaturePoint(name, mesh, vec3(verts[i] * CM), vertex=i)

    fps = {n: fpoint(n, "skin", v, i) for n, i in idx.items()}
    fps.update({n: fpoint(n, "tongue", tv, i) for n, i in t_idx.items()})
    fps.update({n: fpoint(n, "mouth_cavity", cv, i) for n, i in c_idx.items()})

    ring = sk.mouth_ring
    lips = (ring >= 0) & (sk.mouth_lam <= 1.0)
    mi = sk.mouth_index
    groups = {
        "upper_lip": np.flatnonzero(lips & (mi > 0) & (mi < half)),
        "lower_lip": np.flatnonzero(lips & (mi > half)),
        "inner_lip_contour": np.flatnonzero(ring == 0),
        "outer_lip_contour": np.flatnonzero(ring == outer_ring),
        "eyelid_border": np.flatnonzero(sk.eye_ring == 0),
    }
    skin_part = MeshPart(
        "skin", v * CM, sk.faces, _skin_colors(sk), Material(roughness=0.62), groups
    )
    meshes = {"skin": skin_part}
    for name, (pv, pf, pc), mat in (
        ("upper_teeth", parts.teeth(True), Material(roughness=0.35)),
        ("lower_teeth", parts.teeth(False), Material(roughness=0.35)),
        ("tongue", (tv, tf, tc), Material(roughness=0.4)),
        ("mouth_cavity", cavity, Material(roughness=0.95, double_sided=True)),
    ):
        meshes[name] = MeshPart(name, pv * CM, pf, pc.astype(np.float32), mat)
    eyes = [parts.eye(c, skin.EYEBALL_RADIUS) for c in skin.EYE_CENTRES]
    ev = np.concatenate([e[0] for e in eyes])
    ef = np.concatenate([eyes[0][1], eyes[1][1] + len(eyes[0][0])])
    ec = np.concatenate([e[2] for e in eyes])
    meshes["eyes"] = MeshPart("eyes", ev * CM, ef, ec.astype(np.float32), Material(roughness=0.15))

    jaw = JawRotation(
        pivot=vec3(np.asarray(JAW_PIVOT_CM) * CM),
        axis=(1.0, 0.0, 0.0),
        max_angle=math.radians(JAW_MAX_DEG),
        meshes=("lower_teeth", "tongue"),
    )
    curves = (
        Curve(
            "outer_lip",
            "skin",
            ("8.3", "8.5", "8.10", "8.9", "8.6", "8.4", "8.8", "8.2", "8.7"),
            "closed",
            0.025,
            "gamma",
        ),
        Curve(
            "inner_lip",
            "skin",
            ("2.4", "2.6", "2.2", "2.7", "2.5", "2.9", "2.3", "2.8"),
            "closed",
            0.012,
            "gamma",
        ),
        Curve("jaw", "skin", ("2.13", "2.1", "2.14"), "open", 0.06, "gamma"),
        Curve("cheek_left", "skin", ("5.1",), "point", 0.022, "gamma"),
        Curve("cheek_right", "skin", ("5.2",), "point", 0.022, "gamma"),
        Curve(
            "tongue_sagittal",
            "tongue",
            ("6.1", "tongue.s2", "6.2", "tongue.s4", "tongue.s5"),
            "open",
            0.012,
            "alpha",
        ),
        Curve(
            "cavity_floor",
            "mouth_cavity",
            ("cavity.floor_l", "cavity.floor", "cavity.floor_r"),
            "open",
            0.035,
            "gamma",
        ),
        Curve(
            "tongue_transversal",
            "tongue",
            ("6.3", "tongue.t2", "6.1", "tongue.t4", "6.4"),
            "open",
            0.009,
            "alpha",
        ),
    )
    return Head(
        name="default",
        meshes=meshes,
        feature_points=fps,
        curves=curves,
        basis=_basis(fps, jaw),
        jaw=jaw,
        overlap=OVERLAP,
        parameters=PARAMETERS + EXTRA_PARAMETERS,
        framing=Framing(target=(0.0, -0.034, 0.05), height=0.23),
        notes=("procedural default head; lengths in metres",),
    )
