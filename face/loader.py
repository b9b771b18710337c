"""Loading a user's head: any mesh trimesh reads, plus a feature-point file (JSON).

The feature file says where the MPEG-4 feature points are, which curves run through them, how
the jaw turns and how the parameters move the points. A scanned head of a real speaker is
used this way, as in the paper. Its shape (all keys but ``feature_points`` optional)::

    {
      "name": "speaker-a",
      "units": "m",                          # or "cm" / "mm": scales every length below
      "meshes": {                             # extra mesh files, relative to this file
        "skin": {"file": "skin.ply", "roughness": 0.6, "color": [0.8, 0.6, 0.5, 1.0]},
        "lower_teeth": {"file": "lower.ply"}
      },
      "feature_points": {                     # a vertex index or a position on a mesh
        "8.2": {"mesh": "skin", "vertex": 1234},
        "2.3": {"mesh": "skin", "position": [0.0, -0.074, 0.093]}
      },
      "curves": [{"name": "outer_lip", "mesh": "skin", "kind": "closed",
                  "points": ["8.3", "8.5", "..."], "zone_size": 0.025, "weight": "gamma"}],
      "jaw": {"pivot": [0, -0.023, 0.002], "axis": [1, 0, 0], "max_angle_deg": 10,
              "meshes": ["lower_teeth"]},
      "basis": {"lip_opening": {"2.2": [0, 0.0036, 0], "2.3": [0, -0.0072, 0]}},
      "parameters": ["tongue_tip_raise"],     # extra parameters after the standard four
      "overlap": {"c1": 6.0, "c2": 3.6},
      "framing": {"target": [0, -0.037, 0.05], "height": 0.215},
      "open_mouth": false
    }

A mesh file given separately (``mesh=``, the CLI's ``--mesh``) is read as well: a single mesh
is named ``skin``, a scene (GLB) gives one mesh per named geometry. Meshes are read with
``process=False`` (and ``maintain_order`` for OBJ), so vertex indices are the file's own.

Scanned and tracked meshes usually close the mouth with faces that join the lips.
``open_mouth`` cuts the faces that span the inner lip contour (feature points 2.2-2.9), so the
lips part and influence zones cannot leak from one lip to the other; the head's ``notes`` say
how many faces were cut.
"""

from __future__ import annotations

import itertools
import json
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from numpy.typing import NDArray

from face.model import (
    Curve,
    FeaturePoint,
    Framing,
    Head,
    JawRotation,
    Material,
    MeshPart,
    Overlap,
    vec3,
)
from face.zones import mesh_edges
from synthesis.types import PARAMETERS

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
SNAP_EDGES = 4.0
"""A feature point given by position must lie within this many mean edge lengths of its mesh."""


def _read_mesh_file(path: Path, default_name: str) -> dict[str, trimesh.Trimesh]:
    if not path.is_file():
        raise ValueError(f"mesh file {path} does not exist")
    kwargs: dict[str, Any] = {"process": False}
    if path.suffix.lower() == ".obj":
        kwargs["maintain_order"] = True
    try:
        loaded = trimesh.load(str(path), **kwargs)
    except Exception as exc:  # trimesh raises many kinds for unreadable files
        raise ValueError(f"cannot read mesh file {path}: {exc}") from exc
    if isinstance(loaded, trimesh.Trimesh):
        return {default_name: loaded}
    if isinstance(loaded, trimesh.Scene):
        out: dict[str, trimesh.Trimesh] = {}
        for node in loaded.graph.nodes_geometry:
            transform, geom_name = loaded.graph[node]
            geom = loaded.geometry[geom_name]
            if not isinstance(geom, trimesh.Trimesh):
                continue
            mesh = geom.copy()
            mesh.apply_transform(transform)
            out[str(geom_name)] = mesh
        if not out:
            raise ValueError(f"mesh file {path} holds no triangle meshes")
        return out
    raise ValueError(
        f"mesh file {path} is not a triangle mesh (trimesh read a {type(loaded).__name__})"
    )


def _colors(mesh: trimesh.Trimesh) -> NDArray[np.float32] | None:
    visual = getattr(mesh, "visual", None)
    if visual is None or getattr(visual, "kind", None) != "vertex":
        return None
    c = np.asarray(visual.vertex_colors, dtype=np.float32)
    if c.shape != (len(mesh.vertices), 4):
        return None
    return np.asarray(c / 255.0, dtype=np.float32)


def _vec(value: Any, what: str, n: int = 3) -> tuple[float, ...]:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be {n} numbers, got {value!r}") from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be {n} finite numbers, got {value!r}")
    return tuple(float(c) for c in arr)


def _require(obj: Any, key: str, what: str) -> Any:
    if not isinstance(obj, dict) or key not in obj:
        raise ValueError(f"{what} needs a {key!r} entry")
    return obj[key]


def load_head(
    features: str | Path, mesh: str | Path | None = None, *, open_mouth: bool | None = None
) -> Head:
    """Read a head from a feature-point JSON file and its meshes (see the module docstring).

    Every problem raises ``ValueError`` naming the file and the offending entry: an unknown
    mesh name, a missing feature point, a curve with too few points, a curve that would tie
    the lips together across the mouth, a feature point far from its mesh. ``open_mouth``
    overrides the file's ``open_mouth``.
    """
    fpath = Path(features)
    try:
        spec = json.loads(fpath.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"cannot read feature file {fpath}: {exc.strerror}") from exc
    except json.JSONDecodeError as exc:
        raise ValueError(f"feature file {fpath} is not valid JSON: {exc}") from exc
    try:
        return _build(spec, fpath, Path(mesh) if mesh is not None else None, open_mouth)
    except ValueError as exc:
        raise ValueError(f"{fpath}: {exc}") from None


def _build(spec: Any, fpath: Path, mesh_path: Path | None, open_mouth: bool | None) -> Head:
    if not isinstance(spec, dict):
        raise ValueError("the top level must be a JSON object")
    units = spec.get("units", "m")
    if units not in UNITS:
        raise ValueError(f"units must be one of {sorted(UNITS)}, got {units!r}")
    scale = UNITS[units]
    raw: dict[str, trimesh.Trimesh] = {}
    mesh_specs = spec.get("meshes", {})
    if not isinstance(mesh_specs, dict):
        raise ValueError("'meshes' must map mesh names to {'file': ...}")
    if mesh_path is not None:
        raw.update(_read_mesh_file(mesh_path, "skin"))
    for name, ms in mesh_specs.items():
        if isinstance(ms, dict) and "file" in ms:
            got = _read_mesh_file(fpath.parent / str(ms["file"]), name)
            raw[name] = got[name] if name in got else next(iter(got.values()))
    if not raw:
        raise ValueError("no meshes: give a mesh file (--mesh) or 'meshes' entries with 'file'")

    meshes: dict[str, MeshPart] = {}
    for name, tm in raw.items():
        ms = mesh_specs.get(name, {}) if isinstance(mesh_specs.get(name, {}), dict) else {}
        rgba = _vec(ms["color"], f"mesh {name!r} color", 4) if "color" in ms else (1.0,) * 4
        color = (rgba[0], rgba[1], rgba[2], rgba[3])
        material = Material(
            base_color=color,
            roughness=float(ms.get("roughness", 0.6)),
            double_sided=bool(ms.get("double_sided", False)),
        )
        verts = np.asarray(tm.vertices, dtype=np.float64) * scale
        meshes[name] = MeshPart(
            name, verts, np.asarray(tm.faces, dtype=np.int64), _colors(tm), material
        )

    fps_spec = _require(spec, "feature_points", "the feature file")
    if not isinstance(fps_spec, dict) or not fps_spec:
        raise ValueError(
            "'feature_points' must map names to {'mesh': ..., 'vertex' or 'position': ...}"
        )
    points: dict[str, FeaturePoint] = {}
    for name, fs in fps_spec.items():
        mname = _require(fs, "mesh", f"feature point {name!r}")
        if mname not in meshes:
            raise ValueError(
                f"feature point {name!r}: unknown mesh {mname!r}; the meshes are {sorted(meshes)}"
            )
        part = meshes[mname]
        if "vertex" in fs:
            vi = fs["vertex"]
            if not isinstance(vi, int) or not 0 <= vi < part.n_vertices:
                raise ValueError(
                    f"feature point {name!r}: vertex {vi!r} is not an index into mesh "
                    f"{mname!r} (0..{part.n_vertices - 1})"
                )
            points[name] = FeaturePoint(name, mname, vec3(part.vertices[vi]), vertex=vi)
        elif "position" in fs:
            pos = np.asarray(_vec(fs["position"], f"feature point {name!r} position")) * scale
            d = np.linalg.norm(part.vertices - pos, axis=1)
            vi = int(np.argmin(d))
            edge = _mean_edge(part)
            if d[vi] > SNAP_EDGES * edge:
                raise ValueError(
                    f"feature point {name!r} at {pos.tolist()} is {d[vi]:.4g} m from mesh "
                    f"{mname!r} "
                    f"(its edges are about {edge:.2g} m); check the units or the mesh name"
                )
            points[name] = FeaturePoint(name, mname, vec3(part.vertices[vi]), vertex=vi)
        else:
            raise ValueError(f"feature point {name!r} needs 'vertex' or 'position'")

    curves = []
    for i, cs in enumerate(spec.get("curves", [])):
        what = f"curve {cs.get('name', i)!r}" if isinstance(cs, dict) else f"curve {i}"
        for key in ("name", "mesh", "points", "kind", "zone_size"):
            _require(cs, key, what)
        curves.append(
            Curve(
                str(cs["name"]),
                str(cs["mesh"]),
                tuple(cs["points"]),
                str(cs["kind"]),
                float(cs["zone_size"]) * scale,
                str(cs.get("weight", "alpha")),
            )
        )

    jaw = None
    if "jaw" in spec:
        js = spec["jaw"]
        for key in ("pivot", "axis", "max_angle_deg", "meshes"):
            _require(js, key, "jaw")
        jaw = JawRotation(
            pivot=vec3(np.asarray(_vec(js["pivot"], "jaw pivot")) * scale),
            axis=vec3(_vec(js["axis"], "jaw axis")),
            max_angle=math.radians(float(js["max_angle_deg"])),
            meshes=tuple(js["meshes"]),
        )
    basis = {
        p: {
            f: vec3(np.asarray(_vec(d, f"basis {p!r} point {f!r}")) * scale)
            for f, d in table.items()
        }
        for p, table in spec.get("basis", {}).items()
    }
    extras = tuple(spec.get("parameters", ()))
    ov = spec.get("overlap", {})
    framing = None
    if "framing" in spec:
        fr = spec["framing"]
        framing = Framing(
            vec3(np.asarray(_vec(_require(fr, "target", "framing"), "framing target")) * scale),
            float(_require(fr, "height", "framing")) * scale,
        )
    notes: list[str] = [f"loaded from {fpath}"]
    want_open = spec.get("open_mouth", False) if open_mouth is None else open_mouth
    if want_open:
        if "skin" not in meshes:
            raise ValueError("open_mouth needs a mesh named 'skin'")
        meshes["skin"], cut = open_mouth_cut(meshes["skin"], points)
        note = f"open_mouth: cut {cut} faces that joined the lips across the inner lip contour"
        notes.append(note)
        log.info(note)
    return Head(
        name=str(spec.get("name", fpath.stem)),
        meshes=meshes,
        feature_points=points,
        curves=tuple(curves),
        basis=basis,
        jaw=jaw,
        overlap=Overlap(float(ov.get("c1", Overlap.c1)), float(ov.get("c2", Overlap.c2))),
        parameters=PARAMETERS + extras,
        framing=framing,
        notes=tuple(notes),
    )


def _mean_edge(part: MeshPart) -> float:
    e = mesh_edges(part.faces)
    return float(np.mean(np.linalg.norm(part.vertices[e[:, 0]] - part.vertices[e[:, 1]], axis=1)))


MOUTH_POINTS = ("2.2", "2.3", "2.4", "2.5", "2.6", "2.7", "2.8", "2.9")


def open_mouth_cut(part: MeshPart, points: dict[str, FeaturePoint]) -> tuple[MeshPart, int]:
    """Remove the faces of ``part`` that span the inner lip contour; returns (mesh, faces cut).

    The lip line runs corner 2.4 - midpoints of (2.6, 2.8), (2.2, 2.3), (2.7, 2.9) - corner
    2.5. A face is cut when it lies within a few edge lengths of that line, between the
    corners, and has corners on both sides of it (above and below, seen along the line's
    normal). Vertices stay, so indices and feature points stay valid.
    """
    missing = [p for p in MOUTH_POINTS if p not in points]
    if missing:
        raise ValueError(
            f"open_mouth needs the inner lip feature points {MOUTH_POINTS}; missing {missing}"
        )
    P = {k: np.asarray(points[k].position) for k in MOUTH_POINTS}
    line = np.array(
        [
            P["2.4"],
            (P["2.6"] + P["2.8"]) / 2,
            (P["2.2"] + P["2.3"]) / 2,
            (P["2.7"] + P["2.9"]) / 2,
            P["2.5"],
        ]
    )
    across = P["2.4"] - P["2.5"]
    width = float(np.linalg.norm(across))
    x_hat = across / width
    upper = (P["2.2"] + P["2.6"] + P["2.7"]) / 3 - (P["2.3"] + P["2.8"] + P["2.9"]) / 3
    up = upper - x_hat * (upper @ x_hat)
    y_hat = (
        up / np.linalg.norm(up) if np.linalg.norm(up) > 1e-9 * width else np.array([0.0, 1.0, 0.0])
    )
    y_hat = y_hat - x_hat * (y_hat @ x_hat)
    y_hat /= np.linalg.norm(y_hat)
    v = part.vertices
    origin = line[-1]
    lx = (line - origin) @ x_hat
    ly = (line - origin) @ y_hat
    order = np.argsort(lx)
    vx = (v - origin) @ x_hat
    vy = (v - origin) @ y_hat - np.interp(vx, lx[order], ly[order])
    # Distance to the lip line, to keep to the faces at the lips (not an inner mouth bag).
    seg_d = np.full(len(v), np.inf)
    for a, b in itertools.pairwise(line):
        ab = b - a
        t = np.clip((v - a) @ ab / (ab @ ab), 0.0, 1.0)
        seg_d = np.minimum(seg_d, np.linalg.norm(v - (a + t[:, None] * ab), axis=1))
    reach = 3.0 * _mean_edge(part)
    near = seg_d < reach
    f = part.faces
    inside = (vx[f] >= -1e-9 * width).all(axis=1) & (vx[f] <= width * (1 + 1e-9)).all(axis=1)
    straddle = (vy[f] >= 0).any(axis=1) & (vy[f] < 0).any(axis=1)
    cut = near[f].all(axis=1) & inside & straddle
    kept = f[~cut]
    out = MeshPart(part.name, part.vertices, kept, part.colors, part.material, dict(part.groups))
    return out, int(cut.sum())


def save_head(head: Head, directory: str | Path) -> Path:
    """Write ``head`` as PLY meshes plus ``features.json`` under ``directory``; returns the JSON.

    The files load back with :func:`load_head` to the same head (a starting point for a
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
    path = out / "features.json"
    path.write_text(json.dumps(spec, indent=1), encoding="utf-8")
    return path
