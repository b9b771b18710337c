"""Loading a user's head: any mesh trimesh reads, plus a feature file (JSON) or a preset.

The feature file says where the MPEG-4 feature points are, which curves run through them, how
the jaw turns and how the parameters move the points; ``docs/feature-file.md`` documents every
key with a worked example. ``features="mediapipe"`` annotates a mesh in MediaPipe's
468-landmark topology instead (:mod:`face.mediapipe`).

A mesh file given separately (``mesh=``, the CLI's ``--mesh``) is read as well: a single mesh
is named ``skin``, a scene (GLB) gives one mesh per named geometry. Meshes are read with
``process=False`` (and ``maintain_order`` for OBJ), so vertex indices are the file's own.

Loading is three steps: :func:`face.featurefile.parse_feature_file` (the file parsed and
checked, meshes read, lengths in metres), :func:`face.mouth_prep.prepare_mouth` (the inner
lip contours found, the faces between them cut with ``open_mouth``, an open neutral mouth
closed, the lips pressed at rest, a default mouth cavity and teeth added where the head has
none) and :func:`_assemble` (the jaw, the saved extras and the FaceModel). Problems in a
mesh raise :class:`MeshFileError` naming the mesh file, problems in the features
``ValueError`` naming the features file; what is suspicious but usable is logged as a
warning and kept in the head's ``notes``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from face import mouth
from face.facefile import save_face
from face.featurefile import (
    FeatureSpec,
    MeshFileError,
    parse_feature_file,
    parse_jaw,
    read_mesh_file,
    warn,
)
from face.model import FaceModel, MeshPart
from face.mouth_prep import MOUTH_POINTS, MouthParts, open_mouth_cut, prepare_mouth
from synthesis.inputs import read_text
from synthesis.types import PARAMETERS

__all__ = [
    "MOUTH_POINTS",
    "PRESETS",
    "MeshFileError",
    "load_face",
    "open_mouth_cut",
    "save_face",
]

PRESETS = ("mediapipe",)
"""Feature "files" built into the package: ``features="mediapipe"`` annotates any mesh in
MediaPipe's 468-landmark face topology (:mod:`face.mediapipe`)."""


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
    raw_mesh = read_mesh_file(Path(mesh), "skin") if mesh is not None else None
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
        parsed = parse_feature_file(spec, fpath, raw_mesh, source)
        prepared = prepare_mouth(parsed, open_mouth=open_mouth, neutral_gap=neutral_gap)
        return _assemble(parsed, prepared)
    except MeshFileError:
        raise
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def _assemble(features: FeatureSpec, mouth_parts: MouthParts) -> FaceModel:
    """The FaceModel of a parsed file and its prepared mouth: the default parts join the
    meshes (the jaw carries default lower teeth), a jaw without a jaw_rotation basis gets
    one derived from its hinge, and the saved extras (rest, groups, offsets, rotations,
    attachments) apply last."""
    spec, extra = features.raw, features.extras
    notes = [*features.notes, *mouth_parts.notes]
    meshes = dict(features.meshes)
    if mouth_parts.skin is not None:
        meshes["skin"] = mouth_parts.skin
    meshes.update(mouth_parts.parts)
    basis = dict(features.basis)
    jaw = features.jaw
    if jaw is not None:
        if "lower_teeth" in mouth_parts.parts and "lower_teeth" not in jaw.meshes:
            # Parsed again rather than replaced: the axis is normalised once, as before.
            jaw = parse_jaw(spec, features.scale, carries=("lower_teeth",)) or jaw
        if not basis.get("jaw_rotation"):
            basis["jaw_rotation"] = mouth.jaw_basis(mouth_parts.points, jaw)
            if spec.get("jaw_basis") != "hinge":  # "hinge": derived on purpose, no warning
                warn(
                    notes,
                    "the jaw block has no jaw_rotation basis: derived it from the hinge "
                    "(chin and jaw line follow fully, the lips a third)",
                )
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
    return FaceModel(
        name=str(spec.get("name", features.path.stem)),
        meshes=meshes,
        feature_points=mouth_parts.points,
        curves=features.curves,
        basis=basis,
        jaw=jaw,
        overlap=features.overlap,
        parameters=PARAMETERS + features.parameters,
        framing=features.framing,
        notes=tuple(notes),
        rest=extra["rest"] if "rest" in spec else mouth_parts.rest,
        offsets=extra["offsets"],
        rotations=extra["rotations"],
        attachments=mouth_parts.attachments + extra["attachments"],
    )
