"""The default head: MakeHuman's hm08 (CC0) cut into a committed asset, annotated and rigged."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from face import Animator, hm08, makehuman, zones
from face.model import FaceModel

ROOT = Path(__file__).resolve().parents[2]


def test_asset_is_committed_compact_and_says_where_it_came_from() -> None:
    data = ROOT / "face" / "data"
    npz = data / "makehuman_head.npz"
    assert npz.is_file() and npz.stat().st_size < 3_000_000
    note = (data / "MAKEHUMAN.md").read_text(encoding="utf-8")
    assert "CC0 1.0 Universal" in note and "anny-0.6.2" in note and "Mika Suominen" in note
    source = json.loads(str(makehuman.asset()["source"]))
    assert len(source["wheel_sha256"]) == 64 and source["units"] == 52
    assert source["wheel_sha256"] in note


def test_meshes_of_the_default_head(default_head: FaceModel) -> None:
    want = {"skin", "hair", "upper_teeth", "lower_teeth", "tongue", "eye_left", "eye_right"}
    assert want <= set(default_head.meshes)
    skin = default_head.meshes["skin"]
    assert skin.n_vertices == len(makehuman.asset()["skin_vertices"]) > 4000
    # One border only: the neck's cut (the mouth's inner bag and the eye sockets are closed).
    e = np.sort(
        np.concatenate([skin.faces[:, [0, 1]], skin.faces[:, [1, 2]], skin.faces[:, [2, 0]]]), 1
    )
    edges, counts = np.unique(e, axis=0, return_counts=True)
    assert counts.max() == 2
    border = edges[counts == 1]
    assert np.ptp(skin.vertices[np.unique(border), 1]) < 0.04  # all of it around the neck
    assert (
        skin.vertices[np.unique(border), 1].max() < default_head.feature_points["2.1"].position[1]
    )


def test_feature_table_points_are_on_the_lips_they_name(default_head: FaceModel) -> None:
    fp = default_head.feature_points
    skin = default_head.meshes["skin"]
    where = makehuman.Hm08Index(makehuman.asset(), ("skin", "tongue"))
    for name, base in hm08.FEATURE_POINTS.items():
        mesh, local = where(base)
        assert fp[name].mesh == mesh and fp[name].vertex == local
    inner = set(skin.groups["inner_lip_contour"].tolist())
    outer = set(skin.groups["outer_lip_contour"].tolist())
    assert {fp[n].vertex for n in ("2.2", "2.3", "2.4", "2.5", "2.6", "2.7", "2.8", "2.9")} <= inner
    assert {
        fp[n].vertex for n in ("8.1", "8.2", "8.3", "8.4", "8.5", "8.6", "8.9", "8.10")
    } <= outer
    # The outer contour is the vermilion border: the lips mask falls through half there.
    lips_mask = makehuman.asset()["mask_lips"].astype(float) / 255
    ring = skin.groups["outer_lip_contour"]
    assert 0.2 < lips_mask[ring].mean() < 0.7
    assert lips_mask[skin.groups["inner_lip_contour"]].min() > 0.9
    # Left points are on the left (+x), mirrored by their right twins.
    for left, right in (("2.4", "2.5"), ("8.3", "8.4"), ("2.13", "2.14"), ("5.1", "5.2")):
        a, b = np.asarray(fp[left].position), np.asarray(fp[right].position)
        assert a[0] > 0.01 and np.allclose(a * [-1, 1, 1], b, atol=1e-6)
    # The nose tip is the most forward point of the face; the chin the lowest of the front.
    v = skin.vertices
    assert fp["9.3"].position[2] == pytest.approx(v[:, 2].max(), abs=1e-4)


def test_the_rows_of_the_inner_lip_run_corner_to_corner(default_head: FaceModel) -> None:
    skin = default_head.meshes["skin"]
    fp = default_head.feature_points
    up, lo = skin.groups["inner_lip_upper"], skin.groups["inner_lip_lower"]
    for row in (up, lo):
        assert row[0] == fp["2.5"].vertex and row[-1] == fp["2.4"].vertex
        assert np.all(np.diff(skin.vertices[row, 0]) > 0)  # right to left, monotonic
        e = zones.mesh_edges(skin.faces)
        edges = {tuple(x) for x in e.tolist()}
        assert all(tuple(sorted((int(a), int(b)))) in edges for a, b in itertools.pairwise(row))
    assert fp["2.2"].vertex in up and fp["2.3"].vertex in lo


def test_whole_head_is_framed_in_every_view(
    default_head: FaceModel, default_animator: Animator
) -> None:
    from face.render import Renderer

    verts = np.concatenate(
        [default_head.meshes[n].vertices for n in ("skin", "hair", "eye_left", "eye_right")]
    )
    neck = (
        default_head.meshes["skin"].vertices[:, 1]
        < default_head.feature_points["2.1"].position[1] - 0.01
    )
    head_only = np.concatenate(
        [default_head.meshes["skin"].vertices[~neck], default_head.meshes["hair"].vertices]
    )
    for view in ("front", "three_quarter", "profile"):
        with Renderer(default_head, 64, 48, view=view, animator=default_animator) as r:
            px = r.project(head_only)
            assert px[:, 0].min() > 0 and px[:, 0].max() < 64, view
            assert px[:, 1].min() > 0 and px[:, 1].max() < 48, view
            assert np.ptp(r.project(verts)[:, 1]) > 0.6 * 48  # and it is not a speck


def test_eyes_have_irises_and_sit_in_the_helper_sockets(default_head: FaceModel) -> None:
    arrays = makehuman.asset()
    for mesh, helper in (("eye_left", "eye_l"), ("eye_right", "eye_r")):
        eye = default_head.meshes[mesh]
        h = arrays[f"{helper}_vertices"]
        np.testing.assert_allclose(eye.vertices.mean(axis=0), h.mean(axis=0), atol=2e-4)
        colors = np.unique(np.round(eye.colors[:, :3], 2), axis=0)
        assert len(colors) >= 3  # sclera, iris and pupil
        front = eye.vertices[:, 2] > eye.vertices[:, 2].max() - 0.002
        assert eye.colors[front, :3].max(axis=1).min() < 0.1  # the pupil is at the front


def test_the_feature_file_document_example_is_valid_json_with_known_keys() -> None:
    import re

    from face import loader

    doc = (ROOT / "docs" / "feature-file.md").read_text(encoding="utf-8")
    example = json.loads(re.search(r"```json\n(.*?)```", doc, re.S).group(1))
    documented = set(re.findall(r"^\| `(\w+)`", doc, re.M))
    assert set(example) <= documented
    source = Path(loader.__file__).read_text() + "".join(
        (ROOT / "face" / f).read_text() for f in ("facefile.py", "featurefile.py", "mouth_prep.py")
    )
    for key in documented:
        assert f'"{key}"' in source, key  # every documented key is one the loader reads
