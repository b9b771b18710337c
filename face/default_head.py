"""The default head: MakeHuman's hm08 head (CC0), annotated and rigged for the paper's schema.

Geometry comes from :mod:`face.makehuman` (the committed asset), the feature points and
curves from the data table :mod:`face.hm08`. Speech parameters move feature points by the
hand-set basis below (metres at parameter 1); the curves' influence zones carry that onto
the mesh (paper §3). The rest shifts close hm08's slightly parted lips and press them
together (:func:`face.lips.closure_rest`), the jaw turns about the hinge fitted to the Face
Unit jawOpen, and the expression layer (:mod:`face.expressions`) adds Face Units on top.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from face import expressions, hm08, lips, makehuman, mouth
from face.model import (
    Curve,
    FaceModel,
    FeaturePoint,
    Framing,
    JawRotation,
    Material,
    MeshPart,
    Overlap,
    Rotation,
    Vec3,
    VertexOffset,
    vec3,
)
from synthesis.types import EXPRESSIONS, PARAMETERS

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

MM = 0.001
JAW_MAX_DEG = 10.0
"""jaw_rotation 1 turns the jaw 10 degrees: about 15 mm between the incisors."""
EXTRA_PARAMETERS = ("tongue_tip_raise",)
"""Beyond the four standard parameters: 0 = tongue at rest ... 1 = tip at the alveolar ridge."""
OVERLAP = Overlap(c1=8.0, c2=5.6)
"""The falloff w_o halves at c2 / c1 = 70 % of a zone; below about 40 % it is nearly 1."""


def _sym(left: str, right: str, d: tuple[float, float, float]) -> dict[str, tuple[float, ...]]:
    """The same displacement on a left point and, mirrored in x, on its right twin."""
    return {left: d, right: (-d[0], d[1], d[2])}


# Displacements in millimetres at parameter value 1 (+x is the figure's left).
OPENING_MM = {
    # lip_opening is the aperture between the inner contours, whatever the jaw does: 22 mm
    # at 1, from lips pressed 3 mm into each other at 0 (lips.PRESS), so they touch at 0.14.
    "2.2": (0.0, 6.5, 0.3),
    **_sym("2.6", "2.7", (0.0, 5.6, 0.2)),
    "2.3": (0.0, -15.5, 0.0),
    **_sym("2.8", "2.9", (0.0, -13.0, 0.0)),
    **_sym("2.4", "2.5", (-1.2, -1.5, -0.3)),
    "8.1": (0.0, 5.0, 0.3),
    **_sym("8.10", "8.9", (0.0, 4.8, 0.3)),
    **_sym("8.5", "8.6", (0.0, 3.9, 0.2)),
    "8.2": (0.0, -14.0, 0.0),
    **_sym("8.7", "8.8", (0.0, -11.3, 0.0)),
    **_sym("8.3", "8.4", (-1.0, -1.3, -0.2)),
}
PROTRUSION_MM = {
    # Rounding: the corners come in (the mouth narrows), the lips come forward and turn out.
    "2.2": (0.0, 0.0, 5.0),
    **_sym("2.6", "2.7", (-3.5, 0.0, 5.0)),
    "2.3": (0.0, 0.0, 5.0),
    **_sym("2.8", "2.9", (-3.5, 0.0, 5.0)),
    **_sym("2.4", "2.5", (-6.5, 0.0, 3.0)),
    "8.1": (0.0, 0.8, 6.0),
    **_sym("8.10", "8.9", (-1.5, 0.7, 6.0)),
    **_sym("8.5", "8.6", (-3.8, 0.4, 5.5)),
    "8.2": (0.0, -0.8, 6.0),
    **_sym("8.7", "8.8", (-3.8, -0.5, 5.5)),
    **_sym("8.3", "8.4", (-6.5, 0.0, 3.0)),
    **_sym("5.1", "5.2", (-2.0, 0.0, 0.0)),
}
RAISE_MM = {
    "2.2": (0.0, 3.0, 0.3),
    **_sym("2.6", "2.7", (0.0, 2.6, 0.2)),
    **_sym("2.4", "2.5", (0.0, 0.5, 0.0)),
    "8.1": (0.0, 2.5, 0.5),
    **_sym("8.10", "8.9", (0.0, 2.5, 0.5)),
    **_sym("8.5", "8.6", (0.0, 2.0, 0.4)),
    **_sym("8.3", "8.4", (0.0, 0.5, 0.0)),
}
TONGUE_MM = {
    "6.1": (0.0, 9.5, 2.5),
    "tongue.s2": (0.0, 5.5, 1.0),
    "6.2": (0.0, 1.5, 0.0),
    **_sym("6.3", "6.4", (0.0, 4.5, 1.0)),
    **_sym("tongue.t2", "tongue.t4", (0.0, 7.5, 2.0)),
}


def _basis(fp: dict[str, FeaturePoint], jaw: JawRotation) -> dict[str, dict[str, Vec3]]:
    tables = {
        "lip_opening": OPENING_MM,
        "lip_protrusion": PROTRUSION_MM,
        "upper_lip_raise": RAISE_MM,
        "tongue_tip_raise": TONGUE_MM,
    }
    out = {p: {k: vec3(np.asarray(d) * MM) for k, d in t.items()} for p, t in tables.items()}
    out["jaw_rotation"] = mouth.jaw_basis(fp, jaw)
    return out


def _expression_offsets(
    arrays: dict[str, Any], where: makehuman.Hm08Index
) -> dict[str, tuple[VertexOffset, ...]]:
    """The expression layer: weighted sums of Face Units, on the skin (base.obj indices)."""
    n = len(arrays["skin_vertices"])
    out: dict[str, tuple[VertexOffset, ...]] = {}
    for param, units in expressions.EXPRESSION_UNITS.items():
        delta = np.zeros((n, 3))
        for unit, weight in units.items():
            local, keep = where.local("skin", arrays[f"unit_{unit}_index"])
            delta[local] += weight * arrays[f"unit_{unit}_delta"][keep]
        moved = np.flatnonzero(np.abs(delta).max(axis=1) > 1e-7)
        out[param] = (VertexOffset("skin", moved, delta[moved]),)
    return out


def _gaze(centres: FloatArray) -> tuple[Rotation, ...]:
    """Each eyeball turns about its centre: up/down first, then sideways."""
    out = []
    for centre, mesh in zip(centres, ("eye_left", "eye_right"), strict=True):
        c = vec3(centre)
        # gaze_y +1 is up: a turn about +x by a negative angle lifts the front.
        out.append(
            Rotation(
                c, (1.0, 0.0, 0.0), -math.radians(expressions.GAZE_DEG["gaze_y"]), (mesh,), "gaze_y"
            )
        )
        out.append(
            Rotation(
                c, (0.0, 1.0, 0.0), math.radians(expressions.GAZE_DEG["gaze_x"]), (mesh,), "gaze_x"
            )
        )
    return tuple(out)


def _lips(v: FloatArray, faces: IntArray, where: makehuman.Hm08Index) -> tuple[IntArray, IntArray]:
    """The upper and lower lip: the lips mask's pieces holding 2.2 and 2.3 once the corners
    (within 6 mm of 2.4 and 2.5) are taken out; hm08's lips meet only there."""
    from scipy.sparse.csgraph import connected_components

    from face.zones import edge_graph

    keep = makehuman.asset()["mask_lips"] > 128
    for name in ("2.4", "2.5"):
        corner = v[where(hm08.FEATURE_POINTS[name])[1]]
        keep &= np.linalg.norm(v - corner, axis=1) > 0.006
    g = edge_graph(v, faces).tocsr()
    g = g.multiply(keep[:, None]).multiply(keep[None, :]).tocsr()
    g.eliminate_zeros()
    _, label = connected_components(g, directed=False)
    up = label == label[where(hm08.FEATURE_POINTS["2.2"])[1]]
    lo = label == label[where(hm08.FEATURE_POINTS["2.3"])[1]]
    return np.flatnonzero(up & keep), np.flatnonzero(lo & keep)


def _groups(v: FloatArray, faces: IntArray, where: makehuman.Hm08Index) -> dict[str, IntArray]:
    def rows(ring: tuple[int, ...]) -> IntArray:
        return np.array([where(i)[1] for i in ring], dtype=np.int64)

    inner, outer = rows(hm08.INNER_LIP_RING), rows(hm08.OUTER_LIP_RING)
    left, right = hm08.INNER_LIP_RING.index(7192), hm08.INNER_LIP_RING.index(432)
    # Rows from the right corner to the left one, corners included.
    upper = np.concatenate([inner[right:], inner[: left + 1]])
    lower = inner[left : right + 1][::-1]
    lo, hi = (np.asarray(b) * 0.1 for b in hm08.NOSE_BOX_DM)
    nose = np.flatnonzero(np.all((v >= lo) & (v <= hi), axis=1))
    upper_lip, lower_lip = _lips(v, faces, where)
    return {
        "upper_lip": upper_lip,
        "lower_lip": lower_lip,
        "inner_lip_upper": upper,
        "inner_lip_lower": lower,
        "inner_lip_contour": inner,
        "outer_lip_contour": outer,
        "nose": nose,
    }


def _mouth_depth(v: FloatArray, faces: IntArray, inner: IntArray, inside: int) -> FloatArray:
    """How far (metres, along the mesh) each vertex inside the mouth lies from where the lips
    meet; -1 outside the mouth. The inside is what lies beyond the inner lip contour from the
    vertex ``inside`` (one in the mouth's bag)."""
    from scipy.sparse.csgraph import dijkstra

    from face.zones import edge_graph

    keep = np.ones(len(v), dtype=bool)
    keep[inner] = False
    g = edge_graph(v, faces).tocsr()
    walled = g.multiply(keep[:, None]).multiply(keep[None, :]).tocsr()
    walled.eliminate_zeros()
    reach = np.isfinite(dijkstra(walled, directed=False, indices=inside))
    dist = dijkstra(g, directed=False, indices=inner, min_only=True)
    return np.asarray(np.where(reach, dist, -1.0))


def _points(v: FloatArray, where: makehuman.Hm08Index) -> dict[str, FeaturePoint]:
    """The skin's feature points at vertices ``v`` (enough for the mouth's frame)."""
    out = {}
    for name, base in hm08.FEATURE_POINTS.items():
        mesh, local = where(base)
        if mesh == "skin":
            out[name] = FeaturePoint(name, "skin", vec3(v[local]), vertex=local)
    return out


@functools.lru_cache(maxsize=1)
def load_default_face() -> FaceModel:
    """Build (once per process) and return the default head."""
    arrays = makehuman.asset()
    where = makehuman.Hm08Index(arrays, ("skin", "tongue"))
    v = arrays["skin_vertices"].astype(np.float64)
    faces = arrays["skin_faces"].astype(np.int64)
    eye_l, eye_r, centres = makehuman.eyes(arrays)
    groups = _groups(v, faces, where)
    # hm08's lips are 1-2.4 mm apart at rest: close them in the neutral mesh itself.
    frame = lips.mouth_frame(_points(v, where))
    v, _ = lips.close_neutral(v, faces, groups["inner_lip_upper"], groups["inner_lip_lower"], frame)
    ear = arrays["mask_ears"] > 128
    hair = makehuman.hair_weight(
        v, float(centres[:, 1].mean()), float(v[ear, 1].max()), float(v[ear, 2].mean())
    )
    brows = makehuman.brow_weight(v, centres)
    colors = makehuman.skin_colors(
        arrays,
        hair,
        brows,
        _mouth_depth(
            v, faces, groups["inner_lip_contour"], where(hm08.FEATURE_POINTS["floor.mid"])[1]
        ),
    )
    skin = MeshPart("skin", v, faces, colors, Material(roughness=0.6), groups)
    hair_part, hair_att = makehuman.hair_cap(skin, hair)
    meshes = {
        "skin": skin,
        "hair": hair_part,
        "upper_teeth": makehuman.teeth(True, arrays),
        "lower_teeth": makehuman.teeth(False, arrays),
        "tongue": makehuman.tongue(arrays),
        "eye_left": eye_l,
        "eye_right": eye_r,
    }
    fps: dict[str, FeaturePoint] = {}
    for name, base in hm08.FEATURE_POINTS.items():
        mesh, local = where(base)
        fps[name] = FeaturePoint(name, mesh, vec3(meshes[mesh].vertices[local]), vertex=local)
    pivot = vec3(np.asarray(hm08.JAW_PIVOT_DM) * 0.1)
    jaw = JawRotation(pivot, (1.0, 0.0, 0.0), math.radians(JAW_MAX_DEG), ("lower_teeth", "tongue"))
    curves = tuple(
        Curve(name, mesh, points, kind, zone, weight)
        for name, mesh, points, kind, zone, weight in hm08.CURVES
    )
    top = max(float(v[:, 1].max()), float(meshes["hair"].vertices[:, 1].max()))
    chin = fps["2.1"].position[1]
    height = 1.18 * (top - chin) + 0.02
    framing = Framing((0.0, 0.5 * (top + chin) - 0.012, 0.075), height)
    return FaceModel(
        name="makehuman",
        meshes=meshes,
        feature_points=fps,
        curves=curves,
        basis=_basis(fps, jaw),
        jaw=jaw,
        overlap=OVERLAP,
        parameters=PARAMETERS + EXTRA_PARAMETERS + EXPRESSIONS,
        framing=framing,
        notes=("MakeHuman hm08 head (CC0, face/data/MAKEHUMAN.md); lengths in metres",),
        rest=lips.closure_rest(fps, gap=0.0),
        offsets=_expression_offsets(arrays, where),
        rotations=_gaze(centres),
        attachments=(hair_att,),
    )
