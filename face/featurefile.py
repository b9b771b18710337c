"""Step 1 of loading a face: the feature file (JSON, or a preset's dict) parsed and checked.

:func:`parse_feature_file` turns the file's object into a :class:`FeatureSpec`: the units and
scale, the meshes (read from the files the file names, plus the one given separately), the
feature points snapped to their vertices, the curves, the basis, the jaw, the framing, the
overlap and the saved-head extras (:func:`face.facefile.read_extras`), every length in metres.
Nothing of the mouth is touched here (:mod:`face.mouth_prep` does that); the keys it reads
(``open_mouth``, ``neutral_gap``, ``lip_press``, ``default_cavity``, ``default_teeth``,
``contours``) stay in :attr:`FeatureSpec.raw`.

Problems in a mesh raise :class:`MeshFileError` naming the mesh file, problems in the
features ``ValueError`` (the loader prefixes the features file); what is suspicious but
usable is logged as a warning and kept in :attr:`FeatureSpec.notes`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from numpy.typing import NDArray

from face import facefile, mouth
from face.model import (
    Curve,
    FeaturePoint,
    Framing,
    JawRotation,
    Material,
    MeshPart,
    Overlap,
    Vec3,
    vec3,
)
from synthesis.inputs import problem

log = logging.getLogger("face.loader")  # the loader's warnings, wherever they are found

__all__ = [
    "FeatureSpec",
    "MeshFileError",
    "parse_feature_file",
    "parse_jaw",
    "read_mesh_file",
]

UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
SKIN_TONE = (0.80, 0.60, 0.50)
SNAP_EDGES = 4.0
"""A feature point given by position must lie within this many mean edge lengths of its mesh."""

HEAD_HEIGHT = (0.08, 0.6)
MOUTH_WIDTH = (0.025, 0.09)
"""Plausible sizes in metres: a head (its skin's height) and a mouth (corner to corner)."""


class MeshFileError(ValueError):
    """A mesh file that cannot be used; the message names the mesh file, not the features."""


@dataclass(frozen=True)
class FeatureSpec:
    """A parsed feature file, lengths in metres (see the module docstring).

    ``jaw`` is the file's jaw block as written (the loader adds default lower teeth to what it
    carries); ``extras`` is :func:`face.facefile.read_extras`'s dict; ``notes`` the warnings
    and notes so far, the first being where the file came from.
    """

    raw: dict[str, Any]
    path: Path
    units: str
    scale: float
    meshes: dict[str, MeshPart]
    points: dict[str, FeaturePoint]
    curves: tuple[Curve, ...]
    parameters: tuple[str, ...]
    basis: dict[str, dict[str, Vec3]]
    jaw: JawRotation | None
    framing: Framing | None
    overlap: Overlap
    extras: dict[str, Any]
    notes: tuple[str, ...]


def warn(notes: list[str], message: str) -> None:
    """Log ``message`` as a warning and keep it in ``notes``."""
    log.warning(message)
    notes.append(f"warning: {message}")


def read_mesh_file(path: Path, default_name: str) -> dict[str, trimesh.Trimesh]:
    """The triangle meshes in ``path`` by name: a single mesh is ``default_name``, a scene
    (GLB) gives one per named geometry, transformed; raises :class:`MeshFileError`."""
    why = problem(path)  # a FIFO is refused, not waited on
    if why is not None:
        raise MeshFileError(f"mesh file {path} {why}")
    kwargs: dict[str, Any] = {"process": False}
    if path.suffix.lower() == ".obj":
        kwargs["maintain_order"] = True
    try:
        loaded = trimesh.load(str(path), **kwargs)
    except Exception as exc:  # trimesh raises many kinds for unreadable files
        raise MeshFileError(f"cannot read mesh file {path}: {exc}") from exc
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
            raise MeshFileError(f"mesh file {path} holds no triangle meshes")
        return out
    raise MeshFileError(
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


def vec(value: Any, what: str, n: int = 3) -> tuple[float, ...]:
    """``value`` as ``n`` finite floats; ``ValueError`` naming ``what`` otherwise."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be {n} numbers, got {value!r}") from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be {n} finite numbers, got {value!r}")
    return tuple(float(c) for c in arr)


def require(obj: Any, key: str, what: str) -> Any:
    """``obj[key]``; ``ValueError`` saying that ``what`` needs it otherwise."""
    if not isinstance(obj, dict) or key not in obj:
        raise ValueError(f"{what} needs a {key!r} entry")
    return obj[key]


def parse_feature_file(
    spec: Any,
    path: Path,
    raw_mesh: dict[str, trimesh.Trimesh] | None = None,
    source: str | None = None,
) -> FeatureSpec:
    """Parse a feature file's object ``spec`` read from ``path`` (meshes it names are read
    relative to it), with ``raw_mesh`` the meshes given separately; ``source`` (default
    ``path``) goes into the first note. Raises ``ValueError`` or :class:`MeshFileError`."""
    if not isinstance(spec, dict):
        raise ValueError("the top level must be a JSON object")
    notes: list[str] = [f"loaded from {source if source is not None else path}"]
    if "units" not in spec:
        warn(notes, "no 'units' given; lengths are taken as metres")
    units = spec.get("units", "m")
    if units not in UNITS:
        raise ValueError(f"units must be one of {sorted(UNITS)}, got {units!r}")
    scale = UNITS[units] * float(spec.get("scale", 1.0))
    meshes = _meshes(spec, path, raw_mesh, scale)
    points = _feature_points(spec, meshes, scale)
    curves = _curves(spec, scale)
    extras = tuple(spec.get("parameters", ()))
    basis = {
        p: {
            f: vec3(np.asarray(vec(d, f"basis {p!r} point {f!r}")) * scale)
            for f, d in table.items()
        }
        for p, table in spec.get("basis", {}).items()
    }
    if "note" in spec:
        warn(notes, str(spec["note"]))
    if not curves:
        warn(notes, "the head has no curves: nothing will move")
    if not any(basis.values()):
        warn(notes, "the head has no basis: no parameter moves a feature point")
    _check_size(meshes, points, units, notes)
    ov = spec.get("overlap", {})
    return FeatureSpec(
        raw=spec,
        path=path,
        units=units,
        scale=scale,
        meshes=meshes,
        points=points,
        curves=curves,
        parameters=extras,
        basis=basis,
        jaw=parse_jaw(spec, scale),
        framing=_framing(spec, scale),
        overlap=Overlap(float(ov.get("c1", Overlap.c1)), float(ov.get("c2", Overlap.c2))),
        extras=facefile.read_extras(spec, scale),
        notes=tuple(notes),
    )


def _meshes(
    spec: dict[str, Any],
    path: Path,
    raw_mesh: dict[str, trimesh.Trimesh] | None,
    scale: float,
) -> dict[str, MeshPart]:
    raw: dict[str, trimesh.Trimesh] = dict(raw_mesh or {})
    mesh_specs = spec.get("meshes", {})
    if not isinstance(mesh_specs, dict):
        raise ValueError("'meshes' must map mesh names to {'file': ...}")
    for name, ms in mesh_specs.items():
        if isinstance(ms, dict) and "file" in ms:
            got = read_mesh_file(path.parent / str(ms["file"]), name)
            raw[name] = got[name] if name in got else next(iter(got.values()))
    if not raw:
        raise ValueError("no meshes: give a mesh file (--mesh) or 'meshes' entries with 'file'")
    meshes: dict[str, MeshPart] = {}
    for name, tm in raw.items():
        ms = mesh_specs.get(name, {}) if isinstance(mesh_specs.get(name, {}), dict) else {}
        # A skin with no colour of its own gets the default head's skin tone, not white.
        plain = (*SKIN_TONE, 1.0) if name == "skin" else (1.0,) * 4
        rgba = vec(ms["color"], f"mesh {name!r} color", 4) if "color" in ms else plain
        material = Material(
            base_color=(rgba[0], rgba[1], rgba[2], rgba[3]),
            roughness=float(ms.get("roughness", 0.6)),
            double_sided=bool(ms.get("double_sided", False)),
        )
        verts = np.asarray(tm.vertices, dtype=np.float64) * scale
        meshes[name] = MeshPart(
            name, verts, np.asarray(tm.faces, dtype=np.int64), _colors(tm), material
        )
    return meshes


def _feature_points(
    spec: dict[str, Any], meshes: dict[str, MeshPart], scale: float
) -> dict[str, FeaturePoint]:
    fps_spec = require(spec, "feature_points", "the feature file")
    if not isinstance(fps_spec, dict) or not fps_spec:
        raise ValueError(
            "'feature_points' must map names to {'mesh': ..., 'vertex' or 'position': ...}"
        )
    points: dict[str, FeaturePoint] = {}
    for name, fs in fps_spec.items():
        mname = require(fs, "mesh", f"feature point {name!r}")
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
        elif "position" in fs:
            vi = _snap(name, mname, part, fs["position"], scale)
        else:
            raise ValueError(f"feature point {name!r} needs 'vertex' or 'position'")
        points[name] = FeaturePoint(name, mname, vec3(part.vertices[vi]), vertex=vi)
    return points


def _snap(name: str, mname: str, part: MeshPart, position: Any, scale: float) -> int:
    """The vertex of ``part`` nearest a feature point given by position (file units)."""
    pos = np.asarray(vec(position, f"feature point {name!r} position")) * scale
    d = np.linalg.norm(part.vertices - pos, axis=1)
    vi = int(np.argmin(d))
    edge = mouth.mesh_scale(part)
    if d[vi] > SNAP_EDGES * edge:
        raise ValueError(
            f"feature point {name!r} at {pos.tolist()} is {d[vi]:.4g} m from mesh "
            f"{mname!r} "
            f"(its edges are about {edge:.2g} m); check the units or the mesh name"
        )
    return vi


def _curves(spec: dict[str, Any], scale: float) -> tuple[Curve, ...]:
    curves = []
    for i, cs in enumerate(spec.get("curves", [])):
        what = f"curve {cs.get('name', i)!r}" if isinstance(cs, dict) else f"curve {i}"
        for key in ("name", "mesh", "points", "kind", "zone_size"):
            require(cs, key, what)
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
    return tuple(curves)


def parse_jaw(
    spec: dict[str, Any], scale: float, carries: tuple[str, ...] = ()
) -> JawRotation | None:
    """The file's jaw block (None without one), carrying ``carries`` besides its meshes."""
    if "jaw" not in spec:
        return None
    js = spec["jaw"]
    for key in ("pivot", "axis", "max_angle_deg", "meshes"):
        require(js, key, "jaw")
    return JawRotation(
        pivot=vec3(np.asarray(vec(js["pivot"], "jaw pivot")) * scale),
        axis=vec3(vec(js["axis"], "jaw axis")),
        max_angle=math.radians(float(js["max_angle_deg"])),
        meshes=tuple(js["meshes"]) + tuple(m for m in carries if m not in js["meshes"]),
    )


def _framing(spec: dict[str, Any], scale: float) -> Framing | None:
    if "framing" not in spec:
        return None
    fr = spec["framing"]
    return Framing(
        vec3(np.asarray(vec(require(fr, "target", "framing"), "framing target")) * scale),
        float(require(fr, "height", "framing")) * scale,
    )


def _check_size(
    meshes: dict[str, MeshPart], points: dict[str, FeaturePoint], units: str, notes: list[str]
) -> None:
    skin = meshes.get("skin", next(iter(meshes.values())))
    height = float(np.ptp(skin.vertices[:, 1]))
    lo, hi = HEAD_HEIGHT
    if not lo <= height <= hi:
        warn(
            notes,
            f"the head is {height:.3g} m tall with units {units!r}: check 'units' "
            f"(a head is {lo}-{hi} m)",
        )
    if "2.4" in points and "2.5" in points:
        width = float(np.linalg.norm(np.subtract(points["2.4"].position, points["2.5"].position)))
        lo, hi = MOUTH_WIDTH
        if not lo <= width <= hi:
            warn(
                notes,
                f"the mouth is {width * 1000:.3g} mm wide (2.4 to 2.5) with units {units!r}: "
                f"check 'units' (a mouth is {lo * 1000:.0f}-{hi * 1000:.0f} mm)",
            )
