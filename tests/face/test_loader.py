"""Loading a user's head from a mesh file (trimesh) and a feature-point JSON file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from face import Animator, load_face, save_face
from face.loader import open_mouth_cut
from face.model import FaceModel, MeshPart
from tests.face.conftest import UPPER_CURVE, grid_mesh, vertex_at


def _grid_files(
    tmp_path: Path, spec_extra: dict | None = None, closed_mouth: bool = False
) -> tuple[Path, Path]:
    """A slit grid (or the same grid with the slit closed) as PLY, plus its feature JSON."""
    verts, faces = grid_mesh()
    if closed_mouth:
        nx = 41  # x from -20 to 20 mm
        extra = []
        for x in range(-12, 12):
            a = vertex_at(verts, x, -1)
            b, c, d = a + 1, a + nx, a + nx + 1
            extra += [(a, b, d), (a, d, c)]
        faces = np.vstack([faces, np.asarray(extra)])
    mesh_path = tmp_path / "sheet.ply"
    trimesh.Trimesh(verts * 1000.0, faces, process=False).export(str(mesh_path))
    spots = {
        "2.2": (0, 0),
        "2.6": (6, 0),
        "2.7": (-6, 0),
        "2.3": (0, -1),
        "2.8": (6, -1),
        "2.9": (-6, -1),
        "2.4": (12, -0.5),
        "2.5": (-12, -0.5),
    }
    spec = {
        "name": "sheet",
        "units": "mm",
        "feature_points": {
            n: {"mesh": "skin", "position": [x, y, 0.0]} for n, (x, y) in spots.items()
        },
        "curves": [
            {
                "name": "upper",
                "mesh": "skin",
                "points": ["2.6", "2.2", "2.7"],
                "kind": "open",
                "zone_size": 4,
                "weight": "alpha",
            },
            {
                "name": "lower",
                "mesh": "skin",
                "points": ["2.8", "2.3", "2.9"],
                "kind": "open",
                "zone_size": 4,
                "weight": "alpha",
            },
        ],
        "basis": {"lip_opening": {"2.2": [0, 1.0, 0], "2.3": [0, -2.0, 0]}},
        # The sheet tests the core loader: no closing, pressing or default parts.
        "neutral_gap": 0,
        "lip_press": 0,
        "default_cavity": False,
        "default_teeth": False,
    }
    spec.update(spec_extra or {})
    feat = tmp_path / "sheet.json"
    feat.write_text(json.dumps(spec))
    return mesh_path, feat


def test_load_a_ply_mesh_with_positions_in_millimetres(tmp_path: Path) -> None:
    mesh_path, feat = _grid_files(tmp_path)
    head = load_face(feat, mesh_path)
    assert set(head.meshes) == {"skin"}
    verts, _ = grid_mesh()
    np.testing.assert_allclose(head.meshes["skin"].vertices, verts, atol=1e-12)
    assert head.feature_points["2.3"].vertex == vertex_at(verts, 0, -1)
    out = Animator(head).deform([1.0, 0, 0, 0])["skin"]
    v = head.feature_points["2.3"].vertex
    np.testing.assert_allclose(out[v] - verts[v], [0, -0.002, 0], atol=1e-12)


def test_default_head_round_trips_through_files(
    tmp_path: Path, default_head: FaceModel, default_animator: Animator
) -> None:
    path = save_face(default_head, tmp_path / "default")
    loaded = load_face(path)
    assert set(loaded.meshes) == set(default_head.meshes)
    for name, mesh in default_head.meshes.items():
        np.testing.assert_allclose(loaded.meshes[name].vertices, mesh.vertices, atol=1e-6)
        np.testing.assert_array_equal(loaded.meshes[name].faces, mesh.faces)
    # Speech, tongue and every expression (offsets, gaze rotations, the hair's attachment).
    params = [0.6, 0.4, 0.3, 0.5, 0.2, 0.7, 0.5, -0.4, 0.6, 0.5, 0.3]
    assert len(params) == len(default_head.parameters)
    a, b = default_animator.deform(params), Animator(loaded).deform(params)
    for name in default_head.meshes:
        np.testing.assert_allclose(a[name], b[name], atol=2e-6)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"feature_points": {"2.2": {"mesh": "scalp", "vertex": 3}}}, "unknown mesh 'scalp'"),
        (
            {
                "curves": [
                    {
                        "name": "c",
                        "mesh": "skin",
                        "points": ["2.2", "9.9", "2.6"],
                        "kind": "open",
                        "zone_size": 4,
                    }
                ]
            },
            "missing feature point '9.9'",
        ),
        (
            {
                "curves": [
                    {
                        "name": "ring",
                        "mesh": "skin",
                        "points": ["2.2", "2.6"],
                        "kind": "closed",
                        "zone_size": 4,
                    }
                ]
            },
            "'ring'.*at least 3",
        ),
        (
            {
                "curves": [
                    {
                        "name": "c",
                        "mesh": "moustache",
                        "points": ["2.2", "2.6"],
                        "kind": "open",
                        "zone_size": 4,
                    }
                ]
            },
            "unknown mesh 'moustache'",
        ),
        (
            {
                "curves": [
                    {
                        "name": "tie",
                        "mesh": "skin",
                        "points": ["2.6", "2.2", "2.3", "2.8"],
                        "kind": "open",
                        "zone_size": 4,
                    }
                ]
            },
            "'tie' ties the upper and lower lips",
        ),
        (
            {
                "jaw": {
                    "pivot": [0, 0, 0],
                    "axis": [1, 0, 0],
                    "max_angle_deg": 10,
                    "meshes": ["lower_teeth"],
                }
            },
            "unknown mesh 'lower_teeth'",
        ),
        (
            {"feature_points": {"2.2": {"mesh": "skin", "position": [0, 0, 500]}}},
            "'2.2'.*from mesh 'skin'",
        ),
        ({"units": "inch"}, "units"),
    ],
)
def test_validation_errors_name_the_problem(tmp_path: Path, change: dict, message: str) -> None:
    mesh_path, feat = _grid_files(tmp_path)
    spec = json.loads(feat.read_text())
    for key, value in change.items():
        if key == "feature_points":
            spec["feature_points"].update(value)
        else:
            spec[key] = value
    feat.write_text(json.dumps(spec))
    with pytest.raises(ValueError, match=message) as info:
        load_face(feat, mesh_path)
    assert str(feat) in str(info.value)


def test_unreadable_files(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_face(bad)
    with pytest.raises(ValueError, match="cannot read feature file"):
        load_face(tmp_path / "absent.json")
    _, feat = _grid_files(tmp_path)
    with pytest.raises(ValueError, match="does not exist"):
        load_face(feat, tmp_path / "absent.obj")
    with pytest.raises(ValueError, match="no meshes"):
        load_face(feat)


def test_open_mouth_cuts_the_faces_joining_the_lips(tmp_path: Path) -> None:
    mesh_path, feat = _grid_files(tmp_path, closed_mouth=True)
    closed = load_face(feat, mesh_path)
    opened = load_face(feat, mesh_path, open_mouth=True)
    note = next(n for n in opened.notes if n.startswith("open_mouth: cut"))
    n_cut = int(note.split()[2])
    # The closing strip had 48 triangles. The corners snap to the lower row, so the upper row
    # leaves the left corner along a diagonal and one corner triangle stays outside: rows of
    # 26 and 25 vertices bound 26 + 25 - 4 = 47 faces, the count the loader expects.
    assert n_cut == 47
    assert not any(n.startswith("warning: open_mouth") for n in opened.notes)
    assert len(closed.meshes["skin"].faces) - len(opened.meshes["skin"].faces) == n_cut
    verts = closed.meshes["skin"].vertices
    f = opened.meshes["skin"].faces
    tri_y, tri_x = verts[f][:, :, 1], np.abs(verts[f][:, :, 0])
    joins = (
        (tri_y.max(axis=1) > -1e-9)
        & (tri_y.min(axis=1) < -0.001 + 1e-9)
        & (tri_x.max(axis=1) < 0.0115)
    )
    assert not joins.any()
    upper = np.flatnonzero((verts[:, 1] > -1e-9) & (np.abs(verts[:, 0]) < 0.008))
    # Moving only the lower lip: with the mouth closed by faces, the upper lip is dragged along.
    leak = Animator(closed).deform([1.0, 0, 0, 0])["skin"] - verts
    assert np.abs(leak[upper, 1]).max() > 1e-4
    # Cut open, the upper lip follows only its own curve (which moves up, never down).
    cut = Animator(opened).deform([1.0, 0, 0, 0])["skin"] - verts
    assert cut[upper, 1].min() >= -1e-12


def test_open_mouth_needs_the_inner_lip_points(tmp_path: Path) -> None:
    verts, faces = grid_mesh()
    with pytest.raises(ValueError, match="inner lip feature points"):
        open_mouth_cut(MeshPart("skin", verts, faces), {})
    mesh_path, feat = _grid_files(tmp_path, closed_mouth=True)
    spec = json.loads(feat.read_text())
    del spec["feature_points"]["2.9"]
    feat.write_text(json.dumps(spec))
    with pytest.raises(ValueError, match="open_mouth needs .* inner lip feature points"):
        load_face(feat, mesh_path, open_mouth=True)


def test_grid_head_curve_constant(tmp_path: Path) -> None:
    # The loader's curve matches the fixture's one (zone given in mm in the file).
    mesh_path, feat = _grid_files(tmp_path)
    head = load_face(feat, mesh_path)
    assert head.curves[0].zone_size == pytest.approx(UPPER_CURVE.zone_size)


@pytest.mark.parametrize(
    ("change", "warning"),
    [
        ({"units": None}, "no 'units' given"),
        ({"units": "m"}, "the head is 30 m tall"),
        ({"curves": []}, "no curves: nothing will move"),
        ({"basis": {}}, "no basis"),
        (
            {"jaw": {"pivot": [0, 30, -40], "axis": [1, 0, 0], "max_angle_deg": 10, "meshes": []}},
            "no jaw_rotation basis: derived it from the hinge",
        ),
    ],
)
def test_loader_warns_where_a_head_would_not_move_or_show(
    tmp_path: Path, change: dict, warning: str, caplog: pytest.LogCaptureFixture
) -> None:
    mesh_path, feat = _grid_files(tmp_path)
    spec = json.loads(feat.read_text())
    for key, value in change.items():
        if value is None:
            del spec[key]
        else:
            spec[key] = value
    feat.write_text(json.dumps(spec))
    with caplog.at_level("WARNING", logger="face.loader"):
        head = load_face(feat, mesh_path)
    assert any(warning in r.getMessage() for r in caplog.records), caplog.text
    assert any(warning in n for n in head.notes)
    if "jaw" in change:
        # The derived jaw basis moves the points it names (here the lips, a third of the turn).
        assert head.basis["jaw_rotation"]["2.2"] != (0.0, 0.0, 0.0)


def test_errors_name_the_right_file(tmp_path: Path) -> None:
    mesh_path, feat = _grid_files(tmp_path)
    bad_mesh = tmp_path / "broken.ply"
    bad_mesh.write_text("ply\nthis is not a mesh\n")
    with pytest.raises(ValueError, match="broken.ply") as info:
        load_face(feat, bad_mesh)
    assert str(feat) not in str(info.value)  # a bad mesh is not the features file's fault
    spec = json.loads(feat.read_text())
    spec["curves"][0]["kind"] = "spiral"
    feat.write_text(json.dumps(spec))
    with pytest.raises(ValueError, match="spiral") as info:
        load_face(feat, mesh_path)
    assert str(feat) in str(info.value)


def test_a_head_whose_neutral_mouth_is_open_closes_on_lip_opening_zero(tmp_path: Path) -> None:
    """A scan open by 5.8 mm at rest: measured and closed, so lip_opening 0 shuts the mouth."""
    from face import lips

    verts, faces = grid_mesh()
    verts = verts.copy()
    lower = verts[:, 1] < -0.0005
    verts[lower, 1] -= 0.0048  # the slit: 1 mm, plus 4.8 mm
    mesh_path = tmp_path / "open.ply"
    trimesh.Trimesh(verts * 1000.0, faces, process=False).export(str(mesh_path))
    _, feat = _grid_files(tmp_path, {"neutral_gap": "measure", "lip_press": 0.5})
    spec = json.loads(feat.read_text())
    for name in ("2.3", "2.8", "2.9"):
        spec["feature_points"][name]["position"][1] -= 4.8
    feat.write_text(json.dumps(spec))
    head = load_face(feat, mesh_path)
    note = next(n for n in head.notes if n.startswith("neutral mouth open by"))
    assert 5.6 <= float(note.split()[4]) <= 6.0
    anim = Animator(head)
    assert lips.head_aperture(head, anim.rest_vertices()).max() <= lips.CLOSED
    assert lips.head_aperture(head, anim.deform([1.0, 0, 0, 0])).max() > 0.002
    # Stated instead of measured: a neutral gap of 0 leaves the mouth as the scan has it.
    spec["neutral_gap"] = 0
    feat.write_text(json.dumps(spec))
    still_open = load_face(feat, mesh_path)
    assert lips.head_aperture(still_open, Animator(still_open).rest_vertices()).max() > 0.004
