"""The mouth of any head: its inner-lip contours, the open-mouth cut, a default cavity and
teeth, and the jaw's share of the lips (for heads loaded from files and the default head).

Scanned and tracked meshes usually close the mouth with faces that join the lips, show
nothing behind the lips, and have no jaw data. This module makes such a head speak:

- :func:`inner_contours` finds the two inner-lip rows (upper, lower; each from the right
  corner 2.5 to the left corner 2.4) as shortest paths along the mesh through the head's own
  inner-lip feature points, unless the feature file lists them;
- :func:`cut_between` removes exactly the faces lying between the two rows (a triangle strip
  between two rows of a and b vertices that share their corners has a + b - 4 faces; a count
  that differs is worth a warning);
- :func:`default_cavity` and :func:`default_teeth` put a dark mouth bag behind the lips and
  the project's teeth behind it, scaled to the mouth, for heads that have neither;
- :func:`jaw_basis` gives the feature points' displacement for jaw_rotation from the hinge.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from face import parts
from face.model import Attachment, FeaturePoint, Material, MeshPart, Rotation, Vec3, vec3
from face.zones import edge_graph, mesh_edges

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

UPPER_ROUTE = ("2.5", "2.7", "2.2", "2.6", "2.4")
LOWER_ROUTE = ("2.5", "2.9", "2.3", "2.8", "2.4")
"""The inner-lip feature points each row passes, from the right corner to the left one."""

JAW_SHARE: dict[str, float] = {
    # How much of the jaw's rigid turn each feature point follows. The lips ride on it by the
    # same share, both of them, so the jaw alone moves the closed mouth down without parting
    # the lips (the aperture is lip_opening's); the skin between lips and chin stretches. A
    # third keeps the upper teeth in view on an open vowel (the upper lip, tied to the
    # maxilla, hardly follows a real jaw).
    **{p: 1.0 for p in ("2.1", "2.10", "2.11", "2.12", "2.13", "2.14")},
    **{p: 1.0 for p in ("floor.left", "floor.mid", "floor.right")},
    **{p: 0.35 for p in ("2.2", "2.3", "2.6", "2.7", "2.8", "2.9", "8.1", "8.2")},
    **{p: 0.35 for p in ("8.5", "8.6", "8.7", "8.8", "8.9", "8.10")},
    **{p: 0.3 for p in ("2.4", "2.5", "8.3", "8.4")},
    "5.1": 0.3,
    "5.2": 0.3,
}


def jaw_basis(points: Mapping[str, FeaturePoint], jaw: Rotation) -> dict[str, Vec3]:
    """Displacements of the feature points at jaw_rotation 1: their :data:`JAW_SHARE` of the
    hinge's rigid turn (points the table does not name stay)."""
    out = {}
    for name, share in JAW_SHARE.items():
        if name in points:
            p = np.asarray(points[name].position)[None]
            out[name] = vec3((jaw.rotate(p, 1.0) - p)[0] * share)
    return out


def _path(graph: csr_matrix, route: list[int]) -> list[int]:
    out = [route[0]]
    for a, b in itertools.pairwise(route):
        _, pred = dijkstra(graph, directed=False, indices=a, return_predecessors=True)
        if pred[b] < 0 and a != b:
            raise ValueError(f"vertices {a} and {b} are not joined by the mesh")
        step = [b]
        while step[-1] != a:
            step.append(int(pred[step[-1]]))
        out += step[::-1][1:]
    return out


def lip_line_height(vertices: FloatArray, points: Mapping[str, FeaturePoint]) -> FloatArray:
    """Each vertex's height (n,) above the lip line, in the mouth's frame (metres).

    The line runs corner 2.5, the midpoints of the facing pairs (2.7, 2.9), (2.2, 2.3),
    (2.6, 2.8), corner 2.4; heights are measured along the mouth's y at each vertex's x.
    """
    from face.lips import mouth_frame

    origin, axes = mouth_frame(points)
    p = {k: np.asarray(points[k].position) for k in (*UPPER_ROUTE, *LOWER_ROUTE)}
    line = np.array(
        [
            p["2.5"],
            (p["2.7"] + p["2.9"]) / 2,
            (p["2.2"] + p["2.3"]) / 2,
            (p["2.6"] + p["2.8"]) / 2,
            p["2.4"],
        ]
    )
    lx, ly = ((line - origin) @ axes[0]), ((line - origin) @ axes[1])
    order = np.argsort(lx)
    vx = (vertices - origin) @ axes[0]
    vy = (vertices - origin) @ axes[1]
    return np.asarray(vy - np.interp(vx, lx[order], ly[order]))


def inner_contours(part: MeshPart, points: Mapping[str, FeaturePoint]) -> tuple[IntArray, IntArray]:
    """The upper and lower inner-lip rows (vertex indices, right corner to left corner).

    Each is the shortest path along the mesh's edges through the feature points of
    :data:`UPPER_ROUTE` / :data:`LOWER_ROUTE`, kept to its own side of the lip line (on a
    mesh whose mouth is closed by faces, a path along the other lip is often as short), and
    the lower one off the upper row but for the corners. ``ValueError`` names a missing
    feature point.
    """
    need = set(UPPER_ROUTE) | set(LOWER_ROUTE)
    missing = sorted(p for p in need if p not in points or points[p].vertex is None)
    if missing:
        raise ValueError(
            f"the inner lip contours need feature points {sorted(need)} on mesh vertices; "
            f"missing {missing}"
        )
    height = lip_line_height(part.vertices, points)
    graph = edge_graph(part.vertices, part.faces).tocsr()
    rows: list[IntArray] = []
    for route, wrong in ((UPPER_ROUTE, height < 0), (LOWER_ROUTE, height > 0)):
        ends = [int(points[p].vertex) for p in route]  # type: ignore[arg-type]
        bad = wrong.copy()
        bad[ends] = False
        if rows:  # the lower row may not reuse the upper one's vertices
            bad[rows[0][1:-1]] = True
        keep = ~bad
        g = graph.multiply(keep[:, None]).multiply(keep[None, :]).tocsr()
        g.eliminate_zeros()  # a stored zero would still be an edge to dijkstra
        rows.append(np.asarray(_path(g, ends), dtype=np.int64))
    return rows[0], rows[1]


def cut_between(part: MeshPart, upper: IntArray, lower: IntArray) -> tuple[MeshPart, int, int]:
    """Remove the faces between the two inner-lip rows; returns (mesh, faces cut, expected).

    The rows bound a closed loop (they share the corners). Faces are grouped into pieces that
    do not cross the loop's edges; the pieces touching the loop on its inside are those whose
    faces have a corner on each row (beyond the corners themselves) or lie wholly on the loop.
    ``expected`` is a + b - 4 for rows of a and b vertices: a strip of triangles between them
    with no vertex inside.
    """
    f = part.faces
    loop = np.concatenate([upper, lower[::-1][1:-1]])
    on_loop = np.zeros(part.n_vertices, dtype=bool)
    on_loop[loop] = True
    loop_edges = {frozenset((int(a), int(b))) for a, b in zip(loop, np.roll(loop, -1), strict=True)}
    # Face adjacency across edges that are not loop edges.
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    face_of = np.tile(np.arange(len(f)), 3)
    key = np.sort(e, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    ks, fs = key[order], face_of[order]
    same = np.all(ks[1:] == ks[:-1], axis=1)
    pairs = [
        (int(fs[i]), int(fs[i + 1]))
        for i in np.flatnonzero(same)
        if frozenset((int(ks[i, 0]), int(ks[i, 1]))) not in loop_edges
    ]
    n = len(f)
    if pairs:
        a, b = np.array(pairs).T
        adj = csr_matrix((np.ones(len(a)), (a, b)), shape=(n, n))
    else:
        adj = csr_matrix((n, n))
    _, label = connected_components(adj, directed=False)
    up = np.zeros(part.n_vertices, dtype=bool)
    lo = np.zeros(part.n_vertices, dtype=bool)
    up[upper[1:-1]] = True
    lo[lower[1:-1]] = True
    spans = (up[f].any(axis=1) & lo[f].any(axis=1)) | on_loop[f].all(axis=1)
    inside = np.isin(label, np.unique(label[spans])) if spans.any() else np.zeros(n, dtype=bool)
    # A piece that holds most of the mesh is the outside, whatever touches the loop.
    sizes = np.bincount(label)
    inside &= sizes[label] < 0.25 * n
    kept = f[~inside]
    out = MeshPart(part.name, part.vertices, kept, part.colors, part.material, dict(part.groups))
    return out, int(inside.sum()), int(len(upper) + len(lower) - 4)


CAVITY = (0.10, 0.03, 0.035, 1.0)
CAVITY_RINGS = 7


def default_cavity(
    skin: MeshPart, upper: IntArray, lower: IntArray, frame: tuple[FloatArray, FloatArray]
) -> tuple[MeshPart, Attachment]:
    """A dark bag behind the lips whose rim is the inner lip contour, attached to the skin.

    Ring 0 is the contour itself (it follows the lips exactly, so no background shows at the
    edge of the opening); each further ring shrinks toward the mouth's centre line and goes
    back, following the lips less, to a closed end ``0.7 x`` the mouth's width deep.
    """
    origin, axes = frame
    loop = np.concatenate([upper, lower[::-1][1:-1]])
    rim = skin.vertices[loop]
    width = float(np.linalg.norm(skin.vertices[upper[-1]] - skin.vertices[upper[0]]))
    centre = rim.mean(axis=0)
    m = len(loop)
    rel = (rim - centre) @ axes.T  # the rim in the mouth's frame
    side = np.concatenate([np.ones(len(upper)), -np.ones(len(lower) - 2)])
    side[[0, len(upper) - 1]] = 0.0  # the corners
    narrow = np.clip(1.0 - (2.0 * rel[:, 0] / width) ** 2, 0.0, 1.0)
    rings = []
    follow = []
    for k in range(CAVITY_RINGS):
        s = k / (CAVITY_RINGS - 1)
        # Straight back from the lips, opening up and down (to hold a wide-open mouth) and
        # narrowing sideways, so no ring comes out through the cheeks.
        bulge = 0.45 * width * np.sin(np.pi * min(1.0, 1.3 * s)) ** 0.8 * narrow
        depth = 0.0 if k == 0 else 0.08 * width + 0.62 * width * s
        local = np.column_stack(
            [rel[:, 0] * (1.0 - 0.35 * s), rel[:, 1] + side * bulge, rel[:, 2] - depth]
        )
        rings.append(centre + local @ axes)
        follow.append(np.full(m, (1.0 - s) ** 2))
    v = np.concatenate([*rings, (centre - axes[2] * 0.75 * width)[None]])
    faces = []
    for k in range(CAVITY_RINGS - 1):
        for j in range(m):
            a, b = k * m + j, k * m + (j + 1) % m
            faces += [(a, a + m, b), (b, a + m, b + m)]
    tip = len(v) - 1
    last = (CAVITY_RINGS - 1) * m
    faces += [(last + j, tip, last + (j + 1) % m) for j in range(m)]
    depth = np.clip((origin @ axes[2] - v @ axes[2]) / (0.3 * width), 0.0, 1.0)
    colors = np.tile(np.asarray(CAVITY, dtype=np.float32), (len(v), 1))
    colors[:, :3] *= (1.0 - 0.7 * depth[:, None]).astype(np.float32)
    part = MeshPart(
        "mouth_cavity",
        v,
        np.asarray(faces, dtype=np.int64),
        colors,
        Material(roughness=0.95, double_sided=True),
    )
    rows = np.repeat(np.arange(CAVITY_RINGS * m), 1)
    cols = np.tile(loop, CAVITY_RINGS)
    w = csr_matrix((np.concatenate(follow), (rows, cols)), shape=(len(v), skin.n_vertices))
    return part, Attachment("mouth_cavity", "skin", w)


REFERENCE_MOUTH = 0.0488
"""The default head's mouth width (metres, corner to corner of the inner contour)."""


def default_teeth(
    skin: MeshPart, upper: IntArray, lower: IntArray, frame: tuple[FloatArray, FloatArray]
) -> tuple[MeshPart, MeshPart]:
    """The project's teeth (:func:`face.parts.teeth`) set behind the lips, scaled to the mouth.

    The upper incisors' edge sits 3 mm (scaled) below the midline of the inner contour and
    their front 5 mm behind it, as on the default head.
    """
    origin, axes = frame
    width = float(np.linalg.norm(skin.vertices[upper[-1]] - skin.vertices[upper[0]]))
    scale = width / REFERENCE_MOUTH
    mid_up = skin.vertices[upper[len(upper) // 2]]
    mid_lo = skin.vertices[lower[len(lower) // 2]]
    lip = ((mid_up + mid_lo) / 2 - origin) @ axes.T  # the lip line's middle, mouth frame
    out = []
    for is_upper in (True, False):
        pv, pf, pc = parts.teeth(is_upper)
        local = np.column_stack(
            [
                pv[:, 0] * 0.0117 * scale,
                lip[1] + (-0.003 + (pv[:, 1] - parts.UPPER_EDGE_Y) * 0.011) * scale,
                lip[2] + (-0.005 + (pv[:, 2] - parts.UPPER_TEETH_Z) * 0.012) * scale,
            ]
        )
        v = origin + local @ axes
        name = "upper_teeth" if is_upper else "lower_teeth"
        out.append(MeshPart(name, v, pf, pc.astype(np.float32), Material(roughness=0.35)))
    return out[0], out[1]


def mesh_scale(part: MeshPart) -> float:
    """The mean edge length of a mesh (its resolution)."""
    e = mesh_edges(part.faces)
    return float(np.mean(np.linalg.norm(part.vertices[e[:, 0]] - part.vertices[e[:, 1]], axis=1)))
