"""The head model's parts: materials, meshes, feature points, curves, rotations, offsets,
attachments, the overlap and the framing, each validated on construction (lengths in metres).

:class:`face.model.FaceModel` puts them together and checks them against each other; every
name here is importable from :mod:`face.model` as well.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import csr_matrix

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Vec3 = tuple[float, float, float]
_EYE = np.eye(3)


def vec3(values: ArrayLike) -> Vec3:
    """Three numbers as a float 3-tuple (``ValueError`` unless exactly three)."""
    a = np.asarray(values, dtype=np.float64).ravel()
    if a.shape != (3,):
        raise ValueError(f"expected 3 numbers, got {values!r}")
    return (float(a[0]), float(a[1]), float(a[2]))


CURVE_KINDS: dict[str, int] = {"closed": 3, "open": 2, "point": 1}
"""Curve kinds and the fewest feature points each needs (a periodic cubic needs three)."""

WEIGHT_NAMES = ("alpha", "beta", "gamma")
"""The weight functions of paper eq. 3 (see :mod:`face.weights`)."""

UPPER_LIP_POINTS = frozenset({"8.1", "8.5", "8.6", "8.9", "8.10", "2.2", "2.6", "2.7"})
LOWER_LIP_POINTS = frozenset({"8.2", "8.7", "8.8", "2.3", "2.8", "2.9"})
LIP_CORNER_POINTS = frozenset({"8.3", "8.4", "2.4", "2.5"})
"""MPEG-4 lip points by side; a curve may pass from one lip to the other only at a corner."""


@dataclass(frozen=True)
class Material:
    """How a mesh is shaded: a base colour (RGBA, 0..1) and PBR roughness/metalness.

    ``double_sided`` renders back faces too (the mouth cavity is seen from inside).
    """

    base_color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    roughness: float = 0.6
    metallic: float = 0.0
    double_sided: bool = False

    def __post_init__(self) -> None:
        if len(self.base_color) != 4 or not all(0.0 <= c <= 1.0 for c in self.base_color):
            raise ValueError(f"base_color must be 4 values in [0, 1], got {self.base_color}")
        for name in ("roughness", "metallic"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value}")


@dataclass(frozen=True, eq=False)
class MeshPart:
    """One polygonal mesh of the head.

    ``vertices`` (n, 3) metres in the neutral pose; ``faces`` (m, 3) vertex indices, counter-
    clockwise seen from outside; ``colors`` (n, 4) RGBA in [0, 1] or ``None`` for the
    material colour; ``groups`` names vertex subsets (e.g. ``upper_lip``) for tests and tools.
    """

    name: str
    vertices: FloatArray
    faces: IntArray
    colors: NDArray[np.float32] | None = None
    material: Material = field(default_factory=Material)
    groups: Mapping[str, IntArray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError("mesh name must be non-empty")
        v = np.asarray(self.vertices, dtype=np.float64)
        f = np.asarray(self.faces, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3:
            raise ValueError(
                f"mesh {self.name!r}: vertices must have shape (n>=3, 3), got {v.shape}"
            )
        if not np.all(np.isfinite(v)):
            raise ValueError(f"mesh {self.name!r}: vertices contain NaN or inf")
        if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
            raise ValueError(f"mesh {self.name!r}: faces must have shape (m>=1, 3), got {f.shape}")
        if f.min() < 0 or f.max() >= len(v):
            raise ValueError(
                f"mesh {self.name!r}: face indices must be in [0, {len(v) - 1}], "
                f"got [{f.min()}, {f.max()}]"
            )
        v.setflags(write=False)
        f.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)
        if self.colors is not None:
            c = np.asarray(self.colors, dtype=np.float32)
            if c.shape != (len(v), 4):
                raise ValueError(
                    f"mesh {self.name!r}: colors must have shape ({len(v)}, 4), got {c.shape}"
                )
            c.setflags(write=False)
            object.__setattr__(self, "colors", c)
        groups = {}
        for gname, idx in self.groups.items():
            arr = np.asarray(idx, dtype=np.int64)
            if arr.ndim != 1 or (arr.size and (arr.min() < 0 or arr.max() >= len(v))):
                raise ValueError(f"mesh {self.name!r}: group {gname!r} has out-of-range indices")
            arr.setflags(write=False)
            groups[gname] = arr
        object.__setattr__(self, "groups", MappingProxyType(groups))

    @property
    def n_vertices(self) -> int:
        """Number of vertices."""
        return int(self.vertices.shape[0])


@dataclass(frozen=True)
class FeaturePoint:
    """A named MPEG-4 feature point: a neutral position (metres) on a named mesh.

    ``vertex`` is the mesh vertex it sits on, when it sits on one.
    """

    name: str
    mesh: str
    position: Vec3
    vertex: int | None = None

    def __post_init__(self) -> None:
        pos = tuple(float(c) for c in self.position)
        if len(pos) != 3 or not all(math.isfinite(c) for c in pos):
            raise ValueError(
                f"feature point {self.name!r}: position must be 3 finite numbers, "
                f"got {self.position}"
            )
        object.__setattr__(self, "position", pos)


@dataclass(frozen=True)
class Curve:
    """A 3D cubic spline curve through feature points, with its influence zone (paper §3).

    ``kind`` is ``closed`` (periodic), ``open`` or ``point`` (one isolated feature point, like
    the cheeks 5.1 and 5.2). ``zone_size`` is the influence zone's extent in metres measured
    along the mesh from the curve-print; ``weight`` picks w_alpha, w_beta or w_gamma.
    """

    name: str
    mesh: str
    points: tuple[str, ...]
    kind: str
    zone_size: float
    weight: str = "alpha"

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", tuple(self.points))
        if self.kind not in CURVE_KINDS:
            raise ValueError(
                f"curve {self.name!r}: kind must be one of {sorted(CURVE_KINDS)}, got {self.kind!r}"
            )
        need = CURVE_KINDS[self.kind]
        if len(self.points) < need or (self.kind == "point" and len(self.points) != 1):
            raise ValueError(
                f"curve {self.name!r}: a {self.kind} curve needs "
                f"{'exactly' if self.kind == 'point' else 'at least'} {need} feature point(s), "
                f"got {len(self.points)}: {list(self.points)}"
            )
        if len(set(self.points)) != len(self.points):
            raise ValueError(f"curve {self.name!r}: feature points repeat: {list(self.points)}")
        if not (math.isfinite(self.zone_size) and self.zone_size > 0):
            raise ValueError(
                f"curve {self.name!r}: zone_size must be a positive length, got {self.zone_size}"
            )
        if self.weight not in WEIGHT_NAMES:
            raise ValueError(
                f"curve {self.name!r}: weight must be one of {WEIGHT_NAMES}, got {self.weight!r}"
            )

    def segments(self) -> list[tuple[str, str]]:
        """Consecutive feature-point pairs, including the closing pair of a closed curve."""
        pts = self.points
        pairs = list(itertools.pairwise(pts))
        if self.kind == "closed":
            pairs.append((pts[-1], pts[0]))
        return pairs


@dataclass(frozen=True)
class Rotation:
    """A rigid rotation: meshes in ``meshes`` turn about the axis through ``pivot``.

    The angle is ``max_angle`` radians times the ``parameter`` value, right-handed about
    ``axis``. The jaw hinge is one (``jaw_rotation``; a positive angle opens the mouth), and
    each eye's gaze is two (``gaze_y`` about a sideways axis, then ``gaze_x`` about an upright
    one).
    """

    pivot: tuple[float, float, float]
    axis: tuple[float, float, float]
    max_angle: float
    meshes: tuple[str, ...]
    parameter: str = "jaw_rotation"

    def __post_init__(self) -> None:
        axis = np.asarray(self.axis, dtype=np.float64)
        if axis.shape != (3,) or not np.all(np.isfinite(axis)) or np.linalg.norm(axis) < 1e-9:
            raise ValueError(f"rotation axis must be a non-zero 3-vector, got {self.axis}")
        object.__setattr__(self, "axis", tuple(float(c) for c in axis / np.linalg.norm(axis)))
        object.__setattr__(self, "pivot", tuple(float(c) for c in self.pivot))
        object.__setattr__(self, "meshes", tuple(self.meshes))
        if not math.isfinite(self.max_angle) or abs(self.max_angle) > math.pi / 2:
            raise ValueError(
                f"rotation max_angle must be within ±pi/2 radians, got {self.max_angle}"
            )

    def matrix(self, value: float) -> FloatArray:
        """The (3, 3) rotation for parameter ``value`` (Rodrigues' formula)."""
        angle = self.max_angle * value
        kx, kx2 = self._cross
        return np.asarray(_EYE + math.sin(angle) * kx + (1 - math.cos(angle)) * kx2)

    @functools.cached_property
    def _cross(self) -> tuple[FloatArray, FloatArray]:
        k = np.asarray(self.axis)
        kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        return kx, kx @ kx

    def rotate(self, points: FloatArray, value: float) -> FloatArray:
        """``points`` (n, 3) rotated about the hinge by parameter ``value``."""
        if value == 0.0:
            return np.asarray(points)
        r = self.matrix(value)
        p0 = np.asarray(self.pivot)
        out = points @ r.T
        out += p0 - r @ p0
        return np.asarray(out)


JawRotation = Rotation
"""The jaw hinge is a :class:`Rotation` (the name the head's ``jaw`` field has always used)."""


@dataclass(frozen=True, eq=False)
class VertexOffset:
    """Direct displacements of some vertices of mesh ``mesh`` at parameter value 1.

    This is the expression layer (blinks, brows, smile, frown): a displacement per vertex that
    adds to what the animation schema does, rather than going through feature points and
    curves. ``index`` (k,) vertex indices, ``delta`` (k, 3) metres.
    """

    mesh: str
    index: IntArray
    delta: FloatArray

    def __post_init__(self) -> None:
        idx = np.asarray(self.index, dtype=np.int64)
        d = np.asarray(self.delta, dtype=np.float64)
        if idx.ndim != 1 or d.shape != (len(idx), 3) or not np.all(np.isfinite(d)):
            raise ValueError(
                f"offset on mesh {self.mesh!r}: index must be (k,) and delta (k, 3) finite, "
                f"got {idx.shape} and {d.shape}"
            )
        if len(np.unique(idx)) != len(idx):
            raise ValueError(f"offset on mesh {self.mesh!r}: a vertex is listed twice")
        idx.setflags(write=False)
        d.setflags(write=False)
        object.__setattr__(self, "index", idx)
        object.__setattr__(self, "delta", d)


@dataclass(frozen=True, eq=False)
class Attachment:
    """Mesh ``mesh`` rides on mesh ``parent``: a vertex moves by a weighted sum of parent moves.

    ``weights`` is a sparse (n_mesh, n_parent) matrix; row i says which parent vertices
    vertex i follows (rows summing to 1 follow fully, e.g. a hair cap offset from the scalp
    or a mouth cavity whose rim is the lips' inner edge). Only what the linear map does is
    followed; rotations apply to the meshes they name.
    """

    mesh: str
    parent: str
    weights: csr_matrix

    def __post_init__(self) -> None:
        object.__setattr__(self, "weights", csr_matrix(self.weights, dtype=np.float64))
        if self.mesh == self.parent:
            raise ValueError(f"mesh {self.mesh!r} cannot be attached to itself")


@dataclass(frozen=True)
class Overlap:
    """Constants of the falloff w_o(d) = 1 / (1 + exp(c1 d - c2)) of paper eq. 6.

    ``c2 / c1`` is the normalized distance where the falloff passes one half; ``c1`` sets how
    steeply (see :func:`face.weights.w_overlap` for the rescaling to 1 at 0 and 0 at 1).
    """

    c1: float = 10.0
    c2: float = 5.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.c1) and self.c1 > 0 and math.isfinite(self.c2)):
            raise ValueError(
                f"overlap constants need c1 > 0 and finite c2, got c1={self.c1}, c2={self.c2}"
            )


@dataclass(frozen=True)
class Framing:
    """Where a camera looks: ``target`` (metres) and the ``height`` of the field to show."""

    target: tuple[float, float, float]
    height: float


def check_no_lip_tie(curve: Curve) -> None:
    """Raise ``ValueError`` if ``curve`` joins an upper-lip point directly to a lower-lip one.

    Such a curve would drag both lips with one shift and tie the mouth shut; lips may only be
    joined through a corner point (8.3, 8.4, 2.4, 2.5).
    """
    for a, b in curve.segments():
        if (a in UPPER_LIP_POINTS and b in LOWER_LIP_POINTS) or (
            a in LOWER_LIP_POINTS and b in UPPER_LIP_POINTS
        ):
            raise ValueError(
                f"curve {curve.name!r} ties the upper and lower lips together across the mouth "
                f"({a} -> {b}); route it through a lip corner (8.3, 8.4, 2.4 or 2.5) or split it"
            )
