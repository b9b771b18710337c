"""A saved face: what :func:`save_face` writes and :func:`face.loader.load_face` reads back.

A face is a feature file (JSON; ``docs/feature-file.md`` documents every key) beside one PLY
per mesh. Beyond what a user writes by hand, a saved head carries what the loader would
otherwise derive, so it loads back to the same head: ``rest`` (feature-point shifts at rest),
``offsets`` (the expression layer's per-vertex displacements), ``rotations`` (the gaze),
``attachments`` (meshes riding on others) and ``groups`` (named vertex sets, e.g. the inner
lip ``contours``); and it turns off the loader's own closing, pressing and default parts
(``neutral_gap`` 0, ``lip_press`` 0, ``default_cavity`` and ``default_teeth`` false).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from scipy.sparse import csr_matrix

from face.model import Attachment, FaceModel, Rotation, Vec3, VertexOffset, vec3
from synthesis.types import PARAMETERS


def read_extras(spec: dict[str, Any], scale: float) -> dict[str, Any]:
    """The saved-head keys of a feature file: rest, offsets, rotations, attachments, groups.

    Lengths are multiplied by ``scale`` (the file's units); malformed entries raise
    ``ValueError`` naming the key.
    """
    rest: dict[str, Vec3] = {
        f: vec3(np.asarray(d, dtype=np.float64) * scale) for f, d in spec.get("rest", {}).items()
    }
    offsets: dict[str, tuple[VertexOffset, ...]] = {}
    for param, items in spec.get("offsets", {}).items():
        try:
            offsets[param] = tuple(
                VertexOffset(
                    str(o["mesh"]),
                    np.asarray(o["index"], dtype=np.int64),
                    np.asarray(o["delta"], dtype=np.float64).reshape(-1, 3) * scale,
                )
                for o in items
            )
        except (KeyError, TypeError) as exc:
            raise ValueError(
                f"offsets of {param!r}: each needs mesh, index and delta ({exc})"
            ) from None
    rotations = []
    for i, r in enumerate(spec.get("rotations", [])):
        try:
            rotations.append(
                Rotation(
                    vec3(np.asarray(r["pivot"], dtype=np.float64) * scale),
                    vec3(r["axis"]),
                    math.radians(float(r["max_angle_deg"])),
                    tuple(r["meshes"]),
                    str(r["parameter"]),
                )
            )
        except (KeyError, TypeError) as exc:
            raise ValueError(
                f"rotation {i}: needs pivot, axis, max_angle_deg, meshes, parameter ({exc})"
            ) from None
    attachments = []
    for i, a in enumerate(spec.get("attachments", [])):
        try:
            shape = (int(a["rows_of"]), int(a["cols_of"]))
            w = csr_matrix((a["weights"], (a["rows"], a["cols"])), shape=shape)
            attachments.append(Attachment(str(a["mesh"]), str(a["parent"]), w))
        except (KeyError, TypeError) as exc:
            raise ValueError(
                f"attachment {i}: needs mesh, parent, rows, cols, weights ({exc})"
            ) from None
    groups = {
        mesh: {g: np.asarray(idx, dtype=np.int64) for g, idx in table.items()}
        for mesh, table in spec.get("groups", {}).items()
    }
    return {
        "rest": rest,
        "offsets": offsets,
        "rotations": tuple(rotations),
        "attachments": tuple(attachments),
        "groups": groups,
    }


def save_face(head: FaceModel, directory: str | Path) -> Path:
    """Write ``head`` as PLY meshes plus ``features.json`` under ``directory``; returns the JSON.

    The files load back with :func:`load_face` to the same head (a starting point for a
    user's own head: edit the JSON, replace the meshes).
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    meshes = {}
    for name, part in head.meshes.items():
        colors = None
        if part.colors is not None:
            colors = np.clip(np.round(part.colors * 255), 0, 255).astype(np.uint8)
        tm = trimesh.Trimesh(part.vertices, part.faces, vertex_colors=colors, process=False)
        tm.export(str(out / f"{name}.ply"))
        m = part.material
        meshes[name] = {
            "file": f"{name}.ply",
            "color": list(m.base_color),
            "roughness": m.roughness,
            "double_sided": m.double_sided,
        }
    spec: dict[str, Any] = {
        "name": head.name,
        "units": "m",
        "meshes": meshes,
        "feature_points": {
            n: (
                {"mesh": fp.mesh, "vertex": fp.vertex}
                if fp.vertex is not None
                else {"mesh": fp.mesh, "position": list(fp.position)}
            )
            for n, fp in head.feature_points.items()
        },
        "curves": [
            {
                "name": c.name,
                "mesh": c.mesh,
                "points": list(c.points),
                "kind": c.kind,
                "zone_size": c.zone_size,
                "weight": c.weight,
            }
            for c in head.curves
        ],
        "basis": {p: {f: list(d) for f, d in table.items()} for p, table in head.basis.items()},
        "parameters": list(head.parameters[len(PARAMETERS) :]),
        "overlap": {"c1": head.overlap.c1, "c2": head.overlap.c2},
    }
    if head.jaw is not None:
        spec["jaw"] = {
            "pivot": list(head.jaw.pivot),
            "axis": list(head.jaw.axis),
            "max_angle_deg": math.degrees(head.jaw.max_angle),
            "meshes": list(head.jaw.meshes),
        }
    if head.framing is not None:
        spec["framing"] = {"target": list(head.framing.target), "height": head.framing.height}
    skin = head.meshes.get("skin")
    if skin is not None and "inner_lip_upper" in skin.groups:
        spec["contours"] = {
            "inner_upper": skin.groups["inner_lip_upper"].tolist(),
            "inner_lower": skin.groups["inner_lip_lower"].tolist(),
        }
    spec.update(
        neutral_gap=0.0,
        lip_press=0.0,
        default_cavity=False,
        default_teeth=False,
        rest={f: list(d) for f, d in head.rest.items()},
        offsets={
            p: [
                {"mesh": o.mesh, "index": o.index.tolist(), "delta": o.delta.tolist()} for o in offs
            ]
            for p, offs in head.offsets.items()
        },
        rotations=[
            {
                "pivot": list(r.pivot),
                "axis": list(r.axis),
                "max_angle_deg": math.degrees(r.max_angle),
                "meshes": list(r.meshes),
                "parameter": r.parameter,
            }
            for r in head.rotations
        ],
        attachments=[_attachment(a) for a in head.attachments],
        groups={
            name: {g: idx.tolist() for g, idx in part.groups.items()}
            for name, part in head.meshes.items()
            if part.groups
        },
    )
    path = out / "features.json"
    path.write_text(json.dumps(spec, indent=1), encoding="utf-8")
    return path


def _attachment(a: Attachment) -> dict[str, Any]:
    w = a.weights.tocoo()
    return {
        "mesh": a.mesh,
        "parent": a.parent,
        "rows_of": int(w.shape[0]),
        "cols_of": int(w.shape[1]),
        "rows": w.row.tolist(),
        "cols": w.col.tolist(),
        "weights": w.data.tolist(),
    }
