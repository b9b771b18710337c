"""Curve-prints, influence zones and the animator (paper §3, eqs. 1-5)."""

from __future__ import annotations

import dataclasses

import networkx as nx
import numpy as np
import pytest

from face import Animator, weights, zones
from face.model import Curve, FaceModel
from tests.face.conftest import MM, UPPER_CURVE, grid_mesh, make_grid_head, vertex_at


def _nx_graph(verts: np.ndarray, faces: np.ndarray) -> nx.Graph:
    g = nx.Graph()
    for a, b in zones.mesh_edges(faces):
        g.add_edge(int(a), int(b), weight=float(np.linalg.norm(verts[a] - verts[b])))
    return g


def test_zone_stops_at_its_boundary_and_matches_an_independent_dijkstra() -> None:
    head = make_grid_head((UPPER_CURVE,))
    anim = Animator(head)
    zone = anim.zones["upper"]
    skin = head.meshes["skin"]
    g = _nx_graph(skin.vertices, skin.faces)
    dist = nx.multi_source_dijkstra_path_length(g, set(int(c) for c in zone.chain), weight="weight")
    expect = {v for v, d in dist.items() if d <= UPPER_CURVE.zone_size + 1e-12}
    assert set(zone.vertices.tolist()) == expect
    got = dict(zip(zone.vertices.tolist(), zone.distance, strict=True))
    for v in expect:
        assert got[v] == pytest.approx(dist[v] / UPPER_CURVE.zone_size, abs=1e-9)
    assert np.all(zone.distance <= 1.0)


def test_zone_does_not_cross_the_mouth_gap() -> None:
    head = make_grid_head((UPPER_CURVE,))
    zone = Animator(head).zones["upper"]
    skin = head.meshes["skin"]
    lower = set(skin.groups["lower"].tolist())
    below_slit = [v for v in lower if abs(skin.vertices[v, 0]) < 8 * MM]
    # Euclidean radius would take the lower lip: it is 1 mm from the curve, the zone is 4 mm.
    assert (
        min(
            np.linalg.norm(
                skin.vertices[below_slit] - skin.vertices[vertex_at(skin.vertices, 0, 0)], axis=1
            )
        )
        < 1.5 * MM
    )
    assert not set(zone.vertices.tolist()) & set(below_slit)


def test_default_head_upper_lip_curve_stays_on_the_upper_lip(default_head: FaceModel) -> None:
    upper_only = Curve("upper_inner", "skin", ("2.6", "2.2", "2.7"), "open", 0.008, "alpha")
    head = dataclasses.replace(default_head, curves=(upper_only,))
    zone = Animator(head).zones["upper_inner"]
    skin = head.meshes["skin"]
    lower = skin.groups["lower_lip"]
    assert len(zone.vertices) > 40
    assert not set(zone.vertices.tolist()) & set(lower.tolist())
    # ... although the lower lip is well inside the zone size in a straight line.
    d = np.linalg.norm(skin.vertices[lower][:, None] - skin.vertices[zone.chain][None], axis=2)
    assert d.min() < 0.15 * upper_only.zone_size  # hm08: the rows are ~1 mm apart


def test_inner_lip_prints_lie_on_their_own_lip(
    default_animator: Animator, default_head: FaceModel
) -> None:
    """Where the lips touch, each inner-contour curve prints onto its own lip (eq. 1)."""
    skin = default_head.meshes["skin"]
    upper, lower = set(skin.groups["upper_lip"].tolist()), set(skin.groups["lower_lip"].tolist())
    corners = skin.vertices[[default_head.feature_points[c].vertex for c in ("2.4", "2.5")]]
    checked = 0
    for curve, other in (("inner_lip_upper", lower), ("inner_lip_lower", upper)):
        for v in default_animator.rigs[curve].zone.prints:
            if np.min(np.linalg.norm(corners - skin.vertices[v], axis=1)) < 0.002:
                continue  # at a corner the lips meet: either side is right
            assert int(v) not in other, curve
            checked += 1
    assert checked > 20
    # The two rows lie within 1.5 mm of each other, so a plain nearest-vertex search on a
    # spline through both would mix them up.
    gap = np.linalg.norm(
        skin.vertices[default_head.feature_points["2.2"].vertex]
        - skin.vertices[default_head.feature_points["2.3"].vertex]
    )
    assert gap < 1.5e-3


def test_zero_parameters_leave_every_vertex_exactly_neutral(
    default_animator: Animator, default_head: FaceModel
) -> None:
    """All parameters 0 is the rest pose: the neutral mesh plus the rest shifts, exactly."""
    rest = default_animator.rest_vertices()
    for params in (np.zeros(4), np.zeros(len(default_head.parameters))):
        out = default_animator.deform(params)
        for name in default_head.meshes:
            np.testing.assert_array_equal(out[name], rest[name])
    # Only the lips' closure moves at rest; a head without rest shifts stays neutral.
    moved = np.linalg.norm(rest["skin"] - default_head.meshes["skin"].vertices, axis=1)
    assert 0 < moved.max() < 0.003
    grid = make_grid_head((UPPER_CURVE,))
    out = Animator(grid).deform(np.zeros(4))
    np.testing.assert_array_equal(out["skin"], grid.meshes["skin"].vertices)


def test_displaced_feature_point_moves_its_print_by_its_shift_and_nothing_outside() -> None:
    head = make_grid_head((UPPER_CURVE,))
    anim = Animator(head)
    shift = np.array([0.3, 1.2, -0.4]) * MM
    out = anim.deform_feature_points({"2.2": shift})["skin"]
    neutral = head.meshes["skin"].vertices
    fp = head.feature_points["2.2"]
    np.testing.assert_allclose(out[fp.vertex] - neutral[fp.vertex], shift, atol=1e-12)
    outside = np.setdiff1d(np.arange(len(neutral)), anim.zones["upper"].vertices)
    np.testing.assert_array_equal(out[outside], neutral[outside])
    # The other feature points of the curve stay, as the spline passes through them.
    for other in ("2.6", "2.7"):
        v = head.feature_points[other].vertex
        np.testing.assert_allclose(out[v], neutral[v], atol=1e-15)


def test_default_head_feature_point_moves_its_own_region(
    default_animator: Animator, default_head: FaceModel
) -> None:
    """On the default head the deformation of one displaced lip point peaks at that point."""
    skin = default_head.meshes["skin"]
    for name in ("2.3", "8.2", "2.6", "8.8", "5.1"):
        shift = np.array([0.0, -0.004, 0.001])
        moved = default_animator.deform_feature_points({name: shift})["skin"] - skin.vertices
        along = moved @ shift / np.linalg.norm(shift)
        v = default_head.feature_points[name].vertex
        peak = int(np.argmax(along))
        assert np.linalg.norm(skin.vertices[peak] - skin.vertices[v]) < 0.004
        # Overlapping zones share the vertex, so it moves by a good part of the shift, not all.
        assert 0.4 * np.linalg.norm(shift) <= along[v] <= np.linalg.norm(shift) + 1e-12


def test_deformation_is_linear_in_the_parameters_for_the_skin(
    default_animator: Animator, default_head: FaceModel
) -> None:
    neutral = default_animator.rest_vertices()["skin"]
    a = np.array([0.3, -0.5, 0.2, 0.4])
    b = np.array([0.1, 0.9, 0.0, 0.3])
    da = default_animator.deform(a)["skin"] - neutral
    db = default_animator.deform(b)["skin"] - neutral
    dab = default_animator.deform(a + b)["skin"] - neutral
    np.testing.assert_allclose(dab, da + db, atol=1e-12)


def _steps(head: FaceModel, anim: Animator, shifts: dict) -> tuple[np.ndarray, np.ndarray]:
    skin = head.meshes["skin"]
    disp = anim.deform_feature_points(shifts)["skin"] - skin.vertices
    e = zones.mesh_edges(skin.faces)
    return np.linalg.norm(disp[e[:, 0]] - disp[e[:, 1]], axis=1), np.linalg.norm(
        skin.vertices[e[:, 0]] - skin.vertices[e[:, 1]], axis=1
    )


def _blend_slopes(c1: float, c2: float) -> tuple[float, float]:
    """Largest |dc_1/dD_1| + |dc_1/dD_2| and the same for c_2 over [0, 1]^2 (two alpha zones).

    c_k = w_b(D_k) w_o(D_k) / (w_b(D_1) + w_b(D_2)) (eq. 5), evaluated from the weight
    functions alone on a fine grid; D = 1 is outside a zone, so the edges of the square
    include vertices held by one zone only.
    """
    d = np.linspace(0.0, 1.0, 801)
    d1, d2 = np.meshgrid(d, d, indexing="ij")
    b1, b2 = weights.w_alpha(d1), weights.w_alpha(d2)
    total = b1 + b2
    ca = np.divide(
        b1 * weights.w_overlap(d1, c1, c2), total, out=np.zeros_like(d1), where=total > 0
    )
    cb = np.divide(
        b2 * weights.w_overlap(d2, c1, c2), total, out=np.zeros_like(d1), where=total > 0
    )
    out = []
    for c in (ca, cb):
        g1, g2 = np.gradient(c, d, d)
        out.append(float(np.max(np.abs(g1) + np.abs(g2))))
    return out[0], out[1]


def test_overlap_blend_is_continuous_across_zone_borders() -> None:
    """Bound: a step between neighbours is at most sum_k G_k (e / z) |ΔS_k|.

    Two curves whose points all move by constant shifts ΔS_1, ΔS_2: a vertex moves by
    c_1 ΔS_1 + c_2 ΔS_2, where the c_k depend only on (D_1, D_2); neighbours joined by an
    edge e differ in each D by at most e / z (edge-path distances are 1-Lipschitz), so the
    step is bounded by the slopes G_k of the c_k, computed from the weight functions alone.
    The paper's minimum-distance division (blend="nearest") jumps where the zones meet and
    breaks that bound.
    """
    zone = 8 * MM
    upper = Curve("upper", "skin", ("2.6", "2.2", "2.7"), "open", zone, "alpha")
    brow = Curve("brow", "skin", ("4.1", "4.2", "4.3"), "open", zone, "alpha")
    head = make_grid_head((upper, brow))
    up = np.array([0.0, 2.0, 0.0]) * MM
    shifts = {"2.6": up, "2.2": up, "2.7": up, "4.1": -up, "4.2": -up, "4.3": -up}
    g1, g2 = _blend_slopes(head.overlap.c1, head.overlap.c2)
    bound_per_length = (g1 + g2) / zone * np.linalg.norm(up) * 1.01  # 1 % for the grid's resolution
    blend = Animator(head)
    both = set(blend.zones["upper"].vertices.tolist()) & set(blend.zones["brow"].vertices.tolist())
    assert len(both) > 20  # the zones do overlap
    step, length = _steps(head, blend, shifts)
    assert np.all(step <= bound_per_length * length)
    assert step.max() > 0.3 * bound_per_length * MM  # the bound is not vacuous here
    nearest = Animator(head, blend="nearest")
    step_n, length_n = _steps(head, nearest, shifts)
    assert np.any(step_n > bound_per_length * length_n)


def test_jaw_rotation_is_rigid_on_the_lower_teeth(
    default_animator: Animator, default_head: FaceModel
) -> None:
    jaw = default_head.jaw
    assert jaw is not None and "lower_teeth" in jaw.meshes
    v0 = default_head.meshes["lower_teeth"].vertices
    for value in (0.25, 1.0):
        v1 = default_animator.deform([0.0, 0.0, 0.0, value])["lower_teeth"]
        # Distances between vertices are kept ...
        rng = np.random.default_rng(1)
        i, j = rng.integers(0, len(v0), size=(2, 500))
        np.testing.assert_allclose(
            np.linalg.norm(v1[i] - v1[j], axis=1), np.linalg.norm(v0[i] - v0[j], axis=1), atol=1e-12
        )
        # ... and the motion is the rotation about the hinge by value * max_angle.
        p0 = np.asarray(jaw.pivot)
        r, *_ = np.linalg.lstsq(v0 - p0, v1 - p0, rcond=None)
        r = r.T
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-9)
        assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-9)
        angle = np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))
        assert angle == pytest.approx(value * jaw.max_angle, abs=1e-9)
        axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
        np.testing.assert_allclose(axis / np.linalg.norm(axis), jaw.axis, atol=1e-9)
    # Opening moves the incisors down and back.
    front = np.argmax(v0[:, 2])
    moved = default_animator.deform([0, 0, 0, 1.0])["lower_teeth"][front] - v0[front]
    assert moved[1] < -0.005 and moved[2] < 0


def test_params_validation(default_animator: Animator) -> None:
    with pytest.raises(ValueError, match="shape"):
        default_animator.deform([0.1, 0.2])
    with pytest.raises(ValueError, match="finite"):
        default_animator.deform([0.1, np.nan, 0, 0])
    with pytest.raises(ValueError, match="unknown feature point"):
        default_animator.deform_feature_points({"99.9": (0, 0, 0)})


def test_grid_mesh_has_the_slit() -> None:
    verts, faces = grid_mesh()
    e = zones.mesh_edges(faces)
    a, b = verts[e[:, 0]], verts[e[:, 1]]
    crossing = (np.minimum(a[:, 1], b[:, 1]) < -0.5 * MM) & (
        np.maximum(a[:, 1], b[:, 1]) > -0.5 * MM
    )
    mid_x = (a[:, 0] + b[:, 0]) / 2
    assert not np.any(crossing & (np.abs(mid_x) < 11.5 * MM))
    assert np.any(crossing & (np.abs(mid_x) > 12.5 * MM))


def test_an_attached_mesh_follows_its_parent_and_offsets_add() -> None:
    """A mesh attached with weights w moves by w @ (the parent's moves); offsets just add."""
    from scipy.sparse import csr_matrix

    from face.model import Attachment, MeshPart, VertexOffset

    base = make_grid_head((UPPER_CURVE,), basis={"lip_opening": {"2.2": (0.0, 0.002, 0.0)}})
    skin = base.meshes["skin"]
    kids = np.array([vertex_at(skin.vertices, x, 0) for x in (-3, 0, 3)])
    cap = MeshPart("cap", skin.vertices[kids] + [0, 0, 0.001], np.array([[0, 1, 2]]))
    w = csr_matrix((np.full(3, 0.5), (np.arange(3), kids)), shape=(3, skin.n_vertices))
    lift = np.array([[0.0, 0.0, 0.0005]] * 3)
    head = dataclasses.replace(
        base,
        meshes={**base.meshes, "cap": cap},
        attachments=(Attachment("cap", "skin", w),),
        offsets={"lip_protrusion": (VertexOffset("cap", np.arange(3), lift),)},
    )
    out = Animator(head).deform([1.0, 1.0, 0.0, 0.0])
    moved = out["skin"] - skin.vertices
    np.testing.assert_allclose(out["cap"] - cap.vertices, 0.5 * moved[kids] + lift, atol=1e-15)
    assert moved[kids, 1].max() > 0.001
