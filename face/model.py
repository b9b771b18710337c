"""The head model: meshes, MPEG-4 feature points, spline curves, the jaw, the parameter basis.

A :class:`FaceModel` (its parts in :mod:`face.model_types`, re-exported here) is plain data,
validated on construction, so a head read from a file and the default head go through the
same checks. Lengths are in metres.

MPEG-4 naming follows the FDP groups: ``2.x`` inner lips, jaw and chin; ``5.x`` cheeks;
``6.x`` tongue; ``8.x`` outer lips; "left" is the subject's left (+x here). Points that the
standard does not name (the extra tongue points) use names outside those groups.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from face.model_types import (
    CURVE_KINDS,
    LIP_CORNER_POINTS,
    LOWER_LIP_POINTS,
    UPPER_LIP_POINTS,
    WEIGHT_NAMES,
    Attachment,
    Curve,
    FeaturePoint,
    FloatArray,
    Framing,
    IntArray,
    JawRotation,
    Material,
    MeshPart,
    Overlap,
    Rotation,
    Vec3,
    VertexOffset,
    check_no_lip_tie,
    vec3,
)
from synthesis.types import PARAMETERS

__all__ = [
    "CURVE_KINDS",
    "LIP_CORNER_POINTS",
    "LOWER_LIP_POINTS",
    "UPPER_LIP_POINTS",
    "WEIGHT_NAMES",
    "Attachment",
    "Curve",
    "FaceModel",
    "FeaturePoint",
    "FloatArray",
    "Framing",
    "IntArray",
    "JawRotation",
    "Material",
    "MeshPart",
    "Overlap",
    "Rotation",
    "Vec3",
    "VertexOffset",
    "check_no_lip_tie",
    "vec3",
]


@dataclass(frozen=True, eq=False)
class FaceModel:
    """A complete animatable head.

    ``basis[p][f]`` is the displacement (metres, (3,)) of feature point ``f`` at parameter
    ``p`` = 1; displacements are linear in the parameters. ``parameters`` lists the head's
    parameters: the four standard ones in :data:`synthesis.types.PARAMETERS` order, then any
    extras (tongue parameters, the expressions of :data:`synthesis.types.EXPRESSIONS`).

    ``rest`` shifts feature points at all parameters 0, through the same schema: it closes a
    mouth that is open in the neutral mesh, and presses the lips together a little, so that
    lip_opening 0 is a closed mouth. ``offsets`` is the expression layer (per-vertex
    displacements per parameter, added to the schema's), ``rotations`` the rigid turns beyond
    the jaw (the eyes' gaze), ``attachments`` meshes that ride on another (hair, brows,
    a default mouth cavity).
    """

    name: str
    meshes: Mapping[str, MeshPart]
    feature_points: Mapping[str, FeaturePoint]
    curves: tuple[Curve, ...]
    basis: Mapping[str, Mapping[str, Vec3]]
    jaw: JawRotation | None = None
    overlap: Overlap = field(default_factory=Overlap)
    parameters: tuple[str, ...] = PARAMETERS
    framing: Framing | None = None
    notes: tuple[str, ...] = ()
    rest: Mapping[str, Vec3] = field(default_factory=dict)
    offsets: Mapping[str, tuple[VertexOffset, ...]] = field(default_factory=dict)
    rotations: tuple[Rotation, ...] = ()
    attachments: tuple[Attachment, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "meshes", MappingProxyType(dict(self.meshes)))
        object.__setattr__(self, "feature_points", MappingProxyType(dict(self.feature_points)))
        object.__setattr__(self, "curves", tuple(self.curves))
        object.__setattr__(self, "parameters", tuple(self.parameters))
        object.__setattr__(
            self, "rest", MappingProxyType({k: vec3(d) for k, d in self.rest.items()})
        )
        object.__setattr__(
            self, "offsets", MappingProxyType({k: tuple(v) for k, v in self.offsets.items()})
        )
        object.__setattr__(self, "rotations", tuple(self.rotations))
        object.__setattr__(self, "attachments", tuple(self.attachments))
        self._validate()

    def _mesh_name(self, name: str, what: str) -> None:
        if name not in self.meshes:
            raise ValueError(f"{what}: unknown mesh {name!r}; the head has {sorted(self.meshes)}")

    def _validate(self) -> None:
        # In this order, so that a head with several problems reports the same one first.
        self._check_meshes()
        self._check_points()
        self._check_curves()
        self._check_jaw()
        self._check_extras()
        self._check_attachments()
        self._check_basis()

    def _check_meshes(self) -> None:
        if not self.meshes:
            raise ValueError(f"head {self.name!r} has no meshes")
        for key, mesh in self.meshes.items():
            if key != mesh.name:
                raise ValueError(f"mesh stored under {key!r} is named {mesh.name!r}")
        if self.parameters[: len(PARAMETERS)] != PARAMETERS or len(set(self.parameters)) != len(
            self.parameters
        ):
            raise ValueError(
                f"head parameters must start with {PARAMETERS} and be unique, got {self.parameters}"
            )

    def _check_points(self) -> None:
        for key, fp in self.feature_points.items():
            if key != fp.name:
                raise ValueError(f"feature point stored under {key!r} is named {fp.name!r}")
            self._mesh_name(fp.mesh, f"feature point {fp.name!r}")
            n = self.meshes[fp.mesh].n_vertices
            if fp.vertex is not None and not 0 <= fp.vertex < n:
                raise ValueError(
                    f"feature point {fp.name!r}: vertex {fp.vertex} is not in [0, {n - 1}] "
                    f"of mesh {fp.mesh!r}"
                )

    def _check_curves(self) -> None:
        names = set()
        for curve in self.curves:
            if curve.name in names:
                raise ValueError(f"curve name {curve.name!r} is used twice")
            names.add(curve.name)
            self._mesh_name(curve.mesh, f"curve {curve.name!r}")
            for p in curve.points:
                if p not in self.feature_points:
                    raise ValueError(f"curve {curve.name!r}: missing feature point {p!r}")
                if self.feature_points[p].mesh != curve.mesh:
                    raise ValueError(
                        f"curve {curve.name!r} is on mesh {curve.mesh!r} but feature point {p!r} "
                        f"is on mesh {self.feature_points[p].mesh!r}"
                    )
            check_no_lip_tie(curve)

    def _check_jaw(self) -> None:
        if self.jaw is not None:
            for m in self.jaw.meshes:
                self._mesh_name(m, "jaw rotation")
            if self.jaw.parameter not in self.parameters:
                raise ValueError(f"jaw parameter {self.jaw.parameter!r} is not a head parameter")

    def _check_extras(self) -> None:
        """The rest shifts, the offsets and the rotations."""
        for fp_name in self.rest:
            if fp_name not in self.feature_points:
                raise ValueError(f"rest shift: missing feature point {fp_name!r}")
        for param, offsets in self.offsets.items():
            if param not in self.parameters:
                raise ValueError(
                    f"offsets: unknown parameter {param!r}; the head has {self.parameters}"
                )
            for off in offsets:
                self._mesh_name(off.mesh, f"offset of {param!r}")
                n = self.meshes[off.mesh].n_vertices
                if len(off.index) and (off.index.min() < 0 or off.index.max() >= n):
                    raise ValueError(
                        f"offset of {param!r}: vertex indices outside mesh {off.mesh!r}"
                    )
        for rot in self.rotations:
            for m in rot.meshes:
                self._mesh_name(m, f"rotation by {rot.parameter!r}")
            if rot.parameter not in self.parameters:
                raise ValueError(f"rotation parameter {rot.parameter!r} is not a head parameter")

    def _check_attachments(self) -> None:
        attached: set[str] = set()
        for att in self.attachments:
            self._mesh_name(att.mesh, "attachment")
            self._mesh_name(att.parent, f"attachment of {att.mesh!r}")
            want = (self.meshes[att.mesh].n_vertices, self.meshes[att.parent].n_vertices)
            if att.weights.shape != want:
                raise ValueError(
                    f"attachment of {att.mesh!r} to {att.parent!r}: weights must have shape "
                    f"{want}, got {att.weights.shape}"
                )
            if att.mesh in attached:
                raise ValueError(f"mesh {att.mesh!r} is attached twice")
            attached.add(att.mesh)
        for att in self.attachments:
            if att.parent in attached:
                raise ValueError(
                    f"mesh {att.mesh!r} is attached to {att.parent!r}, which is attached itself; "
                    "attach it to the first mesh directly"
                )

    def _check_basis(self) -> None:
        for param, shifts in self.basis.items():
            if param not in self.parameters:
                raise ValueError(
                    f"basis: unknown parameter {param!r}; the head has {self.parameters}"
                )
            for fp_name, shift in shifts.items():
                if fp_name not in self.feature_points:
                    raise ValueError(f"basis for {param!r}: missing feature point {fp_name!r}")
                arr = np.asarray(shift, dtype=np.float64)
                if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                    raise ValueError(
                        f"basis for {param!r}, point {fp_name!r}: displacement must be 3 "
                        f"finite numbers, got {shift}"
                    )

    @property
    def feature_point_names(self) -> tuple[str, ...]:
        """Feature point names in a fixed order (the rows of :meth:`basis_array`)."""
        return tuple(self.feature_points)

    def basis_array(self) -> FloatArray:
        """The basis as an array of shape (n_parameters, n_feature_points, 3)."""
        names = self.feature_point_names
        out = np.zeros((len(self.parameters), len(names), 3))
        for i, param in enumerate(self.parameters):
            for fp_name, shift in self.basis.get(param, {}).items():
                out[i, names.index(fp_name)] = shift
        return out

    def rest_array(self) -> FloatArray:
        """The rest shifts (n_feature_points, 3), rows in :attr:`feature_point_names` order."""
        names = self.feature_point_names
        out = np.zeros((len(names), 3))
        for fp_name, shift in self.rest.items():
            out[names.index(fp_name)] = shift
        return out

    def with_basis(self, basis: Mapping[str, Mapping[str, Sequence[float]]]) -> FaceModel:
        """A copy with another parameter basis (e.g. one learned by PCA from a corpus)."""
        cleaned = {p: {f: vec3(s) for f, s in d.items()} for p, d in basis.items()}
        return dataclasses.replace(self, basis=cleaned)
