"""glTF export: the file pygltflib reads back deforms like the project's own ``deform``.

The reader here is independent of :mod:`face.gltf`: it decodes accessors with pygltflib and
numpy, applies the morph weights, and takes the jaw hinge's rotation from the file's own
animation (a slerp between its two keyed quaternions) and the node translations.
"""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pygltflib
import pytest

from face import Animator, load_default_face
from face.gltf import gltf_bytes

pytestmark = pytest.mark.slow

_DTYPES = {5126: np.float32, 5125: np.uint32, 5121: np.uint8}
_WIDTH = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}


@pytest.fixture(scope="module")
def exported() -> tuple[pygltflib.GLTF2, Animator]:
    head = load_default_face()
    anim = Animator(head)
    return pygltflib.GLTF2.load_from_bytes(gltf_bytes(head, anim)), anim


def accessor(g: pygltflib.GLTF2, index: int) -> np.ndarray:
    acc = g.accessors[index]
    view = g.bufferViews[acc.bufferView]
    blob = g.binary_blob()
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    width = _WIDTH[acc.type]
    dtype = np.dtype(_DTYPES[acc.componentType])
    data = np.frombuffer(blob, dtype=dtype, count=acc.count * width, offset=start)
    return data.reshape(acc.count, width) if width > 1 else data


def quat_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def slerp(q0: np.ndarray, q1: np.ndarray, t: float) -> np.ndarray:
    omega = np.arccos(np.clip(np.dot(q0, q1), -1.0, 1.0))
    if omega < 1e-12:
        return q0
    return (np.sin((1 - t) * omega) * q0 + np.sin(t * omega) * q1) / np.sin(omega)


def viewer_vertices(g: pygltflib.GLTF2, params: dict[str, float]) -> dict[str, np.ndarray]:
    """What a glTF viewer shows: morph weights = parameter values, the jaw animation at t."""
    rotations: dict[int, np.ndarray] = {}
    for anim in g.animations:
        for channel in anim.channels:
            sampler = anim.samplers[channel.sampler]
            times = accessor(g, sampler.input)
            quats = accessor(g, sampler.output).astype(np.float64)
            assert sampler.interpolation == "LINEAR" and list(times) == [0.0, 1.0]
            assert channel.target.path == "rotation"
            t = params[anim.name]
            rotations[channel.target.node] = slerp(quats[0], quats[1], t)

    out: dict[str, np.ndarray] = {}

    def walk(index: int, rot: np.ndarray, trans: np.ndarray) -> None:
        node = g.nodes[index]
        local_t = np.array(node.translation or [0.0, 0.0, 0.0])
        local_r = quat_matrix(rotations.get(index, np.array(node.rotation or [0, 0, 0, 1.0])))
        # world = parent(T * R * x): x -> rot @ (local_t + local_r @ x) + trans
        new_rot, new_trans = rot @ local_r, rot @ local_t + trans
        if node.mesh is not None:
            mesh = g.meshes[node.mesh]
            prim = mesh.primitives[0]
            verts = accessor(g, prim.attributes.POSITION).astype(np.float64)
            names = (mesh.extras or {}).get("targetNames", [])
            for target, name in zip(prim.targets or [], names, strict=True):
                verts = verts + params[name] * accessor(g, target["POSITION"]).astype(np.float64)
            out[mesh.name] = verts @ new_rot.T + new_trans
        for child in node.children or []:
            walk(child, new_rot, new_trans)

    for root in g.scenes[g.scene].nodes:
        walk(root, np.eye(3), np.zeros(3))
    return out


def test_morph_targets_are_named_by_parameter(exported: tuple[pygltflib.GLTF2, Animator]) -> None:
    g, anim = exported
    assert g.asset.version == "2.0"
    names = {n for m in g.meshes for n in (m.extras or {}).get("targetNames", [])}
    assert names == set(anim.parameters)  # every parameter has a morph target somewhere
    skin = next(m for m in g.meshes if m.name == "skin")
    assert {"lip_opening", "jaw_rotation"} <= set(skin.extras["targetNames"])
    assert len(skin.primitives[0].targets) == len(skin.extras["targetNames"])
    hinge = next(n for n in g.nodes if n.name == "jaw_hinge")
    assert hinge.extras["parameter"] == "jaw_rotation"
    # one keyed hinge per rigid rotation of the head (the jaw, each eye's gaze)
    head = anim.head
    rigid = ([head.jaw] if head.jaw else []) + list(head.rotations)
    assert {a.name for a in g.animations} == {r.parameter for r in rigid}
    assert sum(len(a.channels) for a in g.animations) == len(rigid)


def test_morphs_match_deform_at_random_vectors(exported: tuple[pygltflib.GLTF2, Animator]) -> None:
    g, anim = exported
    extras = g.scenes[0].extras
    size = extras["size_m"]
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(6):
        p = rng.uniform(-0.3, 1.0, len(anim.parameters))
        ref = anim.deform(p)
        mine = viewer_vertices(g, dict(zip(anim.parameters, p, strict=True)))
        assert set(mine) == set(ref)
        for name in ref:
            worst = max(worst, float(np.max(np.linalg.norm(mine[name] - ref[name], axis=1))))
    assert worst <= 1e-5 * size
    # the stated bound is what the export itself measured (exact here: float32 rounding)
    assert extras["linearization_error_m"] <= 1e-5 * size


def test_jaw_moves_only_through_its_hinge(exported: tuple[pygltflib.GLTF2, Animator]) -> None:
    # Counter-check that the comparison above can fail: ignoring the hinge's rotation leaves
    # the lower teeth where they were, far from where deform puts them.
    g, anim = exported
    p = np.zeros(len(anim.parameters))
    p[anim.parameters.index("jaw_rotation")] = 1.0
    ref = anim.deform(p)["lower_teeth"]
    g = copy.deepcopy(g)
    g.animations = []
    still = viewer_vertices(g, {n: 0.0 for n in anim.parameters})["lower_teeth"]
    assert np.max(np.linalg.norm(still - ref, axis=1)) > 1e-3


def test_export_command_writes_a_loadable_file(tmp_path: Path) -> None:
    out = tmp_path / "head.glb"
    proc = subprocess.run(
        [sys.executable, "-m", "talkinghead", "export", "--gltf", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    assert info["bytes"] == out.stat().st_size
    import trimesh

    scene = trimesh.load(out)
    assert {"skin", "lower_teeth"} <= set(scene.geometry)
    bad = subprocess.run(
        [sys.executable, "-m", "talkinghead", "export", "--gltf", str(tmp_path / "x.obj")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and "OUT.glb" in bad.stderr and "Traceback" not in bad.stderr
