"""Fixtures for the face tests: a small synthetic "mouth" sheet and the default head.

The synthetic head is a flat grid (1 mm spacing) with a slit along y = -0.5 mm between
x = -12 and +12 mm: the upper lip's edge is the row y = 0, the lower lip's the row y = -1 mm,
joined only beyond the corners. Its curves are hand-made so expectations can be computed by
hand.
"""

from __future__ import annotations

import os

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np
import pytest

from face import Animator, load_default_face
from face.model import Curve, FaceModel, FeaturePoint, MeshPart, Overlap

MM = 0.001
X_RANGE = (-20, 20)
Y_RANGE = (-15, 15)
CORNER = 12


def grid_mesh() -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) in metres and faces (m, 3) of the slit grid."""
    xs = np.arange(X_RANGE[0], X_RANGE[1] + 1)
    ys = np.arange(Y_RANGE[0], Y_RANGE[1] + 1)
    gx, gy = np.meshgrid(xs, ys, indexing="xy")
    verts = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)]) * MM
    nx = len(xs)
    faces = []
    for j in range(len(ys) - 1):
        for i in range(nx - 1):
            a, b = j * nx + i, j * nx + i + 1
            c, d = a + nx, b + nx
            # The quad between rows y = -1 and y = 0 is left out inside the corners: the slit.
            if ys[j] == -1 and xs[i] >= -CORNER and xs[i + 1] <= CORNER:
                continue
            faces += [(a, b, d), (a, d, c)]
    return verts, np.asarray(faces, dtype=np.int64)


def vertex_at(verts: np.ndarray, x_mm: float, y_mm: float) -> int:
    """Index of the grid vertex at (x, y) millimetres."""
    d = np.linalg.norm(verts[:, :2] - np.array([x_mm, y_mm]) * MM, axis=1)
    return int(np.argmin(d))


def make_grid_head(
    curves: tuple[Curve, ...], basis: dict | None = None, overlap: Overlap | None = None
) -> FaceModel:
    """A head on the slit grid with feature points on both lip edges and a 'brow' row."""
    verts, faces = grid_mesh()
    spots = {
        "2.6": (6, 0),
        "2.2": (0, 0),
        "2.7": (-6, 0),
        "2.8": (6, -1),
        "2.3": (0, -1),
        "2.9": (-6, -1),
        "4.1": (8, 7),
        "4.2": (0, 7),
        "4.3": (-8, 7),
        "5.1": (0, 12),
    }
    fps = {}
    for name, (x, y) in spots.items():
        i = vertex_at(verts, x, y)
        fps[name] = FeaturePoint(name, "skin", tuple(verts[i]), vertex=i)
    groups = {
        "upper": np.flatnonzero(verts[:, 1] >= -1e-9),
        "lower": np.flatnonzero(verts[:, 1] <= -MM + 1e-9),
    }
    return FaceModel(
        name="grid",
        meshes={"skin": MeshPart("skin", verts, faces, groups=groups)},
        feature_points=fps,
        curves=curves,
        basis=basis or {},
        overlap=overlap or Overlap(6.0, 3.6),
    )


UPPER_CURVE = Curve("upper", "skin", ("2.6", "2.2", "2.7"), "open", 4 * MM, "alpha")
BROW_CURVE = Curve("brow", "skin", ("4.1", "4.2", "4.3"), "open", 6 * MM, "alpha")


@pytest.fixture(scope="session")
def default_head() -> FaceModel:
    return load_default_face()


@pytest.fixture(scope="session")
def default_animator(default_head: FaceModel) -> Animator:
    return Animator(default_head)
