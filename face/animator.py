"""Parameters to mesh vertices: the animation schema precomputed as a linear map (paper §3).

For a head, everything that does not change per frame is computed once: each curve's
approximation points and spline matrix, its curve-print and influence zone, the weights, and
from them one matrix per mesh that maps the parameter vector to vertex offsets. A frame is
then ``V + A @ params`` per mesh, and the jaw's rigid rotation of the meshes it carries:

    V'(i) = R_p( sum_k c_k(i) ΔS_k(i) + V(i) )                            (eqs. 4, 5)
    c_k(i) = w_b,k(D_k(i)) · w_o(D_k(i)) / sum_l w_b,l(D_l(i))            (eq. 5)
    ΔS_k = B_k ΔP_k,  ΔP = sum_q params_q · basis_q                       (spline, basis)

This is eq. 5 as the paper prints it: the chosen weight functions w_b share a vertex out
among the curves whose zones hold it, and the sigmoid w_o of eq. 6 shapes each curve's
falloff. w_o is rescaled to exactly 1 at d = 0 and 0 at d = 1 (:func:`face.weights.w_overlap`):
then a vertex on a curve-print with no other zone moves by exactly its shift, and a vertex
leaving the last zone that holds it stops moving continuously instead of by a step of
w_o(1). Because w_o stays near 1 over most of the zone (for c2/c1 well above 1/2), two curves
that move together carry the skin between them along, instead of leaving a dip.

``blend="nearest"`` is the paper's §3.1 scheme instead: each vertex follows only the curve
whose print is nearest along the mesh, with falloff w_b (eq. 4). It is kept to show the
steps at the borders between zones that the overlap blend removes.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import csr_matrix
from scipy.spatial import cKDTree

from face import splines, weights, zones
from face.model import Head
from synthesis.types import PARAMETERS, Trajectory

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

BLENDS = ("overlap", "nearest")


class CurveRig:
    """One curve's precomputed pieces: approximation points, spline matrix and zone."""

    def __init__(
        self,
        name: str,
        points: tuple[str, ...],
        approx: FloatArray,
        basis: FloatArray,
        segment: IntArray,
        zone: zones.InfluenceZone,
    ) -> None:
        self.name = name
        self.points = points
        self.approx = approx  # (M, 3) approximation points
        self.basis = basis  # (M, m): approx = basis @ feature point positions
        self.segment = segment  # (M,): the feature-point segment each lies on
        self.zone = zone


class Animator:
    """Deforms a :class:`~face.model.Head` from articulatory parameters.

    ``deform(params)`` takes shape (4,) in :data:`synthesis.types.PARAMETERS` order (extra
    head parameters are then 0) or shape (len(head.parameters),), and returns
    ``{mesh name: vertices (n_i, 3)}``.
    """

    def __init__(self, head: Head, blend: str = "overlap") -> None:
        if blend not in BLENDS:
            raise ValueError(f"blend must be one of {BLENDS}, got {blend!r}")
        self.head = head
        self.blend = blend
        self.parameters = head.parameters
        self._fp_names = head.feature_point_names
        self._fp_index = {n: i for i, n in enumerate(self._fp_names)}
        self.rigs: dict[str, CurveRig] = {}
        # Per mesh: affected vertex indices (a,) and the maps (a*3, n_fp) and (a*3, n_params).
        self._point_maps: dict[str, tuple[IntArray, csr_matrix]] = {}
        self._param_maps: dict[str, tuple[IntArray, FloatArray]] = {}
        basis = head.basis_array()  # (q, f, 3)
        basis_fq = basis.transpose(1, 2, 0).reshape(len(self._fp_names), 3 * len(self.parameters))
        for mesh_name, mesh in head.meshes.items():
            curves = [c for c in head.curves if c.mesh == mesh_name]
            if not curves:
                continue
            idx, wmap = self._mesh_map(mesh.vertices, mesh.faces, curves)
            self._point_maps[mesh_name] = (idx, wmap)
            dense = np.asarray(wmap @ basis_fq).reshape(len(idx), 3, len(self.parameters))
            self._param_maps[mesh_name] = (idx, dense.reshape(len(idx) * 3, len(self.parameters)))
        self._jaw_index = self.parameters.index(head.jaw.parameter) if head.jaw else -1

    @property
    def zones(self) -> dict[str, zones.InfluenceZone]:
        """Each curve's influence zone, by curve name."""
        return {name: rig.zone for name, rig in self.rigs.items()}

    def _mesh_map(
        self, vertices: FloatArray, faces: IntArray, curves: list
    ) -> tuple[IntArray, csr_matrix]:
        graph = zones.edge_graph(vertices, faces)
        spacing = zones.MeshSpacing(vertices, faces)
        per_curve = []
        tree = cKDTree(vertices)
        for curve in curves:
            fps = [self.head.feature_points[p] for p in curve.points]
            pts = np.array([fp.position for fp in fps])
            anchors = np.array(
                [
                    fp.vertex if fp.vertex is not None else int(tree.query(fp.position)[1])
                    for fp in fps
                ]
            )
            approx, basis, segment = splines.approximation_points(pts, curve.kind, spacing)
            zone = zones.influence_zone(
                graph,
                vertices,
                approx,
                curve.zone_size,
                closed=curve.kind == "closed",
                segment=segment,
                anchors=anchors,
            )
            self.rigs[curve.name] = CurveRig(curve.name, curve.points, approx, basis, segment, zone)
            per_curve.append((curve, basis, zone))
        n = len(vertices)
        c1, c2 = self.head.overlap.c1, self.head.overlap.c2
        share_total = np.zeros(n)
        nearest = np.full(n, np.inf)
        for curve, _, zone in per_curve:
            share_total[zone.vertices] += weights.WEIGHTS[curve.weight](zone.distance)
            nearest[zone.vertices] = np.minimum(nearest[zone.vertices], zone.distance)
        rows: list[IntArray] = []
        cols: list[IntArray] = []
        vals: list[FloatArray] = []
        claimed = np.zeros(n, dtype=bool)
        for curve, basis, zone in per_curve:
            v, d = zone.vertices, zone.distance
            wb = weights.WEIGHTS[curve.weight](d)
            if self.blend == "overlap":
                total = share_total[v]
                share = np.divide(wb, total, out=np.zeros_like(d), where=total > 0)
                coef = share * weights.w_overlap(d, c1, c2)
            else:
                mine = (d <= nearest[v]) & ~claimed[v]
                claimed[v[mine]] = True
                coef = np.where(mine, wb, 0.0)
            fp_cols = np.array([self._fp_index[p] for p in curve.points])
            rows_b = np.asarray(zone.attach @ basis)  # (z, m): feature-point weights per vertex
            rows.append(np.repeat(v, len(fp_cols)))
            cols.append(np.tile(fp_cols, len(v)))
            vals.append((rows_b * coef[:, None]).ravel())
        r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
        keep = w != 0
        affected = np.unique(r[keep])
        local = np.searchsorted(affected, r[keep])
        wmap = csr_matrix((w[keep], (local, c[keep])), shape=(len(affected), len(self._fp_names)))
        return affected.astype(np.int64), wmap

    def full_params(self, params: ArrayLike) -> FloatArray:
        """``params`` as shape (len(parameters),): a (4,) vector is padded with zeros."""
        p = np.asarray(params, dtype=np.float64)
        n = len(self.parameters)
        if p.shape == (len(PARAMETERS),) and n > len(PARAMETERS):
            p = np.concatenate([p, np.zeros(n - len(PARAMETERS))])
        if p.shape != (n,):
            raise ValueError(
                f"params must have shape ({len(PARAMETERS)},) in order {PARAMETERS} or ({n},) "
                f"in order {self.parameters}, got {p.shape}"
            )
        if not np.all(np.isfinite(p)):
            raise ValueError(f"params must be finite, got {p}")
        return p

    def params_from_trajectory(self, trajectory: Trajectory, times: ArrayLike) -> FloatArray:
        """Parameter vectors (m, len(parameters)) of ``trajectory`` at ``times`` (m,).

        Columns are matched by name. A head parameter the trajectory lacks is held at 0
        (neutral) and logged; a trajectory with none of them is an error.
        """
        t = np.atleast_1d(np.asarray(times, dtype=np.float64))
        present = [n for n in self.parameters if n in trajectory.names]
        if not present:
            raise ValueError(
                f"trajectory has none of the head's parameters {self.parameters}; its columns are "
                f"{trajectory.names}"
            )
        missing = [n for n in self.parameters[: len(PARAMETERS)] if n not in trajectory.names]
        if missing:
            log.warning("trajectory lacks %s; holding them at 0 (neutral)", ", ".join(missing))
        values = trajectory.select(present).at(t).reshape(len(t), len(present))
        out = np.zeros((len(t), len(self.parameters)))
        for j, name in enumerate(present):
            out[:, self.parameters.index(name)] = values[:, j]
        return out

    def deform(self, params: ArrayLike) -> dict[str, FloatArray]:
        """Vertices of every mesh for ``params``: ``{name: (n_i, 3)}``.

        Meshes nothing moves come back as their (read-only) neutral arrays.
        """
        p = self.full_params(params)
        out: dict[str, FloatArray] = {}
        for name, mesh in self.head.meshes.items():
            v = mesh.vertices
            if name in self._param_maps:
                idx, amap = self._param_maps[name]
                v = v.copy()
                v[idx] += (amap @ p).reshape(-1, 3)
            out[name] = v
        return self._rotate(out, p)

    def deform_feature_points(self, shifts: Mapping[str, ArrayLike]) -> dict[str, FloatArray]:
        """Vertices with the named feature points moved by ``shifts`` (metres), no jaw rotation.

        This is the schema itself, below the parameter basis: ``{feature point: (3,)}``.
        """
        dp = np.zeros((len(self._fp_names), 3))
        for name, shift in shifts.items():
            if name not in self._fp_index:
                raise ValueError(
                    f"unknown feature point {name!r}; the head has {sorted(self._fp_index)}"
                )
            arr = np.asarray(shift, dtype=np.float64)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise ValueError(f"shift of {name!r} must be 3 finite numbers, got {shift!r}")
            dp[self._fp_index[name]] = arr
        out: dict[str, FloatArray] = {}
        for name, mesh in self.head.meshes.items():
            v = mesh.vertices
            if name in self._point_maps:
                idx, wmap = self._point_maps[name]
                v = v.copy()
                v[idx] += np.asarray(wmap @ dp)
            out[name] = v
        return out

    def feature_point_shifts(self, params: ArrayLike) -> dict[str, FloatArray]:
        """The displacement (3,) of every feature point for ``params`` (before the jaw)."""
        p = self.full_params(params)
        shifts = np.tensordot(p, self.head.basis_array(), axes=1)
        return {n: shifts[i] for i, n in enumerate(self._fp_names)}

    def _rotate(self, verts: dict[str, FloatArray], p: FloatArray) -> dict[str, FloatArray]:
        jaw = self.head.jaw
        if jaw is None or p[self._jaw_index] == 0.0:
            return verts
        for name in jaw.meshes:
            verts[name] = jaw.rotate(verts[name], float(p[self._jaw_index]))
        return verts
