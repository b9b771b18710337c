"""ARKit out: the project's parameters as the 52 ARKit blendshape weights.

The default head carries MakeHuman's 52 Face Units (CC0, Mika Suominen), one per ARKit
blendshape and named as ARKit names them (:data:`ARKIT_NAMES`): per-vertex offsets of the
skin (and, for jawOpen and tongueOut, the tongue) in ``face/data/makehuman_head.npz``.

:func:`fit_arkit_map` expresses what each project parameter does to the skin (the column of
the animator's linear map, :func:`face.gltf.linear_map`) as a non-negative combination of the
Face Units, by least squares over the skin's vertices with every weight in ARKit's [0, 1]
(``scipy.optimize.lsq_linear``): the weights an ARKit avatar needs to show that parameter.
A signed parameter (``lip_protrusion``, the gaze) gets one combination for each sign, since
ARKit weights are never negative. The
residual (what the Face Units cannot make of the parameter) is stated per parameter
(:attr:`ArkitMap.residual`: relative RMS over the vertices it moves, and the largest vertex
error in metres), and :meth:`ArkitMap.reconstruction_error` measures it for whole parameter
vectors. :meth:`ArkitMap.weights` is what ``trajectory --arkit`` and the service use.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from face import makehuman
from face.animator import Animator
from face.model import FaceModel

FloatArray = NDArray[np.float64]

ARKIT_NAMES: tuple[str, ...] = (
    "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft",
    "eyeSquintLeft", "eyeWideLeft", "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight",
    "eyeLookOutRight", "eyeLookUpRight", "eyeSquintRight", "eyeWideRight", "jawForward",
    "jawLeft", "jawRight", "jawOpen", "mouthClose", "mouthFunnel", "mouthPucker", "mouthLeft",
    "mouthRight", "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight",
    "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper", "mouthPressLeft",
    "mouthPressRight", "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft",
    "mouthUpperUpRight", "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft",
    "browOuterUpRight", "cheekPuff", "cheekSquintLeft", "cheekSquintRight", "noseSneerLeft",
    "noseSneerRight", "tongueOut",
)  # fmt: skip
"""The 52 ARKit blendshapes (Apple's ARFaceAnchor.BlendShapeLocation), in Apple's order."""

UNIT_MESHES = ("skin", "tongue")
"""The meshes the Face Units move (base.obj's body and helper tongue)."""


def face_units(head: FaceModel | None = None) -> dict[str, FloatArray]:
    """The Face Units as offsets per mesh: mesh name -> (52, n, 3) metres, in
    :data:`ARKIT_NAMES` order, on the default head's meshes (``head`` must be it)."""
    from face import load_default_face

    h = head if head is not None else load_default_face()
    arrays = makehuman.asset()
    where = makehuman.Hm08Index(arrays, UNIT_MESHES)
    out: dict[str, FloatArray] = {}
    for mesh in UNIT_MESHES:
        n = h.meshes[mesh].n_vertices
        units = np.zeros((len(ARKIT_NAMES), n, 3))
        for k, name in enumerate(ARKIT_NAMES):
            local, keep = where.local(mesh, arrays[f"unit_{name}_index"])
            units[k, local] = arrays[f"unit_{name}_delta"][keep]
        out[mesh] = units
    return out


@dataclass(frozen=True, eq=False)
class ArkitMap:
    """Parameters to ARKit weights: ``positive`` and ``negative`` (k, 52) give the weights
    of each parameter at +1 and at -1 (``parameters`` names the k); ``residual`` per
    parameter (and sign, ``name`` or ``-name``): ``(relative_rms, max_error_m)``."""

    parameters: tuple[str, ...]
    positive: FloatArray
    negative: FloatArray
    residual: dict[str, tuple[float, float]]

    def weights(self, params: ArrayLike) -> FloatArray:
        """ARKit weights (..., 52) in [0, 1] of parameter vectors (..., k) in
        :attr:`parameters` order (NaN counts as 0: at rest)."""
        p = np.nan_to_num(np.asarray(params, dtype=np.float64), nan=0.0)
        if p.shape[-1] != len(self.parameters):
            raise ValueError(
                f"need {len(self.parameters)} parameter values ({', '.join(self.parameters)}), "
                f"got {p.shape[-1]}"
            )
        w = np.clip(p, 0.0, None) @ self.positive + np.clip(-p, 0.0, None) @ self.negative
        return np.asarray(np.clip(w, 0.0, 1.0))

    def weights_of(self, values: dict[str, float]) -> dict[str, float]:
        """ARKit name -> weight for parameters given by name (missing ones at rest)."""
        unknown = sorted(set(values) - set(self.parameters))
        if unknown:
            raise ValueError(f"unknown parameters {unknown}; known: {', '.join(self.parameters)}")
        vec = np.array([float(values.get(n, 0.0)) for n in self.parameters])
        return dict(zip(ARKIT_NAMES, (float(v) for v in self.weights(vec)), strict=True))

    def reconstruction_error(
        self, head: FaceModel | None = None, samples: int = 32, seed: int = 0
    ) -> dict[str, float]:
        """How well ARKit weights rebuild the skin's deformation at random parameter vectors
        (each in its nominal range, expressions included): the RMS and largest vertex error
        (metres) over the moved vertices, and the RMS relative to the deformation's own."""
        from face import load_default_face

        h = head if head is not None else load_default_face()
        anim = Animator(h)
        units = face_units(h)["skin"]
        index = [anim.parameters.index(n) for n in self.parameters]
        rest = anim.deform(np.zeros(len(anim.parameters)))["skin"]
        rng = np.random.default_rng(seed)
        err2, ref2, worst, count = 0.0, 0.0, 0.0, 0
        for _ in range(samples):
            p = rng.uniform(0.0, 1.0, len(self.parameters))
            for j, name in enumerate(self.parameters):
                if name in _SIGNED:
                    p[j] = rng.uniform(-1.0, 1.0)
            full = np.zeros(len(anim.parameters))
            full[index] = p
            target = anim.deform(full)["skin"] - rest
            built = np.tensordot(self.weights(p), units, axes=1)
            moved = np.linalg.norm(target, axis=1) > 1e-5
            e = np.linalg.norm(built - target, axis=1)[moved]
            err2 += float((e**2).sum())
            ref2 += float((np.linalg.norm(target, axis=1)[moved] ** 2).sum())
            worst = max(worst, float(e.max(initial=0.0)))
            count += int(moved.sum())
        return {
            "rms_m": float(np.sqrt(err2 / max(count, 1))),
            "max_m": worst,
            "relative_rms": float(np.sqrt(err2 / max(ref2, 1e-30))),
        }

    def to_dict(self) -> dict[str, Any]:
        """The map as JSON-ready data (for a client that drives an ARKit avatar itself)."""
        return {
            "parameters": list(self.parameters),
            "arkit": list(ARKIT_NAMES),
            "positive": np.round(self.positive, 6).tolist(),
            "negative": np.round(self.negative, 6).tolist(),
            "residual": {k: list(v) for k, v in self.residual.items()},
        }


_SIGNED = frozenset({"lip_protrusion", "gaze_x", "gaze_y"})
"""Parameters that go below 0 (:mod:`synthesis.types`)."""


class _UnitSolver:
    """Bounded least squares onto the Face Units ``units`` (52, n, 3), reduced once.

    The fit runs over the vertices some unit moves: a vertex no unit moves adds a constant to
    the squared error, whatever the weights. On those rows the system ``A w = b`` has the
    same minimizer as ``R w = Q^T b`` with ``A = Q R`` (the part of ``b`` outside ``A``'s
    columns is a constant too), so the QR factorization is taken once and every parameter's
    fit is a 52-column problem (milliseconds, where the full one took about a second)."""

    def __init__(self, units: FloatArray) -> None:
        self.units = units
        self.used = np.abs(units).max(axis=(0, 2)) > 1e-5
        a = units[:, self.used].reshape(len(units), -1).T
        # A unit that moves none of these vertices (tongueOut on the skin) is left at 0: the
        # fit cannot see it, and would give it any value.
        self.active = np.abs(a).max(axis=0) > 0
        self.q, self.r = np.linalg.qr(a[:, self.active])

    def fit(self, target: FloatArray) -> tuple[FloatArray, tuple[float, float]]:
        """Weights (52,) in [0, 1] with the units summing closest to ``target`` (n, 3), and
        the residual (relative RMS over moved vertices, largest error in metres)."""
        from scipy.optimize import lsq_linear

        units = self.units
        moved = np.linalg.norm(target, axis=1) > 1e-5
        if not moved.any():
            return np.zeros(len(units)), (0.0, 0.0)
        w = np.zeros(len(units))
        rhs = self.q.T @ target[self.used].ravel()
        w[self.active] = lsq_linear(self.r, rhs, bounds=(0.0, 1.0)).x
        built = np.tensordot(w, units, axes=1)
        e = np.linalg.norm(built - target, axis=1)
        ref = (np.linalg.norm(target[moved], axis=1) ** 2).sum()
        return w, (float(np.sqrt((e[moved] ** 2).sum() / ref)), float(e.max()))


def fit_arkit_map(
    head: FaceModel | None = None,
    parameters: tuple[str, ...] | None = None,
    animator: Animator | None = None,
) -> ArkitMap:
    """Fit the map (see the module docstring) for ``parameters`` (default: every parameter
    of the head that moves its skin) of the default head (``animator``: its animator, if
    one is at hand)."""
    from face import load_default_face
    from face.gltf import linear_map

    h = head if head is not None else load_default_face()
    anim = animator if animator is not None else Animator(h)
    _, deltas = linear_map(anim)
    skin = deltas["skin"]
    solver = _UnitSolver(face_units(h)["skin"])
    names = parameters if parameters is not None else tuple(
        n for q, n in enumerate(anim.parameters) if np.abs(skin[q]).max() > 1e-7
    )  # fmt: skip
    pos = np.zeros((len(names), len(ARKIT_NAMES)))
    neg = np.zeros_like(pos)
    residual: dict[str, tuple[float, float]] = {}
    for j, name in enumerate(names):
        col = skin[anim.parameters.index(name)]
        pos[j], residual[name] = solver.fit(col)
        if name in _SIGNED:
            neg[j], residual[f"-{name}"] = solver.fit(-col)
    return ArkitMap(tuple(names), pos, neg, residual)


@functools.lru_cache(maxsize=1)
def default_arkit_map() -> ArkitMap:
    """The default head's map, fitted once per process."""
    return fit_arkit_map()
