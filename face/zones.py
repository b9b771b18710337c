"""Curve-prints and influence zones over a mesh's edges (paper §3.1, eqs. 1 and 2).

The curve-print of a curve is the set of vertices nearest its approximation points (eq. 1).
The influence zone grows from the curve-print along the mesh edges (a multi-source Dijkstra
search), so it follows the surface: it cannot jump a gap the mesh does not bridge, such as the
mouth between the upper and lower lip. Each zone vertex gets D(i), its distance along the
surface to the curve-print, normalized by the zone size (eq. 2, measured along the mesh
rather than through space), and the approximation point it was reached from, whose shift it
takes (ΔS(j) in eq. 4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix, csr_matrix, diags
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def mesh_edges(faces: IntArray) -> IntArray:
    """Unique undirected edges (e, 2) of triangles ``faces`` (m, 3), each with i < j."""
    f = np.asarray(faces, dtype=np.int64)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e.sort(axis=1)
    return np.unique(e, axis=0)


def edge_graph(vertices: FloatArray, faces: IntArray) -> csr_matrix:
    """Symmetric sparse (n, n) matrix of edge lengths."""
    e = mesh_edges(faces)
    w = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    n = len(vertices)
    g = coo_matrix(
        (
            np.concatenate([w, w]),
            (np.concatenate([e[:, 0], e[:, 1]]), np.concatenate([e[:, 1], e[:, 0]])),
        ),
        shape=(n, n),
    )
    return g.tocsr()


class MeshSpacing:
    """Local mesh density: the mean length of the edges at the vertices nearest a point."""

    def __init__(self, vertices: FloatArray, faces: IntArray) -> None:
        e = mesh_edges(faces)
        length = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
        n = len(vertices)
        total = np.bincount(e.ravel(), weights=np.repeat(length, 2), minlength=n)
        count = np.bincount(e.ravel(), minlength=n)
        self._tree = cKDTree(vertices)
        used = count > 0
        self._edge = np.where(used, total / np.maximum(count, 1), np.inf)
        self._edge[~used] = np.max(self._edge[used]) if used.any() else 1.0

    def __call__(self, points: FloatArray) -> FloatArray:
        """Local edge length (k,) at ``points`` (k, 3): the largest of the 3 nearest vertices'."""
        k = min(3, len(self._edge))
        _, idx = self._tree.query(np.atleast_2d(points), k=k)
        idx = np.asarray(idx).reshape(len(np.atleast_2d(points)), -1)
        return np.asarray(self._edge[idx].max(axis=1))


def curve_print(
    vertices: FloatArray,
    approx_points: FloatArray,
    graph: csr_matrix | None = None,
    segment: IntArray | None = None,
    anchors: IntArray | None = None,
) -> IntArray:
    """Eq. 1: the index (M,) of the vertex nearest each approximation point (M, 3).

    With ``graph``, ``segment`` (M,) and ``anchors`` (the vertex of each feature point, (m,)),
    the points of segment s may print only onto vertices that lie between its two feature
    points along the mesh: those whose path through them is at most ``BETWEEN`` times the
    mesh distance between the two. Where the lips touch, the upper and lower contours lie on
    top of each other; this keeps a point of the upper lip's contour from printing onto the
    lower lip, since a path over the lower lip has to go round the mouth corner.
    """
    if graph is None or segment is None or anchors is None:
        _, idx = cKDTree(vertices).query(approx_points)
        return np.asarray(idx, dtype=np.int64)
    out = np.empty(len(approx_points), dtype=np.int64)
    m = len(anchors)
    for s in np.unique(segment):
        mine = np.flatnonzero(segment == s)
        a, b = int(anchors[s]), int(anchors[(s + 1) % m]) if m > 1 else int(anchors[0])
        if a == b:
            cand = np.array([a])
        else:
            da, db = dijkstra(graph, directed=False, indices=[a, b])
            cand = np.flatnonzero(da + db <= BETWEEN * da[b] + 1e-12)
        _, k = cKDTree(vertices[cand]).query(approx_points[mine])
        out[mine] = cand[np.asarray(k)]
    return out


BETWEEN = 1.25
"""How much longer than the feature points' own distance a path through a print may be."""


@dataclass(frozen=True, eq=False)
class InfluenceZone:
    """A curve's influence zone on one mesh.

    ``vertices`` (z,) the vertices in the zone; ``distance`` (z,) their normalized D(i) in
    [0, 1]; ``attach`` a sparse (z, M) matrix whose row i says which point of the curve
    vertex i follows, as weights over the M approximation points (each row sums to 1), so
    its shift is ``attach[i] @ ΔS``. ``prints`` (M,) is the curve-print vertex of every
    approximation point (eq. 1) and ``chain`` (c,) the print joined into a vertex path
    along the mesh.
    """

    vertices: IntArray
    distance: FloatArray
    attach: csr_matrix
    prints: IntArray
    chain: IntArray


def print_chain(
    graph: csr_matrix, vertices: FloatArray, prints: IntArray, closed: bool
) -> tuple[IntArray, IntArray, IntArray, FloatArray]:
    """Join consecutive curve-print vertices by shortest mesh paths.

    Approximation points are no denser than the mesh, so consecutive print vertices can be an
    edge or two apart; the vertices between them belong to the print too (so D is 0 all along
    the curve, and no vertex on it is skipped). Returns ``(chain, j, j_next, frac)``: chain
    vertices (c,) and where each sits between approximation points ``j`` and ``j_next``.
    """
    m = len(prints)
    chain: list[int] = []
    js: list[int] = []
    jn: list[int] = []
    fr: list[float] = []
    pairs = m if closed and m > 2 else m - 1
    seen: dict[int, int] = {}

    def add(v: int, j: int, k: int, f: float) -> None:
        if v in seen:
            return
        seen[v] = len(chain)
        chain.append(v)
        js.append(j)
        jn.append(k)
        fr.append(f)

    for j in range(m):
        add(int(prints[j]), j, j, 0.0)
    for j in range(pairs):
        a, b = int(prints[j]), int(prints[(j + 1) % m])
        if a == b:
            continue
        reach = 4.0 * float(np.linalg.norm(vertices[a] - vertices[b])) + 1e-12
        dist, pred = dijkstra(
            graph, directed=False, indices=a, limit=reach, return_predecessors=True
        )
        if not np.isfinite(dist[b]):
            continue  # the print points lie on separate pieces of mesh: leave them unjoined
        path = [b]
        while path[-1] != a:
            path.append(int(pred[path[-1]]))
        path.reverse()
        total = dist[b]
        for v in path[1:-1]:
            add(v, j, (j + 1) % m, float(dist[v] / total))
    return (
        np.asarray(chain, dtype=np.int64),
        np.asarray(js, dtype=np.int64),
        np.asarray(jn, dtype=np.int64),
        np.asarray(fr),
    )


REACH = 1.0
"""Propagation runs to REACH zone sizes."""
SMOOTHING_ROUNDS = 16
"""Rounds of neighbour averaging applied to the attachments (about three edges' reach)."""


def _smooth_rows(
    graph: csr_matrix, nodes: IntArray, rows: csr_matrix, pinned: NDArray[np.bool_], rounds: int
) -> csr_matrix:
    """Jacobi averaging of sparse ``rows`` over the edges among ``nodes``, ``pinned`` ones fixed."""
    sub = graph[nodes][:, nodes]
    adj = (sub > 0).astype(np.float64)
    deg = np.asarray(adj.sum(axis=1)).ravel()
    avg = diags(1.0 / np.maximum(deg, 1.0)) @ adj
    keep = diags(pinned.astype(np.float64))
    move = diags((~pinned).astype(np.float64))
    out = rows
    for _ in range(rounds):
        out = keep @ rows + move @ (0.5 * out + 0.5 * (avg @ out))
        out.eliminate_zeros()
    return out.tocsr()


def influence_zone(
    graph: csr_matrix,
    vertices: FloatArray,
    approx_points: FloatArray,
    zone_size: float,
    closed: bool = False,
    segment: IntArray | None = None,
    anchors: IntArray | None = None,
) -> InfluenceZone:
    """The influence zone of the curve through ``approx_points`` (M, 3) on a mesh.

    Propagation from the curve-print (eq. 1, joined into a chain by :func:`print_chain`)
    over the mesh edges gives each vertex its distance D(i) along the surface (eq. 2) and
    the point of the curve it is reached from; it can only cross what the mesh connects, so
    it never jumps the mouth. The zone is the vertices with D <= zone size. The point each
    vertex follows is then averaged over its neighbours a few times (the print keeps its
    own), because the border between vertices reached from different parts of the curve
    zigzags with the triangulation and would crease the skin where the shift varies along
    the curve.
    """
    if not zone_size > 0:
        raise ValueError(f"zone_size must be positive, got {zone_size}")
    prints = curve_print(vertices, approx_points, graph, segment, anchors)
    chain, js, jn, fr = print_chain(graph, vertices, prints, closed)
    limit = REACH * zone_size
    dist, _, sources = dijkstra(
        graph,
        directed=False,
        indices=chain,
        limit=limit * (1 + 1e-9),
        min_only=True,
        return_predecessors=True,
    )
    idx = np.flatnonzero(np.isfinite(dist) & (dist <= limit * (1 + 1e-12))).astype(np.int64)
    pos = np.full(len(vertices), -1, dtype=np.int64)
    pos[chain] = np.arange(len(chain))
    k = pos[sources[idx]]
    m = len(approx_points)
    z = len(idx)
    r = np.concatenate([np.arange(z), np.arange(z)])
    c = np.concatenate([js[k], jn[k]])
    w = np.concatenate([1.0 - fr[k], fr[k]])
    rows = csr_matrix((w, (r, c)), shape=(z, m))
    rows.sum_duplicates()
    on_chain = np.zeros(len(vertices), dtype=bool)
    on_chain[chain] = True
    attach = _smooth_rows(graph, idx, rows, on_chain[idx], SMOOTHING_ROUNDS)
    return InfluenceZone(idx, np.minimum(dist[idx] / zone_size, 1.0), attach, prints, chain)
