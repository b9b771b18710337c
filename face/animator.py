"""Parameters to mesh vertices: the animation schema precomputed as a linear map (paper §3).

For a head, everything that does not change per frame is computed once: each curve's
approximation points and spline matrix, its curve-print and influence zone, the weights, and
from them one matrix per mesh that maps the parameter vector to vertex offsets. A frame is
then ``V + A @ params`` per mesh, and the jaw's rigid rotation of the meshes it carries:

    V'(i) = R_p( sum_k c_k(i) ΔS_k(i) + V(i) )                            (eqs. 4, 5)
    c_k(i) = w_b,k(D_k(i)) / sum_l w_b,l(D_l(i)) · max_l w_o(D_l(i))      (blend="overlap")
    c_k(i) = w_b,k(D_k(i)) · w_o(D_k(i)) / sum_l w_b,l(D_l(i))            (eq. 5, blend="eq5")
    ΔS_k = B_k ΔP_k,  ΔP = sum_q params_q · basis_q                       (spline, basis)

The chosen weight functions w_b share a vertex out among the curves whose zones hold it,
and the sigmoid w_o of eq. 6 shapes the falloff. w_o is rescaled to exactly 1 at d = 0 and
0 at d = 1 (:func:`face.weights.w_overlap`): a vertex leaving the last zone that holds it
stops moving continuously instead of by a step of w_o(1). Eq. 5 as the paper prints it
applies each curve's own w_o to its share, so where two zones overlap the coefficients sum
to less than either falloff: the middle of a lip between its inner and outer contour sags
(by 30 % on the default head's lower lip when both contours move together). The default
blend takes the shares of eq. 5 but the largest falloff of the zones holding the vertex as
the total weight, so the skin between two curves that move together moves with them; where
one zone alone holds a vertex, both forms are the same.

Beyond the paper: the head's ``rest`` shifts go through the same schema as a constant term
(so lip_opening 0 is a closed mouth on any head), the expression layer's per-vertex
``offsets`` add further columns, attached meshes (hair, brows, a default cavity) get their
parent's rows, and all of it is flattened into ONE matrix over every moving vertex of every
mesh: a frame is one matrix-vector product, ``d = M @ params + r``, scattered into copies of
the meshes, then the rigid rotations (jaw, eyes). :meth:`Animator.linear_map` exposes it
(e.g. for export as morph targets).

With ``exact_points`` (default) the feature-point shifts fed to the curves are solved for so
that each feature point's own vertex moves by exactly its basis displacement, however the
zones around it overlap (:meth:`Animator._exact`).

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
from face.model import FaceModel, Rotation
from synthesis.types import EXPRESSIONS, PARAMETERS, Trajectory

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

BLENDS = ("overlap", "eq5", "nearest")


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
    """Deforms a :class:`~face.model.FaceModel` from articulatory (and expression) parameters.

    ``deform(params)`` takes shape (4,) in :data:`synthesis.types.PARAMETERS` order (extra
    head parameters are then 0) or shape (len(head.parameters),), and returns
    ``{mesh name: vertices (n_i, 3)}`` (fresh arrays; meshes nothing moves come back as
    their read-only neutral arrays).
    """

    def __init__(self, head: FaceModel, blend: str = "overlap", exact_points: bool = True) -> None:
        if blend not in BLENDS:
            raise ValueError(f"blend must be one of {BLENDS}, got {blend!r}")
        self.head = head
        self.blend = blend
        self.parameters = head.parameters
        q = len(self.parameters)
        self._fp_names = head.feature_point_names
        self._fp_index = {n: i for i, n in enumerate(self._fp_names)}
        self.rigs: dict[str, CurveRig] = {}
        # Per mesh: the schema's sparse map from feature-point shifts to vertex offsets.
        self._point_maps: dict[str, tuple[IntArray, csr_matrix]] = {}
        basis = head.basis_array()  # (q, f, 3)
        basis_fq = basis.transpose(1, 2, 0).reshape(len(self._fp_names), 3 * q)
        rest_f = head.rest_array()  # (f, 3)
        for mesh_name, mesh in head.meshes.items():
            curves = [c for c in head.curves if c.mesh == mesh_name]
            if curves:
                self._point_maps[mesh_name] = self._mesh_map(mesh.vertices, mesh.faces, curves)
        if exact_points:
            basis_fq, rest_f = self._exact(np.column_stack([basis_fq, rest_f]))
        # Per mesh: dense (n, 3, q) map and (n, 3) rest offsets over all its vertices.
        full: dict[str, tuple[FloatArray, FloatArray]] = {}
        for mesh_name, (idx, wmap) in self._point_maps.items():
            mesh = head.meshes[mesh_name]
            a = np.zeros((mesh.n_vertices, 3, q))
            r = np.zeros((mesh.n_vertices, 3))
            a[idx] = np.asarray(wmap @ basis_fq).reshape(len(idx), 3, q)
            r[idx] = np.asarray(wmap @ rest_f)
            full[mesh_name] = (a, r)

        def mesh_arrays(name: str) -> tuple[FloatArray, FloatArray]:
            if name not in full:
                n = head.meshes[name].n_vertices
                full[name] = (np.zeros((n, 3, q)), np.zeros((n, 3)))
            return full[name]

        for param, offsets in head.offsets.items():
            k = self.parameters.index(param)
            for off in offsets:
                mesh_arrays(off.mesh)[0][off.index, :, k] += off.delta
        for att in head.attachments:
            pa, pr = mesh_arrays(att.parent)
            w = att.weights
            a, r = mesh_arrays(att.mesh)
            a += np.asarray(w @ pa.reshape(len(pa), -1)).reshape(a.shape)
            r += np.asarray(w @ pr)
        self._build_flat(full)
        self._jaw_index = self.parameters.index(head.jaw.parameter) if head.jaw else -1
        rotations = ((head.jaw,) if head.jaw else ()) + head.rotations
        self._rotations: tuple[tuple[Rotation, int], ...] = tuple(
            (rot, self.parameters.index(rot.parameter)) for rot in rotations
        )
        self._pivots = [np.asarray(rot.pivot) for rot in rotations]

    def _exact(self, shifts: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Feature-point shifts (f, 3q + 3) that make every feature point's own vertex move by
        exactly its basis (and rest) displacement; returns (basis part, rest part).

        Where zones overlap, eq. 5 shares a vertex among the curves, so a feature point on one
        curve's print, lying inside another's zone too, moves by less than its shift (the
        lower lip by ~80 % on the default head, the jaw would then squeeze the lips into
        each other). The vertex offsets at the feature points are linear in the shifts,
        ``W @ shifts``, with W (a, a) over the feature points that lie on a curve and whose
        vertex moves; solving ``W X = D`` gives the shifts to feed the curves instead.
        """
        head = self.head
        on_curve = {(p, c.mesh) for c in head.curves for p in c.points}
        rows: list[NDArray[np.float64]] = []
        active: list[int] = []
        for i, name in enumerate(self._fp_names):
            fp = head.feature_points[name]
            if fp.vertex is None or (name, fp.mesh) not in on_curve:
                continue
            idx, wmap = self._point_maps[fp.mesh]
            k = np.searchsorted(idx, fp.vertex)
            if k >= len(idx) or idx[k] != fp.vertex:
                continue
            rows.append(wmap[k].toarray().ravel())
            active.append(i)
        out = shifts.copy()
        if not active:
            return out[:, :-3], out[:, -3:]
        w = np.asarray(rows)  # (a, f): a feature point vertex's offset per unit shift of each point
        act = np.asarray(active)
        fixed = np.setdiff1d(np.arange(len(self._fp_names)), act)
        target = shifts[act] - w[:, fixed] @ shifts[fixed]
        out[act] = np.linalg.lstsq(w[:, act], target, rcond=None)[0]
        return out[:, :-3], out[:, -3:]

    def _build_flat(self, full: dict[str, tuple[FloatArray, FloatArray]]) -> None:
        """Flatten the per-mesh maps into one matrix over every vertex that moves.

        For speed the rows are split in two blocks: those the speech parameters (or the rest
        shifts) move, and those only expressions move. A speech-only frame computes the
        first block alone (about a third of the rows on the default head).
        """
        q = len(self.parameters)
        self._expr_cols = np.array(
            [k for k, n in enumerate(self.parameters) if n in EXPRESSIONS], dtype=np.int64
        )
        speech_cols = np.setdiff1d(np.arange(q), self._expr_cols)
        blocks: list[FloatArray] = []
        rests: list[FloatArray] = []
        s_blocks: list[FloatArray] = []
        s_rests: list[FloatArray] = []
        e_blocks: list[FloatArray] = []
        self._moving: dict[str, tuple[IntArray, int, int]] = {}
        # Per mesh: flat indices and slices of the speech block and of the expression block.
        self._split: dict[str, tuple[IntArray, int, int, IntArray, int, int]] = {}
        start = s_start = e_start = 0
        for name in self.head.meshes:
            if name not in full:
                continue
            a, r = full[name]
            moves = np.flatnonzero(np.any(a != 0, axis=(1, 2)) | np.any(r != 0, axis=1))
            if not len(moves):
                continue
            blocks.append(a[moves].reshape(-1, q))
            rests.append(r[moves].ravel())
            self._moving[name] = (moves.astype(np.int64), start, start + 3 * len(moves))
            start += 3 * len(moves)
            speech = np.any(a[moves][:, :, speech_cols] != 0, axis=(1, 2)) | np.any(
                r[moves] != 0, axis=1
            )
            vs, ve = moves[speech], moves[~speech]
            s_blocks.append(a[vs].reshape(-1, q))
            s_rests.append(r[vs].ravel())
            e_blocks.append(a[ve][:, :, self._expr_cols].reshape(3 * len(ve), len(self._expr_cols)))
            # Flat (x, y, z) positions of the vertices: a 1-D scatter is several times faster
            # than a row-indexed one.
            self._split[name] = (
                (3 * vs[:, None] + np.arange(3)).ravel(),
                s_start,
                s_start + 3 * len(vs),
                (3 * ve[:, None] + np.arange(3)).ravel(),
                e_start,
                e_start + 3 * len(ve),
            )
            s_start += 3 * len(vs)
            e_start += 3 * len(ve)
        self._map = np.concatenate(blocks) if blocks else np.zeros((0, q))
        self._rest = np.concatenate(rests) if rests else np.zeros(0)
        map_s = np.concatenate(s_blocks) if s_blocks else np.zeros((0, q))
        # The speech block's speech and expression columns apart: a speech-only frame uses
        # the first alone.
        self._speech_cols = speech_cols
        self._map_ss = np.ascontiguousarray(map_s[:, speech_cols])
        self._map_se = np.ascontiguousarray(map_s[:, self._expr_cols])
        self._rest_s = np.concatenate(s_rests) if s_rests else np.zeros(0)
        e = len(self._expr_cols)
        self._map_e = (
            np.ascontiguousarray(np.concatenate(e_blocks)) if e_blocks else np.zeros((0, e))
        )
        self._meshes = [(n, m.vertices, self._split.get(n)) for n, m in self.head.meshes.items()]
        self._rest_vertices: dict[str, FloatArray] = {}
        for name, (moves, s, e_) in self._moving.items():
            v = self.head.meshes[name].vertices.copy()
            v[moves] += self._rest[s:e_].reshape(-1, 3)
            v.setflags(write=False)
            self._rest_vertices[name] = v

    @property
    def zones(self) -> dict[str, zones.InfluenceZone]:
        """Each curve's influence zone, by curve name."""
        return {name: rig.zone for name, rig in self.rigs.items()}

    def linear_map(self) -> dict[str, tuple[IntArray, FloatArray, FloatArray]]:
        """The precomputed map per mesh: ``{mesh: (index (a,), A (a, 3, q), rest (a, 3))}``.

        Mesh vertices ``index`` move by ``A @ params + rest`` (metres) before the rigid
        rotations; other vertices stay at their neutral positions. Columns of ``A`` are
        :attr:`parameters`; ``A[..., k]`` is the displacement at parameter k = 1 (a morph
        target), ``rest`` the constant part (the rest shifts).
        """
        q = len(self.parameters)
        return {
            name: (
                moves.copy(),
                self._map[s:e].reshape(-1, 3, q).copy(),
                self._rest[s:e].reshape(-1, 3).copy(),
            )
            for name, (moves, s, e) in self._moving.items()
        }

    @property
    def rotations(self) -> tuple[Rotation, ...]:
        """The rigid rotations applied after the linear map, in order (the jaw first)."""
        return tuple(rot for rot, _ in self._rotations)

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
        falloff = np.zeros(n)  # the largest w_o over the zones holding each vertex
        for curve, _, zone in per_curve:
            share_total[zone.vertices] += weights.WEIGHTS[curve.weight](zone.distance)
            nearest[zone.vertices] = np.minimum(nearest[zone.vertices], zone.distance)
            wo = weights.w_overlap(zone.distance, c1, c2)
            falloff[zone.vertices] = np.maximum(falloff[zone.vertices], wo)
        rows: list[IntArray] = []
        cols: list[IntArray] = []
        vals: list[FloatArray] = []
        claimed = np.zeros(n, dtype=bool)
        for curve, basis, zone in per_curve:
            v, d = zone.vertices, zone.distance
            wb = weights.WEIGHTS[curve.weight](d)
            if self.blend in ("overlap", "eq5"):
                total = share_total[v]
                share = np.divide(wb, total, out=np.zeros_like(d), where=total > 0)
                own = weights.w_overlap(d, c1, c2) if self.blend == "eq5" else falloff[v]
                coef = share * own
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
        if p.shape == (n,) and np.isfinite(p).all():
            return p
        if p.shape == (len(PARAMETERS),) and n > len(PARAMETERS):
            full = np.zeros(n)
            full[: len(PARAMETERS)] = p
            p = full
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

        One product ``M @ params`` gives every moving vertex's offset; meshes nothing moves
        come back as their (read-only) neutral arrays.
        """
        p = self.full_params(params)
        d = self._map_ss @ p[self._speech_cols]
        d += self._rest_s
        pe = p[self._expr_cols]
        de = None
        if pe.any():
            d += self._map_se @ pe
            de = self._map_e @ pe
        out: dict[str, FloatArray] = {}
        for name, base, split in self._meshes:
            if split is None or (split[1] == split[2] and de is None):
                out[name] = base  # nothing moves it in this frame
                continue
            fs, s0, s1, fe, e0, e1 = split
            v = base.copy()
            flat = v.reshape(-1)
            if s1 > s0:
                flat[fs] += d[s0:s1]
            if de is not None and e1 > e0:
                flat[fe] += de[e0:e1]
            out[name] = v
        return self._rotate(out, p)

    def rest_vertices(self) -> dict[str, FloatArray]:
        """Vertices at all parameters 0 (the neutral mesh with the rest shifts applied)."""
        return {
            name: self._rest_vertices.get(name, mesh.vertices)
            for name, mesh in self.head.meshes.items()
        }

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

    def rotation_matrices(self, params: ArrayLike) -> dict[str, FloatArray]:
        """Per mesh, the (4, 4) rigid transform the rotations apply for ``params``.

        Meshes no rotation turns are left out; the transform maps a vertex after the linear
        map to its final position (and its normal, by the upper-left (3, 3) block).
        """
        p = self.full_params(params)
        out: dict[str, FloatArray] = {}
        for rot, k in self._rotations:
            if p[k] == 0.0:
                continue
            m = np.eye(4)
            r = rot.matrix(float(p[k]))
            p0 = np.asarray(rot.pivot)
            m[:3, :3] = r
            m[:3, 3] = p0 - r @ p0
            for name in rot.meshes:
                out[name] = m @ out[name] if name in out else m
        return out

    def _rotate(self, verts: dict[str, FloatArray], p: FloatArray) -> dict[str, FloatArray]:
        for (rot, k), pivot in zip(self._rotations, self._pivots, strict=True):
            value = float(p[k])
            if value == 0.0:
                continue
            r = rot.matrix(value)
            shift = pivot - r @ pivot
            for name in rot.meshes:
                v = verts[name] @ r.T
                v += shift
                verts[name] = v
        return verts
