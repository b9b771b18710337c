"""ARKit out: the 52 Face Units as ARKit-named morph targets, the parameters-to-ARKit map and
its stated residual, the Khronos glTF validator on the export, and ``trajectory --arkit``.

The expression parameters are defined as sums of Face Units (:mod:`face.expressions`), so
their map is known in closed form; the speech parameters are not, and their residual is
what is stated. The glTF is read back by pygltflib (the independent reader of
test_gltf.py), driven by ARKit weights alone, and compared with the animator's own deform.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pygltflib
import pytest

from face import Animator, load_default_face, makehuman
from face.arkit import ARKIT_NAMES, ArkitMap, default_arkit_map, face_units
from face.expressions import EXPRESSION_UNITS
from face.gltf import gltf_bytes
from synthesis.types import Trajectory
from tests.face.test_gltf import viewer_vertices

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
VALIDATOR = ROOT / "node_modules" / "gltf-validator" / "package.json"

RECONSTRUCTION = {"relative_rms": 0.45, "max_m": 0.012}
"""The stated bound on what ARKit weights miss of the skin's deformation at random parameter
vectors (measured: relative RMS 0.35, largest vertex error 9 mm; the Face Units are not the
paper's curves, so the lips' and jaw's shapes come out about 60 % of the way)."""


@pytest.fixture(scope="module")
def arkit() -> ArkitMap:
    return default_arkit_map()


def test_the_52_arkit_names_are_the_heads_face_units() -> None:
    assert len(ARKIT_NAMES) == len(set(ARKIT_NAMES)) == 52
    arrays = makehuman.asset()
    units = {k[5:-6] for k in arrays if k.startswith("unit_") and k.endswith("_index")}
    assert units == set(ARKIT_NAMES)


def test_expressions_map_onto_their_own_face_units_exactly(arkit: ArkitMap) -> None:
    for name in ("blink", "brow_raise", "smile", "frown"):
        weights = arkit.weights_of({name: 1.0})
        expected = {u: w for u, w in EXPRESSION_UNITS[name].items() if w > 0}
        got = {u: w for u, w in weights.items() if w > 0.01}
        assert got.keys() == expected.keys(), name
        for unit, w in expected.items():
            assert got[unit] == pytest.approx(w, abs=1e-3), (name, unit)
        assert arkit.residual[name][0] < 1e-3
    # gaze_x +1 = half "look out" on the left eye and half "look in" on the right, minus
    # their opposites; without negative weights the map takes the positive halves, doubled.
    w = arkit.weights_of({"gaze_x": 1.0})
    assert w["eyeLookOutLeft"] > 0.9 and w["eyeLookInRight"] > 0.9
    assert w["eyeLookInLeft"] < 0.05 and w["eyeLookOutRight"] < 0.05


def test_speech_parameters_reach_for_the_right_units(arkit: ArkitMap) -> None:
    top = {
        name: max(arkit.weights_of({name: 1.0}).items(), key=lambda kv: kv[1])[0]
        for name in ("jaw_rotation", "lip_protrusion", "lip_opening")
    }
    assert top["jaw_rotation"] == "jawOpen"
    assert top["lip_protrusion"] == "mouthPucker"
    assert top["lip_opening"].startswith("mouthLowerDown")
    spread = arkit.weights_of({"lip_protrusion": -1.0})
    assert spread["mouthPucker"] < 1e-6
    rest = arkit.weights(np.zeros(len(arkit.parameters)))
    assert np.all(rest == 0.0)
    with pytest.raises(ValueError, match="unknown parameters"):
        arkit.weights_of({"nose_wiggle": 1.0})


def test_arkit_weights_rebuild_the_deformation_within_the_stated_error(arkit: ArkitMap) -> None:
    err = arkit.reconstruction_error(samples=24, seed=3)
    print(f"\nARKit reconstruction of the skin at random parameter vectors: {err}")
    assert err["relative_rms"] <= RECONSTRUCTION["relative_rms"]
    assert err["max_m"] <= RECONSTRUCTION["max_m"]
    # Against doing nothing (all weights 0: relative RMS 1), the map explains most of it.
    assert err["relative_rms"] < 0.5
    for name, (rel, worst) in arkit.residual.items():
        assert 0.0 <= rel < 0.6 and worst < RECONSTRUCTION["max_m"], name


@pytest.fixture(scope="module")
def exported(arkit: ArkitMap) -> tuple[pygltflib.GLTF2, Animator, bytes]:
    head = load_default_face()
    anim = Animator(head)
    data = gltf_bytes(head, anim, arkit=True)
    return pygltflib.GLTF2.load_from_bytes(data), anim, data


def test_the_export_carries_the_arkit_morph_targets(
    exported: tuple[pygltflib.GLTF2, Animator, bytes], arkit: ArkitMap
) -> None:
    g, anim, _ = exported
    skin = next(m for m in g.meshes if m.name == "skin")
    names = skin.extras["targetNames"]
    assert set(ARKIT_NAMES) - {"tongueOut"} <= set(names)  # tongueOut moves the tongue only
    tongue = next(m for m in g.meshes if m.name == "tongue")
    assert "tongueOut" in tongue.extras["targetNames"]
    assert g.scenes[0].extras["arkit_map"]["arkit"] == list(ARKIT_NAMES)
    # Driven by ARKit weights alone (every parameter's own target at 0), the file shows the
    # skin as the animator deforms it, within the stated error.
    rng = np.random.default_rng(5)
    units = face_units(anim.head)["skin"]
    rest = anim.deform(np.zeros(len(anim.parameters)))["skin"]
    for _ in range(3):
        p = rng.uniform(0.0, 1.0, len(arkit.parameters))
        weights = dict(zip(ARKIT_NAMES, arkit.weights(p), strict=True))
        shown = viewer_vertices(g, {**{n: 0.0 for n in anim.parameters}, **weights})["skin"]
        np.testing.assert_allclose(
            shown - rest, np.tensordot(arkit.weights(p), units, axes=1), atol=1e-6
        )
        full = np.zeros(len(anim.parameters))
        full[[anim.parameters.index(n) for n in arkit.parameters]] = p
        target = anim.deform(full)["skin"]
        assert np.linalg.norm(shown - target, axis=1).max() <= RECONSTRUCTION["max_m"]


def _validate(path: Path) -> dict[str, object]:
    if shutil.which("node") is None or not VALIDATOR.is_file():
        pytest.skip("gltf-validator is not installed (tools/npm_deps.sh, with Node.js)")
    done = subprocess.run(
        ["node", str(ROOT / "tools" / "validate_gltf.mjs"), str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.stdout, done.stderr
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


def test_the_khronos_validator_finds_no_error(
    exported: tuple[pygltflib.GLTF2, Animator, bytes], tmp_path: Path
) -> None:
    _, anim, data = exported
    path = tmp_path / "arkit.glb"
    path.write_bytes(data)
    report = _validate(path)
    assert report["errors"] == 0, report["messages"]
    plain = tmp_path / "plain.glb"
    plain.write_bytes(gltf_bytes(anim.head, anim))
    assert _validate(plain)["errors"] == 0
    # The validator does find errors: an accessor that claims more than its buffer holds.
    g = pygltflib.GLTF2.load_from_bytes(data)
    g.accessors[0].count *= 100
    broken = tmp_path / "broken.glb"
    g.save_binary(str(broken))
    assert int(_validate(broken)["errors"]) > 0  # type: ignore[call-overload]


def test_trajectory_arkit_writes_the_weights_of_the_parameters(
    tmp_path: Path, arkit: ArkitMap
) -> None:
    def run(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "talkinghead", "trajectory", "Máma mele maso.", *args],
            capture_output=True,
            text=True,
            timeout=300,
        )

    params, weights = tmp_path / "p.csv", tmp_path / "w.csv"
    assert run("--out", str(params)).returncode == 0
    done = run("--arkit", "--out", str(weights))
    assert done.returncode == 0, done.stderr
    p, w = Trajectory.from_csv(params), Trajectory.from_csv(weights)
    assert w.names == ARKIT_NAMES
    np.testing.assert_allclose(w.times, p.times)
    assert np.all((w.values >= 0.0) & (w.values <= 1.0))
    vec = np.zeros((len(p), len(arkit.parameters)))
    for j, name in enumerate(arkit.parameters):
        if name in p.names:
            vec[:, j] = p.column(name)
    np.testing.assert_allclose(w.values, arkit.weights(vec), atol=2e-5)
    assert w.column("jawOpen").max() > 0.1  # "Máma" opens the jaw
    bad = run("--arkit", "--out", str(tmp_path / "w.TextGrid"))
    assert bad.returncode == 2 and ".csv" in bad.stderr
