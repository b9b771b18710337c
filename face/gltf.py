"""The head as glTF 2.0 (binary ``.glb``): meshes, one named morph target per parameter.

The animator's precomputed linear map is ``V + A @ params`` per mesh (then the jaw's rigid
rotation of the meshes it carries). Here each column of ``A`` becomes a morph target named
after its parameter (``mesh.extras.targetNames``, which three.js reads into
``morphTargetDictionary``), so a viewer deforms the head exactly as
:meth:`face.animator.Animator.deform` does by setting the morph weights to the parameter
values. Rigid rotations (the jaw, each eye's gaze) are not linearized: the meshes they turn hang
under one hinge node per rotation, nested in the order ``deform`` applies them (jaw first);
parameter value 1 turns a hinge by ``max_angle`` about ``axis`` through ``pivot``, which its
``extras`` give with the parameter, and an animation named after the parameter keys the
rotation at values 0 and 1 (LINEAR rotation is a slerp, exact about one axis).

The columns of ``A`` are read through the animator's public ``deform`` (each parameter at 1
against all at 0, the rotations it drives undone), so any head whose deform is linear apart
from its rotations exports exactly. :func:`head_gltf` measures what the morph
targets miss at random parameter vectors and states it in the scene's
``extras.linearization_error_m`` (0 up to float32 rounding for a linear head).

Coordinates stay the head's: metres, y up, the face looking along +z, as glTF expects.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from face.animator import Animator
from face.model import FaceModel, Material, MeshPart, Rotation

FloatArray = NDArray[np.float64]

ERROR_SAMPLES = 8
"""Random parameter vectors at which the export checks itself against ``deform``."""

_FLOAT, _UINT, _UBYTE = 5126, 5125, 5121
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963


def rotations(head: FaceModel) -> list[Rotation]:
    """The head's rigid rotations in the order ``deform`` applies them (jaw first)."""
    return ([head.jaw] if head.jaw is not None else []) + list(head.rotations)


def linear_map(animator: Animator) -> tuple[dict[str, FloatArray], dict[str, FloatArray]]:
    """Per mesh the rest vertices (n, 3) and the offsets (k, n, 3) each parameter at 1 adds
    before the rigid rotations (whose effect on that parameter's own meshes is undone)."""
    names = animator.parameters
    k = len(names)
    rest = animator.deform(np.zeros(k))
    out = {name: np.zeros((k, len(v), 3)) for name, v in rest.items()}
    rots = rotations(animator.head)
    for q in range(k):
        unit = np.zeros(k)
        unit[q] = 1.0
        for name, verts in animator.deform(unit).items():
            for rot in reversed([r for r in rots if r.parameter == names[q] and name in r.meshes]):
                p0 = np.asarray(rot.pivot)
                verts = p0 + (verts - p0) @ rot.matrix(1.0)  # p = p0 + R^T (p' - p0)
            out[name][q] = verts - rest[name]
    return {n: np.asarray(v, dtype=np.float64) for n, v in rest.items()}, out


def vertex_normals(vertices: FloatArray, faces: NDArray[np.int64]) -> NDArray[np.float32]:
    """Area-weighted unit vertex normals (n, 3) (faces counter-clockwise from outside)."""
    tri = vertices[faces]
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals = np.zeros_like(vertices)
    for corner in range(3):
        np.add.at(normals, faces[:, corner], face_n)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    return normals.astype(np.float32)


def _quaternion(axis: tuple[float, float, float], angle: float) -> list[float]:
    s = math.sin(angle / 2.0)
    return [axis[0] * s, axis[1] * s, axis[2] * s, math.cos(angle / 2.0)]


class _Writer:
    """Accumulates binary chunks, buffer views and accessors of one glTF buffer."""

    def __init__(self) -> None:
        self.blob = bytearray()
        self.views: list[dict[str, Any]] = []
        self.accessors: list[dict[str, Any]] = []

    def add(
        self,
        data: np.ndarray,
        kind: str,
        component: int,
        target: int | None = None,
        normalized: bool = False,
        bounds: bool = False,
    ) -> int:
        raw = np.ascontiguousarray(data).tobytes()
        while len(self.blob) % 4:
            self.blob.append(0)
        view: dict[str, Any] = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(raw)}
        if target is not None:
            view["target"] = target
        self.blob.extend(raw)
        self.views.append(view)
        count = data.shape[0] if kind != "SCALAR" or data.ndim == 1 else data.size
        accessor: dict[str, Any] = {
            "bufferView": len(self.views) - 1,
            "componentType": component,
            "count": int(count if kind != "SCALAR" else data.size),
            "type": kind,
        }
        if normalized:
            accessor["normalized"] = True
        if bounds:
            flat = data.reshape(data.shape[0], -1) if kind != "SCALAR" else data.reshape(-1, 1)
            accessor["min"] = [float(x) for x in flat.min(axis=0)]
            accessor["max"] = [float(x) for x in flat.max(axis=0)]
        self.accessors.append(accessor)
        return len(self.accessors) - 1


def head_gltf(
    head: FaceModel, animator: Animator | None = None, seed: int = 0, arkit: bool = False
) -> dict[str, Any]:
    """The glTF JSON (dict) and, under ``"_blob"``, its binary buffer, for ``head``.

    With ``arkit`` the default head's 52 Face Units follow the parameters' morph targets on
    the meshes they move, named by their ARKit names (:mod:`face.arkit`), and the scene's
    ``extras.arkit_map`` gives the weights of each parameter."""
    anim = animator or Animator(head)
    rest, deltas = linear_map(anim)
    names = anim.parameters
    units: dict[str, FloatArray] = {}
    if arkit:
        from face.arkit import face_units

        units = face_units(head)
    w = _Writer()
    materials: list[dict[str, Any]] = []
    meshes: list[dict[str, Any]] = []
    nodes: list[dict[str, Any]] = []
    rots = rotations(head)
    chains: dict[tuple[int, ...], list[int]] = {}  # rotations a mesh goes through -> nodes
    for name, part in head.meshes.items():
        materials.append(_material(name, part.material))
        mesh = _mesh(w, name, part, rest[name], deltas[name], names, units.get(name))
        mesh["primitives"][0]["material"] = len(materials) - 1
        meshes.append(mesh)
        nodes.append({"name": name, "mesh": len(meshes) - 1})
        chain = tuple(i for i, r in enumerate(rots) if name in r.meshes)
        chains.setdefault(chain, []).append(len(nodes) - 1)
    top = list(chains.pop((), []))
    hinges = _hinge_nodes(head, rots, chains, nodes, top)
    animations = _hinge_animations(w, hinges)
    nodes.append({"name": head.name, "children": top})
    extras: dict[str, Any] = {
        "parameters": list(names),
        "head": head.name,
        "linearization_error_m": morph_error(head, anim, rest, deltas, seed),
        "size_m": head_size(head),
    }
    if arkit:
        from face.arkit import fit_arkit_map

        extras["arkit_map"] = fit_arkit_map(head, animator=anim).to_dict()
    if head.framing is not None:
        extras["framing"] = {"target": list(head.framing.target), "height": head.framing.height}
    gltf: dict[str, Any] = {
        "asset": {"version": "2.0", "generator": "talkinghead face.gltf"},
        "scene": 0,
        "scenes": [{"name": head.name, "nodes": [len(nodes) - 1], "extras": extras}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "accessors": w.accessors,
        "bufferViews": w.views,
        "buffers": [{"byteLength": len(w.blob)}],
        "_blob": bytes(w.blob),
    }
    if animations:
        gltf["animations"] = animations
    return gltf


def head_size(head: FaceModel) -> float:
    """The diagonal of the head's bounding box, metres (the scale errors are stated against)."""
    allv = np.concatenate([m.vertices for m in head.meshes.values()])
    return float(np.linalg.norm(allv.max(axis=0) - allv.min(axis=0)))


def morph_deform(
    head: FaceModel, rest: dict[str, FloatArray], deltas: dict[str, FloatArray], params: FloatArray
) -> dict[str, FloatArray]:
    """What a glTF viewer shows for ``params``: morph targets, then the hinges in order."""
    out = {}
    rots = rotations(head)
    for name in head.meshes:
        verts = rest[name] + np.tensordot(params, deltas[name], axes=1)
        for rot in rots:
            if name in rot.meshes:
                verts = rot.rotate(verts, float(params[head.parameters.index(rot.parameter)]))
        out[name] = verts
    return out


def morph_error(
    head: FaceModel,
    anim: Animator,
    rest: dict[str, FloatArray],
    deltas: dict[str, FloatArray],
    seed: int = 0,
) -> float:
    """Largest vertex distance (m) between morph targets and ``deform`` at random vectors."""
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(ERROR_SAMPLES):
        p = rng.uniform(-0.2, 1.0, len(anim.parameters))
        ref = anim.deform(p)
        mine = morph_deform(head, rest, deltas, p)
        for name in ref:
            worst = max(worst, float(np.max(np.linalg.norm(ref[name] - mine[name], axis=1))))
    return worst


def encode_glb(doc: dict[str, Any]) -> bytes:
    """A :func:`head_gltf` document (JSON plus ``"_blob"``) as .glb bytes."""
    import json
    import struct

    doc = dict(doc)
    blob = doc.pop("_blob")
    text = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    blob += b"\0" * (-len(blob) % 4)
    total = 12 + 8 + len(text) + 8 + len(blob)
    return b"".join(
        [
            struct.pack("<4sII", b"glTF", 2, total),
            struct.pack("<I4s", len(text), b"JSON"),
            text,
            struct.pack("<I4s", len(blob), b"BIN\0"),
            blob,
        ]
    )


def gltf_bytes(head: FaceModel, animator: Animator | None = None, arkit: bool = False) -> bytes:
    """``head`` as a binary glTF (.glb) (with the ARKit morph targets if ``arkit``)."""
    return encode_glb(head_gltf(head, animator, arkit=arkit))


def write_gltf(
    path: str | Path, head: FaceModel, animator: Animator | None = None, arkit: bool = False
) -> dict[str, Any]:
    """Write ``head`` to ``path`` (.glb); returns the path, size and the scene's extras."""
    doc = head_gltf(head, animator, arkit=arkit)
    data = encode_glb(doc)
    Path(path).write_bytes(data)
    return {"path": str(path), "bytes": len(data), **doc["scenes"][0]["extras"]}


def _material(name: str, m: Material) -> dict[str, Any]:
    return {
        "name": name,
        "pbrMetallicRoughness": {
            "baseColorFactor": list(m.base_color),
            "metallicFactor": m.metallic,
            "roughnessFactor": m.roughness,
        },
        "doubleSided": m.double_sided,
    }


def _mesh(
    w: _Writer,
    name: str,
    part: MeshPart,
    verts: FloatArray,
    deltas: FloatArray,
    names: Sequence[str],
    units: FloatArray | None,
) -> dict[str, Any]:
    """One glTF mesh (its primitive's material left to the caller): positions, normals,
    colours, indices, a morph target per parameter that moves it, then its Face Units."""
    # A parameter moves a mesh if it shifts some vertex by more than float rounding.
    used = [q for q in range(len(names)) if np.abs(deltas[q]).max() > 1e-12]
    attributes = {
        "POSITION": w.add(verts.astype(np.float32), "VEC3", _FLOAT, _ARRAY_BUFFER, bounds=True),
        "NORMAL": w.add(vertex_normals(verts, part.faces), "VEC3", _FLOAT, _ARRAY_BUFFER),
    }
    if part.colors is not None:
        rgba = np.clip(np.rint(np.asarray(part.colors) * 255.0), 0, 255).astype(np.uint8)
        attributes["COLOR_0"] = w.add(rgba, "VEC4", _UBYTE, _ARRAY_BUFFER, normalized=True)
    indices = w.add(
        part.faces.astype(np.uint32).ravel(),
        "SCALAR",
        _UINT,
        _ELEMENT_ARRAY_BUFFER,
        bounds=True,
    )
    targets = [
        {"POSITION": w.add(deltas[q].astype(np.float32), "VEC3", _FLOAT, bounds=True)} for q in used
    ]
    target_names = [names[q] for q in used]
    if units is not None:
        from face.arkit import ARKIT_NAMES

        for k, unit in enumerate(units):
            if np.abs(unit).max() > 1e-9:
                targets.append(
                    {"POSITION": w.add(unit.astype(np.float32), "VEC3", _FLOAT, bounds=True)}
                )
                target_names.append(ARKIT_NAMES[k])
    primitive: dict[str, Any] = {
        "attributes": attributes,
        "indices": indices,
        "material": None,
        "mode": 4,
    }
    mesh: dict[str, Any] = {"name": name, "primitives": [primitive]}
    if targets:
        primitive["targets"] = targets
        mesh["weights"] = [0.0] * len(targets)
        mesh["extras"] = {"targetNames": target_names}
    return mesh


def _hinge_nodes(
    head: FaceModel,
    rots: Sequence[Rotation],
    chains: dict[tuple[int, ...], list[int]],
    nodes: list[dict[str, Any]],
    top: list[int],
) -> dict[str, list[tuple[int, Rotation]]]:
    """Append a pivot and a hinge node per rotation of each chain to ``nodes`` (innermost
    first), the outermost to ``top``; returns each parameter's hinge nodes."""
    hinges: dict[str, list[tuple[int, Rotation]]] = {}
    for chain, children in chains.items():
        inner = children
        for i in chain:  # innermost (applied first) to outermost
            rot = rots[i]
            pivot = [float(c) for c in rot.pivot]
            nodes.append(
                {
                    "name": f"{rot.parameter}_pivot",
                    "translation": [-c for c in pivot],
                    "children": inner,
                }
            )
            label = (
                "jaw_hinge" if rot is head.jaw else f"{rot.parameter}_hinge_{'_'.join(rot.meshes)}"
            )
            nodes.append(
                {
                    "name": label,
                    "translation": pivot,
                    "children": [len(nodes) - 1],
                    "extras": {
                        "parameter": rot.parameter,
                        "axis": list(rot.axis),
                        "max_angle": rot.max_angle,
                        "pivot": pivot,
                    },
                }
            )
            hinges.setdefault(rot.parameter, []).append((len(nodes) - 1, rot))
            inner = [len(nodes) - 1]
        top.extend(inner)
    return hinges


def _hinge_animations(
    w: _Writer, hinges: dict[str, list[tuple[int, Rotation]]]
) -> list[dict[str, Any]]:
    """One animation per rotation parameter: its hinges from rest (0) to max_angle (1)."""
    animations: list[dict[str, Any]] = []
    if hinges:
        times = w.add(np.array([0.0, 1.0], dtype=np.float32), "SCALAR", _FLOAT, bounds=True)
    for parameter, items in hinges.items():
        samplers, channels = [], []
        for node, rot in items:
            quats = np.array([[0.0, 0.0, 0.0, 1.0], _quaternion(rot.axis, rot.max_angle)])
            values = w.add(quats.astype(np.float32), "VEC4", _FLOAT)
            samplers.append({"input": times, "output": values, "interpolation": "LINEAR"})
            channels.append(
                {"sampler": len(samplers) - 1, "target": {"node": node, "path": "rotation"}}
            )
        animations.append({"name": parameter, "samplers": samplers, "channels": channels})
    return animations
