"""The ``mediapipe`` preset: feature points, curves, jaw and basis for any mesh in MediaPipe's
468-landmark face topology, where vertex i is landmark i (data, derived from the layout).

Source of the landmark numbers: MediaPipe's face landmarker (Apache-2.0), whose lip
connections give the four lip contours in order, and its canonical face model, where the
landmarks below sit (13/14 the inner lips' midline, 61/291 the mouth corners, 152 the chin,
4 the nose tip, 234/454 the face's sides by the ears). Nothing of MediaPipe is shipped: only
these numbers, and the rules that scale the default head's rig to the mesh.

Scaled to the mesh: everything here is relative to the mouth's own frame and width
(:func:`face.lips.mouth_frame`, corner 78 to corner 308): the basis is the default head's
(:mod:`face.default_head`), its millimetres multiplied by ``width / 48.8 mm`` and turned into
the mouth's axes; zone sizes likewise; the jaw hinge sits where the default head's does
relative to its mouth (0.47 widths above the corners' line and 1.53 behind it). The units are
told from the mouth's width (metres, centimetres as in MediaPipe's canonical model, or
millimetres), else the mesh is scaled to a 5 cm mouth with a warning note.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from face import default_head, hm08
from face.lips import mouth_frame
from face.model import FeaturePoint, vec3
from face.mouth import REFERENCE_MOUTH

FloatArray = NDArray[np.float64]

LANDMARKS = 468
"""Vertices of the topology (478 with the irises; those ten are ignored)."""

INNER_UPPER = (78, 191, 80, 81, 82, 13, 312, 311, 310, 415, 308)
INNER_LOWER = (78, 95, 88, 178, 87, 14, 317, 402, 318, 324, 308)
OUTER_UPPER = (61, 185, 40, 39, 37, 0, 267, 269, 270, 409, 291)
OUTER_LOWER = (61, 146, 91, 181, 84, 17, 314, 405, 321, 375, 291)
"""The lip contours, right corner (78, 61) to left corner (308, 291): MediaPipe's lip
connections chained in order."""

FEATURE_POINTS: dict[str, int] = {
    "2.2": 13,
    "2.3": 14,
    "2.4": 308,
    "2.5": 78,
    "2.6": 311,  # halfway along the upper inner contour to the left corner
    "2.7": 81,
    "2.8": 402,
    "2.9": 178,
    "8.1": 0,
    "8.2": 17,
    "8.3": 291,
    "8.4": 61,
    "8.5": 269,
    "8.6": 39,
    "8.7": 405,
    "8.8": 181,
    "8.10": 267,  # the left peak of the Cupid's bow
    "8.9": 37,
    "2.1": 152,  # bottom of the chin
    "2.10": 199,  # chin boss
    "2.11": 378,  # left chin corner, on the face oval
    "2.12": 149,
    "2.13": 397,  # left jaw angle
    "2.14": 172,
    "5.1": 436,  # cheeks beside the mouth corners
    "5.2": 216,
    "9.3": 4,  # nose tip
    "9.15": 2,  # below the nose
}
"""MPEG-4 feature point -> MediaPipe landmark (its vertex index)."""

CURVES = tuple(c for c in hm08.CURVES if c[1] == "skin" and c[0] != "mouth_floor")
"""The default head's skin curves (lips in four open pieces, jaw line, chin, cheeks)."""

HINGE = (0.47, -1.53)
"""The jaw hinge in mouth widths from the corners' midpoint: up (y) and forward (z)."""


def _units(width: float) -> tuple[str, float, str | None]:
    for unit, factor in (("m", 1.0), ("cm", 0.01), ("mm", 0.001)):
        if 0.025 <= width * factor <= 0.09:
            return unit, 1.0, None
    scale = 0.05 / width
    return (
        "m",
        scale,
        (f"the mouth is {width:.4g} mesh units wide, which fits no unit; scaled to 5 cm"),
    )


def features(vertices: FloatArray) -> dict[str, Any]:
    """The feature file (as a dict, in the JSON form) for a MediaPipe-topology mesh.

    ``vertices`` (468 or 478, 3) in the mesh file's own units. ``ValueError`` if the mesh
    has another vertex count or a degenerate mouth.
    """
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) not in (LANDMARKS, LANDMARKS + 10):
        raise ValueError(
            f"--features mediapipe needs a mesh in MediaPipe's {LANDMARKS}-landmark topology "
            f"(vertex i is landmark i); this one has {len(v)} vertices"
        )
    width_raw = float(np.linalg.norm(v[308] - v[78]))
    if width_raw <= 0:
        raise ValueError("landmarks 78 and 308 (the mouth corners) coincide")
    units, extra, note = _units(width_raw)
    factor = {"m": 1.0, "cm": 0.01, "mm": 0.001}[units] * extra
    pts = {
        n: FeaturePoint(n, "skin", vec3(v[i] * factor), vertex=i) for n, i in FEATURE_POINTS.items()
    }
    origin, axes = mouth_frame(pts)
    width = width_raw * factor
    k = width / REFERENCE_MOUTH  # this mouth per default head mouth

    def to_file(d_mm: tuple[float, ...]) -> list[float]:
        # mm on the default head -> this mouth's frame, in the file's units
        return list(np.asarray(d_mm) @ axes * 0.001 * k / factor)

    basis = {
        param: {p: to_file(d) for p, d in table.items() if p in FEATURE_POINTS}
        for param, table in (
            ("lip_opening", default_head.OPENING_MM),
            ("lip_protrusion", default_head.PROTRUSION_MM),
            ("upper_lip_raise", default_head.RAISE_MM),
        )
    }
    pivot = origin + axes[1] * HINGE[0] * width + axes[2] * HINGE[1] * width
    spec: dict[str, Any] = {
        "name": "mediapipe",
        "units": units,
        "feature_points": {n: {"mesh": "skin", "vertex": i} for n, i in FEATURE_POINTS.items()},
        "contours": {"inner_upper": list(INNER_UPPER), "inner_lower": list(INNER_LOWER)},
        "curves": [
            {
                "name": name,
                "mesh": "skin",
                "points": list(points),
                "kind": kind,
                "zone_size": zone * k / factor,
                "weight": weight,
            }
            for name, _, points, kind, zone, weight in CURVES
        ],
        "jaw": {
            "pivot": list(pivot / factor),
            "axis": list(axes[0]),
            "max_angle_deg": default_head.JAW_MAX_DEG,
            "meshes": [],
        },
        "basis": basis,
        "jaw_basis": "hinge",
        "overlap": {"c1": default_head.OVERLAP.c1, "c2": default_head.OVERLAP.c2},
        "lip_press": 0.003 * k / factor,
    }
    if extra != 1.0:
        spec["scale"] = extra
    if note is not None:
        spec["note"] = note
    return spec
