"""Loading a user's head: any mesh trimesh reads, plus a feature file (JSON) or a preset.

The feature file says where the MPEG-4 feature points are, which curves run through them, how
the jaw turns and how the parameters move the points; ``docs/feature-file.md`` documents every
key with a worked example. ``features="mediapipe"`` annotates a mesh in MediaPipe's
468-landmark topology instead (:mod:`face.mediapipe`).

A mesh file given separately (``mesh=``, the CLI's ``--mesh``) is read as well: a single mesh
is named ``skin``, a scene (GLB) gives one mesh per named geometry. Meshes are read with
``process=False`` (and ``maintain_order`` for OBJ), so vertex indices are the file's own.

What the loader does beyond reading (:mod:`face.mouth`, :mod:`face.lips`): it finds the inner
lip contours, cuts the faces between them with ``open_mouth`` and checks the count, closes a
neutral mouth that is open, presses the lips at rest, and adds a mouth cavity and teeth where
the head has none. Problems in a mesh raise :class:`MeshFileError` naming the mesh file,
problems in the features ``ValueError`` naming the features file; what is suspicious but
usable is logged as a warning and kept in the head's ``notes``.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from numpy.typing import NDArray

from face import facefile, lips, mouth
from face.facefile import save_face
from face.model import (
    Curve,
    FaceModel,
    FeaturePoint,
    Framing,
    JawRotation,
    Material,
    MeshPart,
    Overlap,
    Vec3,
    vec3,
)
from synthesis.inputs import problem, read_text
from synthesis.types import PARAMETERS

log = logging.getLogger(__name__)

__all__ = ["PRESETS", "MeshFileError", "load_face", "open_mouth_cut", "save_face"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
SKIN_TONE = (0.80, 0.60, 0.50)
SNAP_EDGES = 4.0
"""A feature point given by position must lie within this many mean edge lengths of its mesh."""


class MeshFileError(ValueError):
    """A mesh file that cannot be used; the message names the mesh file, not the features."""


def _read_mesh_file(path: Path, default_name: str) -> dict[str, trimesh.Trimesh]:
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


PRESETS = ("mediapipe",)
"""Feature "files" built into the package: ``features="mediapipe"`` annotates any mesh in
MediaPipe's 468-landmark face topology (:mod:`face.mediapipe`)."""

HEAD_HEIGHT = (0.08, 0.6)
MOUTH_WIDTH = (0.025, 0.09)
"""Plausible sizes in metres: a head (its skin's height) and a mouth (corner to corner)."""


def load_face(
    features: str | Path,
    mesh: str | Path | None = None,
    *,
    open_mouth: bool | None = None,
    neutral_gap: float | None = None,
) -> FaceModel:
    """Read a head from a feature-point file (or a preset) and its meshes.

    ``features`` is a JSON file (``docs/feature-file.md``) or the name of a preset in
    :data:`PRESETS`, which needs ``mesh``. Every problem raises ``ValueError``: one in a
    mesh names the mesh file; one in the features names the features file and the entry
    (an unknown mesh name, a missing feature point, a curve with too few points, a curve
    that would tie the lips together, a feature point far from its mesh). What is
    suspicious but usable is logged as a warning (no curves, no basis, an implausible size,
    a jaw with no jaw displacements, an open-mouth cut whose count looks wrong).
    ``open_mouth`` and ``neutral_gap`` (metres) override the file's settings.
    """
    raw_mesh = _read_mesh_file(Path(mesh), "skin") if mesh is not None else None
    if str(features) in PRESETS:
        if raw_mesh is None:
            raise ValueError(f"--features {features} annotates a mesh: give one with --mesh")
        from face import mediapipe

        fpath = Path(str(mesh))
        skin = raw_mesh.get("skin", next(iter(raw_mesh.values())))
        try:
            spec: Any = mediapipe.features(np.asarray(skin.vertices, dtype=np.float64))
        except ValueError as exc:
            raise MeshFileError(f"mesh file {mesh}: {exc}") from None
        source = f"preset {features} on {mesh}"
    else:
        fpath = Path(features)
        try:
            spec = json.loads(read_text(fpath))  # a regular file: a FIFO would hang
        except OSError as exc:
            raise ValueError(f"cannot read feature file {fpath}: {exc.strerror}") from exc
        except json.JSONDecodeError as exc:
            raise ValueError(f"feature file {fpath} is not valid JSON: {exc}") from exc
        source = str(fpath)
    try:
        return _build(spec, fpath, raw_mesh, source, open_mouth, neutral_gap)
    except MeshFileError:
        raise
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def _warn(notes: list[str], message: str) -> None:
    log.warning(message)
    notes.append(f"warning: {message}")


def _build(
    spec: Any,
    fpath: Path,
    raw_mesh: dict[str, trimesh.Trimesh] | None,
    source: str,
    open_mouth: bool | None,
    neutral_gap: float | None,
) -> FaceModel:
    if not isinstance(spec, dict):
        raise ValueError("the top level must be a JSON object")
    notes: list[str] = [f"loaded from {source}"]
    if "units" not in spec:
        _warn(notes, "no 'units' given; lengths are taken as metres")
    units = spec.get("units", "m")
    if units not in UNITS:
        raise ValueError(f"units must be one of {sorted(UNITS)}, got {units!r}")
    scale = UNITS[units] * float(spec.get("scale", 1.0))
    raw: dict[str, trimesh.Trimesh] = dict(raw_mesh or {})
    mesh_specs = spec.get("meshes", {})
    if not isinstance(mesh_specs, dict):
        raise ValueError("'meshes' must map mesh names to {'file': ...}")
    for name, ms in mesh_specs.items():
        if isinstance(ms, dict) and "file" in ms:
            got = _read_mesh_file(fpath.parent / str(ms["file"]), name)
            raw[name] = got[name] if name in got else next(iter(got.values()))
    if not raw:
        raise ValueError("no meshes: give a mesh file (--mesh) or 'meshes' entries with 'file'")

    meshes: dict[str, MeshPart] = {}
    for name, tm in raw.items():
        ms = mesh_specs.get(name, {}) if isinstance(mesh_specs.get(name, {}), dict) else {}
        # A skin with no colour of its own gets the default head's skin tone, not white.
        plain = (*SKIN_TONE, 1.0) if name == "skin" else (1.0,) * 4
        rgba = _vec(ms["color"], f"mesh {name!r} color", 4) if "color" in ms else plain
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

    points = _feature_points(spec, meshes, scale)
    curves = _curves(spec, scale)
    extras = tuple(spec.get("parameters", ()))
    basis = {
        p: {
            f: vec3(np.asarray(_vec(d, f"basis {p!r} point {f!r}")) * scale)
            for f, d in table.items()
        }
        for p, table in spec.get("basis", {}).items()
    }
    if "note" in spec:
        _warn(notes, str(spec["note"]))
    if not curves:
        _warn(notes, "the head has no curves: nothing will move")
    if not any(basis.values()):
        _warn(notes, "the head has no basis: no parameter moves a feature point")
    _check_size(meshes, points, units, notes)

    skin = meshes.get("skin")
    contours = _contours(spec, skin, points) if skin is not None else None
    want_open = spec.get("open_mouth", False) if open_mouth is None else open_mouth
    if want_open:
        if skin is None or contours is None:
            raise ValueError(
                "open_mouth needs a mesh named 'skin' with the inner lip feature points "
                f"{mouth.UPPER_ROUTE + mouth.LOWER_ROUTE[1:-1]}"
            )
        skin, cut, expected = mouth.cut_between(skin, *contours)
        note = (
            f"open_mouth: cut {cut} faces between the inner lip contours "
            f"({len(contours[0])} and {len(contours[1])} vertices)"
        )
        notes.append(note)
        log.info(note)
        if cut != expected:
            _warn(
                notes,
                f"open_mouth cut {cut} faces where a strip between the two contours has "
                f"{expected}: the contours may not follow the lips (list them under "
                "'contours' in the feature file)",
            )
    rest: dict[str, Vec3] = {}
    extra_parts: dict[str, MeshPart] = {}
    attachments = []
    if skin is not None and contours is not None:
        upper, lower = contours
        skin = MeshPart(
            skin.name,
            skin.vertices,
            skin.faces,
            skin.colors,
            skin.material,
            {**skin.groups, "inner_lip_upper": upper, "inner_lip_lower": lower},
        )
        frame = lips.mouth_frame(points)
        gap_setting = spec.get("neutral_gap", "measure") if neutral_gap is None else neutral_gap
        if gap_setting != "measure":
            gap_setting = float(gap_setting) * (scale if neutral_gap is None else 1.0)
        closed, gap = lips.close_neutral(
            skin.vertices,
            skin.faces,
            upper,
            lower,
            frame,
            gap=None if gap_setting == "measure" else float(gap_setting),
        )
        if gap > lips.CLOSED:
            notes.append(f"neutral mouth open by {gap * 1000:.1f} mm: closed in the neutral mesh")
        skin = MeshPart(skin.name, closed, skin.faces, skin.colors, skin.material, skin.groups)
        points = {
            n: FeaturePoint(n, fp.mesh, vec3(closed[fp.vertex]), fp.vertex)
            if fp.mesh == "skin" and fp.vertex is not None
            else fp
            for n, fp in points.items()
        }
        press = float(spec.get("lip_press", lips.PRESS / scale)) * scale
        rest = lips.closure_rest(points, gap=0.0, press=press) if press > 0 else {}
        if "mouth_cavity" not in meshes and spec.get("default_cavity", True):
            part, att = mouth.default_cavity(skin, upper, lower, frame)
            extra_parts[part.name] = part
            attachments.append(att)
            notes.append("added a default mouth cavity at the inner lip contour")
        if not ({"upper_teeth", "lower_teeth"} & set(meshes)) and spec.get("default_teeth", True):
            up_t, lo_t = mouth.default_teeth(skin, upper, lower, frame)
            extra_parts.update({up_t.name: up_t, lo_t.name: lo_t})
            notes.append("added default teeth behind the lips")
    if skin is not None:
        meshes["skin"] = skin
    meshes.update(extra_parts)

    jaw = None
    if "jaw" in spec:
        js = spec["jaw"]
        for key in ("pivot", "axis", "max_angle_deg", "meshes"):
            _require(js, key, "jaw")
        carried = tuple(js["meshes"])
        if "lower_teeth" in extra_parts and "lower_teeth" not in carried:
            carried += ("lower_teeth",)
        jaw = JawRotation(
            pivot=vec3(np.asarray(_vec(js["pivot"], "jaw pivot")) * scale),
            axis=vec3(_vec(js["axis"], "jaw axis")),
            max_angle=math.radians(float(js["max_angle_deg"])),
            meshes=carried,
        )
        if not basis.get("jaw_rotation"):
            basis["jaw_rotation"] = mouth.jaw_basis(points, jaw)
            if spec.get("jaw_basis") != "hinge":  # "hinge": derived on purpose, no warning
                _warn(
                    notes,
                    "the jaw block has no jaw_rotation basis: derived it from the hinge "
                    "(chin and jaw line follow fully, the lips a third)",
                )
    extra = facefile.read_extras(spec, scale)
    if "rest" in spec:
        rest = extra["rest"]
    for name, groups in extra["groups"].items():
        if name in meshes:
            part = meshes[name]
            meshes[name] = MeshPart(
                name,
                part.vertices,
                part.faces,
                part.colors,
                part.material,
                {**part.groups, **groups},
            )
    ov = spec.get("overlap", {})
    framing = None
    if "framing" in spec:
        fr = spec["framing"]
        framing = Framing(
            vec3(np.asarray(_vec(_require(fr, "target", "framing"), "framing target")) * scale),
            float(_require(fr, "height", "framing")) * scale,
        )
    return FaceModel(
        name=str(spec.get("name", fpath.stem)),
        meshes=meshes,
        feature_points=points,
        curves=curves,
        basis=basis,
        jaw=jaw,
        overlap=Overlap(float(ov.get("c1", Overlap.c1)), float(ov.get("c2", Overlap.c2))),
        parameters=PARAMETERS + extras,
        framing=framing,
        notes=tuple(notes),
        rest=rest,
        offsets=extra["offsets"],
        rotations=extra["rotations"],
        attachments=tuple(attachments) + extra["attachments"],
    )


def _feature_points(
    spec: dict[str, Any], meshes: dict[str, MeshPart], scale: float
) -> dict[str, FeaturePoint]:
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
    return points


def _curves(spec: dict[str, Any], scale: float) -> tuple[Curve, ...]:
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
    return tuple(curves)


def _contours(
    spec: dict[str, Any], skin: MeshPart, points: dict[str, FeaturePoint]
) -> tuple[IntArray, IntArray] | None:
    """The inner lip rows: as the file lists them under 'contours', else found from the
    inner-lip feature points; None when the head has not enough of them."""
    given = spec.get("contours")
    if given is not None:
        rows = []
        for key in ("inner_upper", "inner_lower"):
            row = np.asarray(_require(given, key, "'contours'"), dtype=np.int64)
            if row.ndim != 1 or len(row) < 3 or row.min() < 0 or row.max() >= skin.n_vertices:
                raise ValueError(
                    f"contours {key!r} must list 3 or more skin vertex indices "
                    f"(0..{skin.n_vertices - 1}), right corner first"
                )
            rows.append(row)
        if rows[0][0] != rows[1][0] or rows[0][-1] != rows[1][-1]:
            raise ValueError("contours 'inner_upper' and 'inner_lower' must share both corners")
        return rows[0], rows[1]
    try:
        return mouth.inner_contours(skin, points)
    except ValueError:
        return None


def _check_size(
    meshes: dict[str, MeshPart], points: dict[str, FeaturePoint], units: str, notes: list[str]
) -> None:
    skin = meshes.get("skin", next(iter(meshes.values())))
    height = float(np.ptp(skin.vertices[:, 1]))
    lo, hi = HEAD_HEIGHT
    if not lo <= height <= hi:
        _warn(
            notes,
            f"the head is {height:.3g} m tall with units {units!r}: check 'units' "
            f"(a head is {lo}-{hi} m)",
        )
    if "2.4" in points and "2.5" in points:
        width = float(np.linalg.norm(np.subtract(points["2.4"].position, points["2.5"].position)))
        lo, hi = MOUTH_WIDTH
        if not lo <= width <= hi:
            _warn(
                notes,
                f"the mouth is {width * 1000:.3g} mm wide (2.4 to 2.5) with units {units!r}: "
                f"check 'units' (a mouth is {lo * 1000:.0f}-{hi * 1000:.0f} mm)",
            )


def _mean_edge(part: MeshPart) -> float:
    return mouth.mesh_scale(part)


def open_mouth_cut(part: MeshPart, points: dict[str, FeaturePoint]) -> tuple[MeshPart, int]:
    """Remove the faces of ``part`` between its inner lip contours; returns (mesh, faces cut).

    The contours are found from the inner-lip feature points (:func:`face.mouth.inner_contours`);
    vertices stay, so indices and feature points stay valid.
    """
    missing = [p for p in MOUTH_POINTS if p not in points]
    if missing:
        raise ValueError(
            f"open_mouth needs the inner lip feature points {MOUTH_POINTS}; missing {missing}"
        )
    upper, lower = mouth.inner_contours(part, points)
    out, cut, _ = mouth.cut_between(part, upper, lower)
    return out, cut


MOUTH_POINTS = ("2.2", "2.3", "2.4", "2.5", "2.6", "2.7", "2.8", "2.9")
