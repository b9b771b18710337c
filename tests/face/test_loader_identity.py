"""The face loader's output is unchanged by its split into parse -> prepare mouth -> assemble.

Each scenario loads a face through :func:`face.load_face` and fingerprints every field of the
FaceModel (every array's dtype, shape and bytes, every string and number, walked
recursively; float arrays rounded to 1e-12 so that a last-bit BLAS difference on another
machine does not count). ``EXPECTED`` holds the fingerprints computed on the loader before
the split (commit 69390f3, ``face/loader.py`` with ``_build`` in one piece) with::

    python tests/face/test_loader_identity.py

which prints the table below. The scenarios cover every branch of the old ``_build``: a file
round trip of the default face (extras: rest, offsets, rotations, attachments, groups,
framing, jaw), the slit sheet with open_mouth, a measured neutral gap, a default cavity and
default teeth and a jaw with a derived basis, and the MediaPipe preset on an open-mouthed scan.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import trimesh
from scipy.sparse import csr_matrix

from face import load_default_face, load_face, save_face
from face.model import FaceModel

HERE = Path(__file__).resolve().parent
if str(HERE.parents[1]) not in sys.path:  # run as a script from the repository root
    sys.path.insert(0, str(HERE.parents[1]))

from tests.face.conftest import grid_mesh  # noqa: E402
from tests.face.mediapipe_mesh import write_obj  # noqa: E402


def _walk(value: Any, tmp: str, out: hashlib._Hash) -> None:
    """Feed a canonical encoding of ``value`` (nested dataclasses, mappings, sequences,
    arrays, sparse matrices, scalars) into ``out``; ``tmp`` in strings becomes "<tmp>"."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out.update(f"<{type(value).__name__}>".encode())
        for f in dataclasses.fields(value):
            out.update(f.name.encode())
            _walk(getattr(value, f.name), tmp, out)
    elif isinstance(value, csr_matrix):
        out.update(b"<csr>")
        for part in (value.indptr, value.indices, value.data, np.asarray(value.shape)):
            _walk(np.asarray(part), tmp, out)
    elif isinstance(value, np.ndarray):
        a = np.round(value, 12) + 0.0 if value.dtype.kind == "f" else value  # + 0.0: no -0.0
        out.update(f"<{a.dtype.str}{a.shape}>".encode())
        out.update(np.ascontiguousarray(a).tobytes())
    elif isinstance(value, dict) or hasattr(value, "items"):
        out.update(b"<map>")
        for k in sorted(value):
            out.update(repr(k).encode())
            _walk(value[k], tmp, out)
    elif isinstance(value, (tuple, list)):
        out.update(f"<seq{len(value)}>".encode())
        for v in value:
            _walk(v, tmp, out)
    elif isinstance(value, float):
        out.update(repr(round(value, 12) + 0.0).encode())
    elif isinstance(value, str):
        out.update(repr(value.replace(tmp, "<tmp>")).encode())
    else:
        out.update(repr(value).encode())


def fingerprint(face: FaceModel, tmp: Path) -> dict[str, str]:
    """A short hash of each field of ``face``."""
    out = {}
    for f in dataclasses.fields(face):
        h = hashlib.sha256()
        _walk(getattr(face, f.name), str(tmp), h)
        out[f.name] = h.hexdigest()[:16]
    return out


def _default_round_trip(tmp: Path) -> FaceModel:
    return load_face(save_face(load_default_face(), tmp / "default"))


def _sheet(tmp: Path) -> FaceModel:
    """The slit sheet in millimetres with everything the loader adds left to it."""
    feat, mesh_path = _sheet_files(tmp)
    return load_face(feat, mesh_path)


def _sheet_files(tmp: Path) -> tuple[Path, Path]:
    verts, faces = grid_mesh()
    verts = verts.copy()
    verts[verts[:, 1] < -0.0005, 1] -= 0.0015  # open the neutral mouth by 1.5 mm more
    mesh_path = tmp / "sheet.ply"
    trimesh.Trimesh(verts * 1000.0, faces, process=False).export(str(mesh_path))
    spots = {"2.2": (0, 0), "2.6": (6, 0), "2.7": (-6, 0), "2.4": (12, -0.5)}
    spots |= {"2.3": (0, -2.5), "2.8": (6, -2.5), "2.9": (-6, -2.5), "2.5": (-12, -0.5)}
    spots |= {"2.1": (0, -12), "2.10": (0, -8)}
    spec = {
        "name": "sheet",
        "units": "mm",
        "note": "a test sheet",
        "meshes": {"skin": {"color": [0.5, 0.4, 0.3, 1.0], "roughness": 0.4}},
        "feature_points": {
            n: {"mesh": "skin", "position": [x, y, 0.0]} for n, (x, y) in spots.items()
        },
        "curves": [
            {"name": "up", "mesh": "skin", "points": ["2.6", "2.2", "2.7"], "kind": "open"}
            | {"zone_size": 4},
            {"name": "lo", "mesh": "skin", "points": ["2.8", "2.3", "2.9"], "kind": "open"}
            | {"zone_size": 4, "weight": "beta"},
        ],
        "basis": {"lip_opening": {"2.2": [0, 1.0, 0], "2.3": [0, -2.0, 0]}},
        "jaw": {"pivot": [0, 10, -40], "axis": [1, 0, 0], "max_angle_deg": 12, "meshes": []},
        "overlap": {"c1": 0.4},
        "framing": {"target": [0, 0, 0], "height": 40},
        "open_mouth": True,
    }
    feat = tmp / "sheet.json"
    feat.write_text(json.dumps(spec))
    return feat, mesh_path


def _mediapipe(tmp: Path) -> FaceModel:
    return load_face("mediapipe", write_obj(tmp / "face.obj", scale=100.0), open_mouth=True)


SCENARIOS: dict[str, Callable[[Path], FaceModel]] = {
    "default_round_trip": _default_round_trip,
    "sheet_open_mouth": _sheet,
    "mediapipe_preset": _mediapipe,
}

EXPECTED: dict[str, dict[str, str]] = {
    "default_round_trip": {
        "name": "1b09cc88703db832",
        "meshes": "f6bfe664546eaa4b",
        "feature_points": "f002b24f1e31729d",
        "curves": "b41a32fede06a5ac",
        "basis": "77299324cc90f9ea",
        "jaw": "22a341df2c55878d",
        "overlap": "0385f0f7e9c2e3a8",
        "parameters": "75ea557cbcebbcdb",
        "framing": "ca3962ebf4ce07cc",
        "notes": "bcb404db32460d7e",
        "rest": "85aa9450b2fd53ee",
        "offsets": "a85350698b8d07f2",
        "rotations": "beea1e9b37f8c467",
        "attachments": "7e3a2ef3025b281e",
    },
    "mediapipe_preset": {
        "name": "6e75a51c6d05b269",
        "meshes": "9800bf00af1eb89c",
        "feature_points": "0f50ef465b6108d1",
        "curves": "e694353dc2e0a452",
        "basis": "391fad7cb641ba79",
        "jaw": "addc9e8ece17bdde",
        "overlap": "0385f0f7e9c2e3a8",
        "parameters": "080825b9a522df23",
        "framing": "dc937b59892604f5",
        "notes": "38bf92edb81f1fb5",
        "rest": "37c0b1dd35582245",
        "offsets": "a473a2c039f3e927",
        "rotations": "6d100cac1d18bf4b",
        "attachments": "08274f7da9401163",
    },
    "sheet_open_mouth": {
        "name": "2d6ee02e5e810007",
        "meshes": "56a91d6f0f79d330",
        "feature_points": "b7d4f5883478244e",
        "curves": "c420e118ee5336b6",
        "basis": "0c217ed6161d27fb",
        "jaw": "adb14e3338751e5c",
        "overlap": "37369b85cbe62468",
        "parameters": "080825b9a522df23",
        "framing": "c6566a5b6ec625d5",
        "notes": "916262df1d1354e6",
        "rest": "547c9482a4b60542",
        "offsets": "a473a2c039f3e927",
        "rotations": "6d100cac1d18bf4b",
        "attachments": "edacb6b576755d8f",
    },
}


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_every_field_is_what_the_unsplit_loader_gave(scenario: str, tmp_path: Path) -> None:
    got = fingerprint(SCENARIOS[scenario](tmp_path), tmp_path)
    assert got == EXPECTED[scenario]


def test_the_three_steps_are_load_face_and_each_does_its_part(tmp_path: Path) -> None:
    from face.featurefile import parse_feature_file, read_mesh_file
    from face.loader import _assemble
    from face.mouth_prep import prepare_mouth

    feat, mesh_path = _sheet_files(tmp_path)
    spec = json.loads(feat.read_text())
    parsed = parse_feature_file(spec, feat, read_mesh_file(mesh_path, "skin"), str(feat))
    mouth = prepare_mouth(parsed)
    face = _assemble(parsed, mouth)
    assert fingerprint(face, tmp_path) == fingerprint(load_face(feat, mesh_path), tmp_path)
    # Parsing reads and scales the mesh (mm -> m) and touches no vertex otherwise.
    raw = np.asarray(trimesh.load(str(mesh_path), process=False).vertices)
    np.testing.assert_allclose(parsed.meshes["skin"].vertices, raw * 0.001, rtol=0, atol=1e-15)
    # The mouth step closes the 1.5 mm gap: vertices around the mouth move, the sheet's
    # border (its side columns, rows 11 mm or more from the slit) stays; points follow.
    assert mouth.skin is not None
    moved = np.abs(mouth.skin.vertices - parsed.meshes["skin"].vertices).max(axis=1) > 0
    far = (np.abs(raw[:, 0]) >= 20) | (np.abs(raw[:, 1] + 0.75) >= 11)
    assert moved.sum() > 100 and not moved[far].any()
    for fp in mouth.points.values():
        assert fp.vertex is not None
        np.testing.assert_array_equal(fp.position, mouth.skin.vertices[fp.vertex])
    assert set(mouth.parts) == {"mouth_cavity", "upper_teeth", "lower_teeth"}
    assert face.jaw is not None and "lower_teeth" in face.jaw.meshes  # the jaw carries them
    # Refused in the file, no default parts are made.
    spec |= {"default_cavity": False, "default_teeth": False}
    bare = parse_feature_file(spec, feat, read_mesh_file(mesh_path, "skin"))
    assert prepare_mouth(bare).parts == {}


if __name__ == "__main__":
    import tempfile

    table = {}
    for name, make in sorted(SCENARIOS.items()):
        with tempfile.TemporaryDirectory() as d:
            table[name] = fingerprint(make(Path(d)), Path(d))
    print(json.dumps(table, indent=4))
