"""The ``mediapipe`` preset on a mesh in MediaPipe's 468-landmark topology (built by the test:
no MediaPipe file is shipped), through ``talkinghead render --features mediapipe``."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from face import Animator, lips, load_face, mediapipe
from face.loader import MeshFileError
from synthesis.types import PARAMETERS, Trajectory
from talkinghead.cli import main
from tests.face.mediapipe_mesh import mediapipe_mesh, write_obj

BACKGROUND = np.array([92, 102, 117])


@pytest.fixture(scope="module")
def mesh_cm(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # In centimetres, as MediaPipe's canonical face model is.
    return write_obj(tmp_path_factory.mktemp("mp") / "face.obj", scale=100.0)


def test_the_test_mesh_is_a_scan_with_its_mouth_closed_by_faces() -> None:
    v, f = mediapipe_mesh()
    assert v.shape == (mediapipe.LANDMARKS, 3)
    edges = {
        tuple(sorted(e)) for t in f.tolist() for e in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))
    }
    for row in (mediapipe.INNER_UPPER, mediapipe.INNER_LOWER):
        assert all(tuple(sorted(e)) in edges for e in itertools.pairwise(row))
    up, lo = set(mediapipe.INNER_UPPER[1:-1]), set(mediapipe.INNER_LOWER[1:-1])
    joining = [t for t in f.tolist() if set(t) & up and set(t) & lo]
    assert len(joining) >= 15  # triangles join the lips, as on a scan
    gap = v[13, 1] - v[14, 1]
    assert gap > 0.005  # and the neutral mouth is open (5.8 mm plus hm08's own gap)


def test_preset_annotates_the_mesh_scaled_to_it(mesh_cm: Path) -> None:
    head = load_face("mediapipe", mesh_cm, open_mouth=True)
    skin = head.meshes["skin"]
    assert head.feature_points["2.2"].vertex == 13 and head.feature_points["2.4"].vertex == 308
    assert np.ptp(skin.vertices[:, 1]) == pytest.approx(0.17, abs=0.05)  # cm told from the size
    assert {"mouth_cavity", "upper_teeth", "lower_teeth"} <= set(head.meshes)
    assert head.jaw is not None and "lower_teeth" in head.jaw.meshes
    assert any(n.startswith("neutral mouth open by") for n in head.notes)
    note = next(n for n in head.notes if n.startswith("open_mouth: cut"))
    assert note.startswith("open_mouth: cut 18 faces")  # 11 + 11 - 4: only the strip
    assert not any(n.startswith("warning") for n in head.notes), head.notes
    anim = Animator(head)
    # Closed at rest and at a bilabial's typical lip_opening; open on a vowel.
    for params, closed in (
        ([0, 0, 0, 0], True),
        ([0.12, 0.6, 0.05, 0.3], True),
        ([0.8, 0, 0.2, 0.7], False),
    ):
        gap = lips.head_aperture(head, anim.deform(params)).max()
        assert (gap <= lips.CLOSED) == closed, (params, gap)
    # The jaw, derived from the hinge, drops the chin.
    chin = head.feature_points["2.1"].vertex
    assert (
        anim.deform([0, 0, 0, 1.0])["skin"][chin, 1] < anim.rest_vertices()["skin"][chin, 1] - 0.005
    )


def test_open_mouth_keeps_the_corners_whole(mesh_cm: Path) -> None:
    closed = load_face("mediapipe", mesh_cm)
    opened = load_face("mediapipe", mesh_cm, open_mouth=True)
    f = opened.meshes["skin"].faces
    gone = {tuple(t) for t in closed.meshes["skin"].faces.tolist()} - {tuple(t) for t in f.tolist()}
    loop = set(mediapipe.INNER_UPPER) | set(mediapipe.INNER_LOWER)
    assert len(gone) == 18 and all(set(t) <= loop for t in gone)
    # Only the strip between the rows went (the cut took 24 and notched the corners):
    # at each corner the faces of both lips stay.
    for corner, up, lo in ((78, 191, 95), (308, 415, 324)):
        at = [set(t) for t in f.tolist() if corner in t]
        assert any(up in t for t in at) and any(lo in t for t in at)


def test_render_command_with_the_preset_shows_the_cavity_not_the_background(
    tmp_path: Path, mesh_cm: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    t = np.linspace(0.0, 0.4, 11)
    traj = Trajectory(t, np.tile([0.8, 0.0, 0.2, 0.7], (len(t), 1)), PARAMETERS)
    csv = tmp_path / "open.csv"
    traj.to_csv(csv)
    out = tmp_path / "open.png"
    argv = ["render", "--trajectory", str(csv), "--mesh", str(mesh_cm), "--features", "mediapipe"]
    argv += ["--open-mouth", "--out", str(out), "--at", "0.2", "--width", "320", "--height", "240"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "open_mouth: cut 18 faces" in printed and str(out) in printed
    img = np.asarray(Image.open(out)).astype(int)
    # Pixels inside the open mouth: between the deformed inner rows, in the picture.
    head = load_face("mediapipe", mesh_cm, open_mouth=True)
    anim = Animator(head)
    from face.render import Renderer

    verts = anim.deform([0.8, 0.0, 0.2, 0.7])["skin"]
    with Renderer(head, 320, 240, animator=anim) as r:
        up = r.project(verts[list(mediapipe.INNER_UPPER)])
        lo = r.project(verts[list(mediapipe.INNER_LOWER)])
    cols = np.arange(int(up[:, 0].min()) + 3, int(up[:, 0].max()) - 2)
    inside = []
    for c in cols:
        top, bottom = np.interp(c, up[:, 0], up[:, 1]), np.interp(c, lo[:, 0], lo[:, 1])
        inside += [img[r_, c] for r_ in range(int(top) + 1, int(bottom))]
    inside = np.asarray(inside)
    assert len(inside) > 100
    background = np.all(np.abs(inside - BACKGROUND) < 6, axis=1)
    assert background.mean() < 0.02  # the cavity (and teeth) fill the opening


def test_preset_errors_name_the_mesh_file(tmp_path: Path) -> None:
    import trimesh

    small = tmp_path / "cube.obj"
    trimesh.creation.box().export(str(small))
    with pytest.raises(MeshFileError, match=r"cube\.obj.*468-landmark topology"):
        load_face("mediapipe", small)
    with pytest.raises(ValueError, match="give one with --mesh"):
        load_face("mediapipe")
    assert (
        main(
            [
                "render",
                "--trajectory",
                "x.csv",
                "--features",
                "mediapipe",
                "--mesh",
                str(small),
                "--out",
                str(tmp_path / "a.png"),
            ]
        )
        == 2
    )
