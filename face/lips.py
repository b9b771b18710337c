"""Measuring and closing the lips: the mouth's frame, the inner-lip gap, the rest closure.

Every head, shipped or loaded, has the inner lip contour as two ordered vertex rows of its
skin (groups ``inner_lip_upper`` and ``inner_lip_lower``, each from the right corner 2.5 to
the left corner 2.4). From them:

- :func:`mouth_frame` gives the mouth's axes: x across the corners (toward 2.4), y up
  (toward the nose where there is one), z forward;
- :func:`aperture` is the vertical gap between the two rows along the mouth, measured in that
  frame, which is what "the lips are closed" means in the tests (at most 0.5 mm);
- :func:`close_neutral` edits a mesh whose neutral lips do not meet (hm08's are 1-2.4 mm
  apart; a scan's may be several millimetres open): each inner-row vertex moves half way to
  the other row, and the lips around follow with a falloff, so the neutral mesh the
  schema starts from is a closed mouth;
- :func:`closure_rest` makes the rest shifts that close a neutral mouth that is open (a
  scanned head's is often a few millimetres open) and press the lips by ``press`` metres, so
  that lip_opening 0 is a closed mouth: a bilabial closes even when the synthesis, smoothing
  across phones, leaves lip_opening a little above 0 at its centre.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra

from face.model import FaceModel, FeaturePoint, Vec3, vec3
from face.zones import edge_graph

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

LIP_PAIRS = (("2.2", "2.3"), ("2.6", "2.8"), ("2.7", "2.9"))
"""Upper and lower inner-lip points that face each other across the mouth."""
OUTER_PAIRS = (("8.1", "8.2"), ("8.5", "8.7"), ("8.6", "8.8"), ("8.10", "8.7"), ("8.9", "8.8"))
"""Outer-lip points that follow the inner ones half way when the rest closes the mouth."""
PRESS = 0.003
"""How far (metres) lip_opening 0 presses the lips into each other, as lips do on a
bilabial: on the default head they touch at lip_opening ~0.14 and are closed to within
0.5 mm up to ~0.16, since coarticulation rarely brings lip_opening to 0 at a bilabial's
centre (0.02-0.14 in the Cohen-Massaro trajectories here)."""
CLOSED = 0.0005
"""Lips are closed when their inner contours are at most this far apart (metres)."""
CENTRAL = 0.8
"""The aperture is measured over this central fraction of the mouth's width (the rows meet at
the corners anyway, and the last millimetres there are pure triangulation)."""


def mouth_frame(points: Mapping[str, FeaturePoint]) -> tuple[FloatArray, FloatArray]:
    """The mouth's origin (3,) and axes (3, 3) (rows x, y, z) from its feature points.

    x runs from the right corner 2.5 to the left corner 2.4; y is up, orthogonal to x: toward
    the nose tip 9.3 from the chin 2.1 when both exist, else the head's +y; z = x × y
    points forward (out of the face).
    """
    for name in ("2.4", "2.5"):
        if name not in points:
            raise ValueError(
                f"the mouth's frame needs the lip corners 2.4 and 2.5; {name} is missing"
            )
    left, right = np.asarray(points["2.4"].position), np.asarray(points["2.5"].position)
    x = left - right
    width = float(np.linalg.norm(x))
    if width <= 0:
        raise ValueError("lip corners 2.4 and 2.5 coincide")
    x /= width
    up = np.array([0.0, 1.0, 0.0])
    if "9.3" in points and "2.1" in points:
        up = np.asarray(points["9.3"].position) - np.asarray(points["2.1"].position)
    y = up - x * (up @ x)
    if np.linalg.norm(y) < 1e-9:
        raise ValueError("cannot tell up from the lip corners: they line up with the nose")
    y /= np.linalg.norm(y)
    return (left + right) / 2, np.stack([x, y, np.cross(x, y)])


def aperture(
    vertices: FloatArray, upper: IntArray, lower: IntArray, frame: tuple[FloatArray, FloatArray]
) -> FloatArray:
    """The vertical gap (k,) between the inner lip rows at each upper-row vertex (metres).

    ``vertices`` (n, 3) are the skin's, ``upper`` and ``lower`` the ordered rows; gaps are
    measured in the mouth ``frame`` (:func:`mouth_frame`): the lower row's height is
    interpolated at each upper vertex's sideways position. Negative means the lips press
    into each other. Only the upper vertices within the central :data:`CENTRAL` of the
    width are returned.
    """
    origin, axes = frame
    up = (vertices[np.asarray(upper)] - origin) @ axes.T
    lo = (vertices[np.asarray(lower)] - origin) @ axes.T
    order = np.argsort(lo[:, 0])
    lo_y = np.interp(up[:, 0], lo[order, 0], lo[order, 1])
    half = 0.5 * CENTRAL * (up[:, 0].max() - up[:, 0].min())
    centre = 0.5 * (up[:, 0].max() + up[:, 0].min())
    inside = np.abs(up[:, 0] - centre) <= half
    return np.asarray((up[:, 1] - lo_y)[inside])


def head_aperture(head: FaceModel, vertices: Mapping[str, FloatArray]) -> FloatArray:
    """:func:`aperture` of ``head`` for deformed ``vertices`` (``{mesh: (n, 3)}``)."""
    skin = head.meshes["skin"]
    return aperture(
        vertices["skin"],
        skin.groups["inner_lip_upper"],
        skin.groups["inner_lip_lower"],
        mouth_frame(head.feature_points),
    )


def mouth_width(head: FaceModel, vertices: Mapping[str, FloatArray]) -> float:
    """The mouth's width (metres): between the outer lip corners 8.3 and 8.4 (else 2.4, 2.5).

    Measured straight across, in the neutral mouth frame's x, as a front view shows it.
    """
    fp = head.feature_points
    a, b = ("8.3", "8.4") if "8.3" in fp and "8.4" in fp else ("2.4", "2.5")
    _, axes = mouth_frame(fp)
    pa, pb = fp[a], fp[b]
    if pa.vertex is None or pb.vertex is None:
        raise ValueError(f"mouth width needs feature points {a} and {b} on vertices")
    va, vb = vertices[pa.mesh][pa.vertex], vertices[pb.mesh][pb.vertex]
    return float(abs((va - vb) @ axes[0]))


def neutral_gap(points: Mapping[str, FeaturePoint]) -> float:
    """How far apart (metres) the inner lips are in the neutral mesh: the mean vertical gap of
    the facing pairs 2.2/2.3, 2.6/2.8, 2.7/2.9 that exist (0 if none)."""
    _, axes = mouth_frame(points)
    gaps = [
        float((np.asarray(points[u].position) - np.asarray(points[d].position)) @ axes[1])
        for u, d in LIP_PAIRS
        if u in points and d in points
    ]
    return float(np.mean(gaps)) if gaps else 0.0


def closure_rest(
    points: Mapping[str, FeaturePoint], gap: float | None = None, press: float = PRESS
) -> dict[str, Vec3]:
    """Rest shifts that close the neutral mouth and press the lips by ``press`` metres.

    Each facing pair of :data:`LIP_PAIRS` meets half way (upper down, lower up, along the
    mouth's y), closing its own measured gap, or ``gap`` metres when given (a head's stated
    neutral gap). The outer contour follows half as far, so the lips keep their shape
    instead of thinning.
    """
    if not (np.isfinite(press) and press >= 0) or (gap is not None and not np.isfinite(gap)):
        raise ValueError(f"gap must be finite and press >= 0, got gap={gap!r}, press={press!r}")
    _, axes = mouth_frame(points)
    y = axes[1]
    out: dict[str, Vec3] = {}
    steps = []
    for u, d in LIP_PAIRS:
        if u in points and d in points:
            own = float((np.asarray(points[u].position) - np.asarray(points[d].position)) @ y)
            step = 0.5 * ((own if gap is None else gap) + press)
            steps.append(step)
            out[u] = vec3(-step * y)
            out[d] = vec3(step * y)
    half = 0.5 * (float(np.mean(steps)) if steps else 0.5 * press)
    for u, d in OUTER_PAIRS:
        if u in points and u not in out:
            out[u] = vec3(-half * y)
        if d in points and d not in out:
            out[d] = vec3(half * y)
    return out


CLOSE_FALLOFF = 0.008
"""How far (metres, along the mesh) from the inner rows :func:`close_neutral`'s edit reaches."""


def close_neutral(
    vertices: FloatArray,
    faces: IntArray,
    upper: IntArray,
    lower: IntArray,
    frame: tuple[FloatArray, FloatArray],
    gap: float | None = None,
) -> tuple[FloatArray, float]:
    """Vertices (n, 3) with the inner lip rows brought together; also the largest gap closed.

    Each row vertex moves along the mouth's y by half the gap to the other row at its
    sideways position (or by half of ``gap`` metres, a head's stated neutral gap), the two
    rows meeting half way; a vertex within :data:`CLOSE_FALLOFF` of a row along the mesh
    takes its nearest row vertex's move, scaled by a smooth falloff (1 at the row, 0 at the
    reach). Rows that already meet or press are left alone.
    """
    v = np.asarray(vertices, dtype=np.float64)
    origin, axes = frame
    y = axes[1]
    rows = {}
    for mine, other, sign in ((upper, lower, -1.0), (lower, upper, 1.0)):
        me = (v[np.asarray(mine)] - origin) @ axes.T
        ot = (v[np.asarray(other)] - origin) @ axes.T
        order = np.argsort(ot[:, 0])
        other_y = np.interp(me[:, 0], ot[order, 0], ot[order, 1])
        own = sign * (other_y - me[:, 1])  # > 0 where the rows are apart
        half = 0.5 * (np.full(len(me), gap) if gap is not None else np.clip(own, 0.0, None))
        rows[sign] = (np.asarray(mine), sign * half)
    src = np.concatenate([rows[-1.0][0], rows[1.0][0]])
    step = np.concatenate([rows[-1.0][1], rows[1.0][1]])
    # Corners belong to both rows; they stay where they are.
    shared = np.isin(src, np.intersect1d(upper, lower))
    step[shared] = 0.0
    dist, _, sources = dijkstra(
        edge_graph(v, faces),
        directed=False,
        indices=src,
        limit=CLOSE_FALLOFF,
        min_only=True,
        return_predecessors=True,
    )
    near = np.flatnonzero(np.isfinite(dist))
    amount = np.zeros(len(v))
    pos = {int(s): k for k, s in enumerate(src)}
    first = np.array([pos[int(s)] for s in sources[near]])
    t = np.clip(dist[near] / CLOSE_FALLOFF, 0.0, 1.0)
    amount[near] = step[first] * (1.0 - t * t * (3.0 - 2.0 * t))
    out = v + amount[:, None] * y
    return out, float(2.0 * np.abs(step).max()) if len(step) else 0.0
