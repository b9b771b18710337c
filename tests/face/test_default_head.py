"""The procedural default head: its geometry and its animation data (paper §3.3 layout)."""

from __future__ import annotations

import numpy as np

from face import Animator, zones
from face.model import Head


def _edge_lengths(head: Head) -> tuple[np.ndarray, np.ndarray]:
    skin = head.meshes["skin"]
    e = zones.mesh_edges(skin.faces)
    return e, np.linalg.norm(skin.vertices[e[:, 0]] - skin.vertices[e[:, 1]], axis=1)


def test_meshes_and_vertex_count(default_head: Head) -> None:
    assert {"skin", "upper_teeth", "lower_teeth", "tongue", "eyes", "mouth_cavity"} <= set(
        default_head.meshes
    )
    assert default_head.meshes["skin"].n_vertices >= 5000


def test_skin_is_denser_around_the_lips(default_head: Head) -> None:
    skin = default_head.meshes["skin"]
    e, length = _edge_lengths(default_head)
    lips = np.zeros(skin.n_vertices, dtype=bool)
    lips[skin.groups["upper_lip"]] = lips[skin.groups["lower_lip"]] = True
    on_lips = lips[e].all(axis=1)
    # The rest of the face: in front (z > 5 cm), away from the mouth.
    mid = skin.vertices[e].mean(axis=1)
    face = (mid[:, 2] > 0.05) & (np.abs(mid[:, 1] + 0.074) > 0.035)
    assert np.median(length[on_lips]) < 0.5 * np.median(length[face])


def test_skin_is_a_clean_surface_with_a_mouth_opening(default_head: Head) -> None:
    skin = default_head.meshes["skin"]
    f = skin.faces
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e.sort(axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert counts.max() == 2  # every edge borders one or two triangles
    # No edge joins the upper and the lower lip: the mouth is open between the inner contours.
    upper = np.zeros(skin.n_vertices, dtype=bool)
    lower = np.zeros(skin.n_vertices, dtype=bool)
    upper[skin.groups["upper_lip"]] = True
    lower[skin.groups["lower_lip"]] = True
    ue = zones.mesh_edges(f)
    assert not np.any((upper[ue[:, 0]] & lower[ue[:, 1]]) | (lower[ue[:, 0]] & upper[ue[:, 1]]))
    # The inner contour is a border: each of its vertices has two border edges.
    border = zones.mesh_edges(f)[np.unique(e, axis=0, return_counts=True)[1] == 1]
    inner = set(skin.groups["inner_lip_contour"].tolist())
    per_vertex = np.bincount(border.ravel(), minlength=skin.n_vertices)
    assert all(per_vertex[v] == 2 for v in inner)


def test_face_has_nose_eyes_chin_and_neck(default_head: Head) -> None:
    v = default_head.meshes["skin"].vertices
    tip = default_head.feature_points["9.3"].position
    # The nose tip sticks out beyond the lips and the chin.
    assert tip[2] > default_head.feature_points["8.1"].position[2] + 0.01
    assert tip[2] > default_head.feature_points["2.10"].position[2] + 0.01
    # The eyes sit in sockets behind the brow; eyeballs are a separate mesh with openings.
    eyes = default_head.meshes["eyes"].vertices
    assert eyes[:, 2].max() < tip[2] - 0.02
    assert len(default_head.meshes["skin"].groups["eyelid_border"]) > 100
    # The chin is the lowest point of the face; below it the neck is narrower than the head.
    chin = default_head.feature_points["2.1"].position
    head_width = np.ptp(v[np.abs(v[:, 1]) < 0.01, 0])
    neck = v[(v[:, 1] < chin[1] - 0.04) & (v[:, 1] > chin[1] - 0.06)]
    assert np.ptp(neck[:, 0]) < 0.85 * head_width


def test_curve_layout_follows_the_paper(default_head: Head) -> None:
    curves = {c.name: c for c in default_head.curves}
    outer = curves["outer_lip"]
    assert outer.kind == "closed" and set(outer.points) == {f"8.{i}" for i in range(2, 11)}
    inner = curves["inner_lip"]
    assert inner.kind == "closed" and set(inner.points) == {f"2.{i}" for i in range(2, 10)}
    jaw = curves["jaw"]
    assert jaw.kind == "open" and set(jaw.points) == {"2.1", "2.13", "2.14"}
    assert curves["cheek_left"].points == ("5.1",) and curves["cheek_right"].points == ("5.2",)
    sag = curves["tongue_sagittal"]
    assert len(sag.points) == 5 and sag.points[0] == "6.1" and "6.2" in sag.points
    tra = curves["tongue_transversal"]
    assert len(tra.points) == 5 and {"6.1", "6.3", "6.4"} <= set(tra.points)
    assert sag.mesh == tra.mesh == "tongue"
    assert default_head.jaw is not None and {"lower_teeth", "tongue"} <= set(
        default_head.jaw.meshes
    )


def test_jaw_alone_keeps_the_lips_together(default_animator: Animator, default_head: Head) -> None:
    """lip_opening is the aperture: the jaw drops the closed mouth, the lips stay touching."""
    skin = default_head.meshes["skin"]
    fp = default_head.feature_points
    out = default_animator.deform([0.0, 0.0, 0.0, 1.0])["skin"]
    up, lo = fp["2.2"].vertex, fp["2.3"].vertex
    assert out[up, 1] < skin.vertices[up, 1] - 0.003  # moved down ...
    # ... together: the gap changes by under 0.3 mm (blending shares differ slightly per lip)
    assert abs((out[up, 1] - out[lo, 1]) - (skin.vertices[up, 1] - skin.vertices[lo, 1])) < 3e-4
    opened = default_animator.deform([1.0, 0.0, 0.0, 0.0])["skin"]
    assert opened[up, 1] - opened[lo, 1] > 0.01  # lip_opening 1 parts them by more than a cm
