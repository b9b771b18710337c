"""A test mesh in MediaPipe's 468-landmark face topology, built here (no MediaPipe file is
shipped): landmark i sits on the default head's skin at the hm08 vertex that
``data/mediapipe_on_hm08.json`` gives for it (see ``data/derive_mediapipe_on_hm08.py``).

Like a scanned or tracked face: the faces join landmarks whose regions on hm08 meet (the
dual of the landmarks' nearest-region partition of hm08's skin along its edges, the inside
of the mouth left out), the mouth is closed by a strip of triangles joining the lips, and
the neutral mouth is open by ``gap`` metres (the lower lip moved down, as on the scan the
issue describes).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import trimesh
from scipy.sparse.csgraph import dijkstra

from face import makehuman, mediapipe
from face.zones import edge_graph

REACH = 0.02
"""hm08 vertices farther than this (metres) from every landmark join no face."""

TABLE = Path(__file__).resolve().parent / "data" / "mediapipe_on_hm08.json"


def mediapipe_mesh(gap: float = 0.0058) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (468, 3) in metres and faces (m, 3) of the test mesh."""
    arrays = makehuman.asset()
    where = {int(b): i for i, b in enumerate(arrays["skin_index"])}
    table = json.loads(TABLE.read_text())["hm08_vertex"]
    v = arrays["skin_vertices"].astype(np.float64)[[where[b] for b in table]]
    lower = list(mediapipe.INNER_LOWER[1:-1]) + list(mediapipe.OUTER_LOWER[1:-1]) + [15, 16]
    corners = v[list(mediapipe.INNER_LOWER[:: len(mediapipe.INNER_LOWER) - 1]), 0]
    half = 0.5 * abs(corners[1] - corners[0])
    taper = np.clip(1.0 - (np.abs(v[lower, 0]) / half) ** 2, 0.0, 1.0)
    v[lower, 1] -= gap * taper
    tri = _dual_faces(arrays, [where[b] for b in table])
    return v, tri.astype(np.int64)


def _strip(up: tuple[int, ...], lo: tuple[int, ...]) -> list[tuple[int, int, int]]:
    """Triangles zipping two rows that share their end vertices (a + b - 4 of them)."""
    a, b = len(up), len(lo)
    out = [(up[0], lo[1], up[1])]
    i = j = 1
    while (i, j) != (a - 2, b - 2):
        if j == b - 2 or (i < a - 2 and i * (b - 2) <= j * (a - 2)):
            out.append((up[i], lo[j], up[i + 1]))
            i += 1
        else:
            out.append((up[i], lo[j], lo[j + 1]))
            j += 1
    out.append((up[a - 2], lo[b - 2], up[a - 1]))
    return out


def _dual_faces(arrays: dict, sources: list[int]) -> np.ndarray:
    sv = arrays["skin_vertices"].astype(np.float64)
    sf = arrays["skin_faces"].astype(np.int64)
    inside = arrays["mask_inside_mouth"] > 64
    keep = ~inside[sf].any(axis=1)
    graph = edge_graph(sv, sf[keep])
    dist, _, src = dijkstra(
        graph, directed=False, indices=sources, min_only=True, return_predecessors=True
    )
    label = np.full(len(sv), -1)
    pos = {s: k for k, s in enumerate(sources)}
    ok = np.isfinite(dist) & (dist < REACH) & ~inside
    label[ok] = [pos[int(s)] for s in src[ok]]
    lab = label[sf]
    distinct = (lab >= 0).all(axis=1) & (lab[:, 0] != lab[:, 1]) & (lab[:, 1] != lab[:, 2])
    distinct &= lab[:, 0] != lab[:, 2]
    seen: set[tuple[int, ...]] = set()
    faces = []
    for t in lab[distinct]:
        key = tuple(sorted(int(x) for x in t))
        if key not in seen:
            seen.add(key)
            faces.append(t)
    # Across the mouth only the strip joins the lips (the dual may add a triangle there).
    loop = set(mediapipe.INNER_UPPER) | set(mediapipe.INNER_LOWER)
    up, lo = set(mediapipe.INNER_UPPER[1:-1]), set(mediapipe.INNER_LOWER[1:-1])
    faces = [
        t
        for t in faces
        if not (set(t.tolist()) <= loop or (set(t.tolist()) & up and set(t.tolist()) & lo))
    ]
    faces += _strip(mediapipe.INNER_UPPER, mediapipe.INNER_LOWER)
    return np.asarray(faces)


def write_obj(path: Path, gap: float = 0.0058, scale: float = 1.0) -> Path:
    """The test mesh as an OBJ file (lengths times ``scale``: 100 for centimetres)."""
    v, f = mediapipe_mesh(gap)
    trimesh.Trimesh(v * scale, f, process=False).export(str(path))
    return path
