"""The dependency direction of DESIGN.md, checked on the source: every ``import`` statement
(module level or inside a function) of every package is parsed, and a fresh interpreter that
imports all of ``controller`` must not have loaded ``face``, ``sim`` or the app layer. The
third-party libraries stay in the package that wraps them, the app layer's reusable parts
import no command, and a test imports no other package's test modules (what several share
lives in ``tests/harness``)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from tests.harness.layers import PROJECT, imported_modules, imported_packages

ROOT = Path(__file__).resolve().parents[2]
FORBIDDEN: dict[str, set[str]] = {
    "synthesis": set(PROJECT) - {"synthesis"},  # the core types stand on nothing
    "face": {"controller", "sim", "firmware_proto", "talkinghead", "capture", "dynamixel"},
    "controller": {"face", "sim", "firmware_proto", "talkinghead", "capture"},
    "sim": {"synthesis", "face", "controller", "talkinghead", "capture"},
    "firmware_proto": {"synthesis", "face", "controller", "sim", "talkinghead", "capture"},
    "capture": {"face", "controller", "sim", "firmware_proto", "talkinghead", "dynamixel"},
    # The device-side codec runs under MicroPython on the node: it stands on nothing else.
    "dynamixel": set(PROJECT) - {"dynamixel"},
}
"""Packages each package must not import; the app layer (talkinghead) may import them all."""

THIRD_PARTY: dict[str, tuple[str, ...]] = {
    # Rendering and meshes are the face's; the app may call them, nothing below the face.
    "pyrender": ("face/", "talkinghead/"),
    "trimesh": ("face/", "talkinghead/"),
    "OpenGL": ("face/", "talkinghead/"),
    # Learning and the phonetics libraries are synthesis's.
    "sklearn": ("synthesis/", "talkinghead/"),
    "joblib": ("synthesis/", "talkinghead/"),
    "panphon": ("synthesis/",),
    "praatio": ("synthesis/",),
    "espeakng_loader": ("synthesis/",),
    # The camera and the face detector are capture's alone (mimic goes through capture).
    "mediapipe": ("capture/",),
    "cv2": ("capture/",),
    # The vendor SDK is wrapped in one place; the serial port by the driver and the sim.
    "dynamixel_sdk": ("controller/dxl/",),
    "serial": ("controller/dxl/", "sim/"),
    # The web stack is the service's, the sound card the audio stage's.
    "starlette": ("talkinghead/serve/",),
    "uvicorn": ("talkinghead/serve/",),
    "sounddevice": ("talkinghead/stages/",),
}
"""Where each wrapped third-party library may be imported (path prefixes from the root)."""


def test_the_parser_sees_function_level_imports(tmp_path: Path) -> None:
    src = tmp_path / "m.py"
    src.write_text(
        "import os\ndef f():\n    from sim import PtyServer\n    import face.video\n"
        "    importlib.import_module('talkinghead.cli')\n",
        encoding="utf-8",
    )
    assert imported_packages(src) == {"os", "sim", "face", "talkinghead"}


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_package_imports_only_what_it_may(package: str) -> None:
    offenders = [
        f"{path.relative_to(ROOT)} imports {name}"
        for path in sorted((ROOT / package).rglob("*.py"))
        for name in sorted(imported_packages(path) & FORBIDDEN[package])
    ]
    assert offenders == []


def _importers(library: str) -> list[str]:
    return [
        path.relative_to(ROOT).as_posix()
        for package in PROJECT
        for path in sorted((ROOT / package).rglob("*.py"))
        if library in imported_packages(path)
    ]


def test_only_the_driver_imports_the_sdk() -> None:
    importers = _importers("dynamixel_sdk")
    assert importers, "the driver imports dynamixel_sdk somewhere in controller/dxl/"
    assert [p for p in importers if not p.startswith("controller/dxl/")] == []


@pytest.mark.parametrize("library", sorted(THIRD_PARTY))
def test_third_party_libraries_stay_in_their_package(library: str) -> None:
    importers = _importers(library)
    # The rule is about a library the project really uses: its home imports it.
    assert importers, f"nothing imports {library}; drop its row from THIRD_PARTY"
    homes = THIRD_PARTY[library]
    assert [p for p in importers if not p.startswith(homes)] == []


def test_importing_all_of_controller_loads_no_face_sim_or_app() -> None:
    modules = sorted(
        "controller." + ".".join(p.relative_to(ROOT / "controller").with_suffix("").parts)
        for p in (ROOT / "controller").rglob("*.py")
        if p.name != "__init__.py"
    )
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}:\n"
        "    importlib.import_module(m)\n"
        "print(sorted({n.split('.')[0] for n in sys.modules} & "
        "{'face', 'sim', 'talkinghead', 'firmware_proto'}))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"
    assert len(modules) >= 10  # the hardware layer is all there, not an empty package


def test_there_is_no_app_code_left_in_controller() -> None:
    for moved in ("cli.py", "__main__.py", "session.py", "report.py", "audio.py", "commands"):
        assert not (ROOT / "controller" / moved).exists(), moved


def test_the_stages_import_no_command() -> None:
    # Commands and the service compose stages; a stage that reached back into a command
    # would make the reusable part depend on one CLI entry point.
    stages = sorted((ROOT / "talkinghead" / "stages").rglob("*.py"))
    assert len(stages) >= 6  # bus, playback, say, simulator, producer, audio, outputs, mimic
    offenders = [
        f"{path.relative_to(ROOT)} imports talkinghead.commands"
        for path in stages
        if _imports_commands(path)
    ]
    assert offenders == []


def test_only_the_command_line_imports_the_commands() -> None:
    # The same for the rest of the app layer (serve/, the report, validate, limits, ...):
    # only cli.py, which dispatches to them, and the commands themselves may.
    app = ROOT / "talkinghead"
    outside = [
        p
        for p in sorted(app.rglob("*.py"))
        if p.relative_to(app).parts[0] not in ("commands", "cli.py", "__main__.py")
    ]
    assert any(p.parts[-2] == "serve" for p in outside)
    assert [str(p.relative_to(ROOT)) for p in outside if _imports_commands(p)] == []
    assert _imports_commands(app / "cli.py")  # the check sees a real importer


def _test_files() -> list[Path]:
    return sorted((ROOT / "tests").rglob("*.py")) + sorted((ROOT / "benchmarks").rglob("*.py"))


def _foreign_test_imports(path: Path, root: Path = ROOT) -> list[str]:
    """Modules of ``tests`` that ``path`` imports and may not: another package's tests.

    A file in ``tests/<pkg>/`` may import ``tests.<pkg>`` and ``tests.harness``; everything
    else (``tests/harness`` itself, ``tests/*.py``, ``benchmarks/``) only ``tests.harness``."""
    rel = path.relative_to(root).parts
    own = {"tests.harness"}
    if rel[0] == "tests" and len(rel) > 2:
        own.add(f"tests.{rel[1]}")
    return sorted(
        name
        for name in imported_modules(path, root)
        if name.split(".")[0] == "tests" and not any(name.startswith(f"{o}.") for o in own)
    )


def test_the_import_rule_sees_another_packages_test_module(tmp_path: Path) -> None:
    fake_root = tmp_path
    (fake_root / "tests" / "talkinghead").mkdir(parents=True)
    src = fake_root / "tests" / "talkinghead" / "test_x.py"
    src.write_text(
        "from tests.controller.conftest import head\nfrom tests.harness.fakes import Bus\n"
        "from tests.talkinghead.test_cli_sim import _wait_for\nfrom ..face import conftest\n",
        encoding="utf-8",
    )
    assert imported_modules(src, fake_root) == {
        "tests.controller.conftest.head",
        "tests.harness.fakes.Bus",
        "tests.talkinghead.test_cli_sim._wait_for",
        "tests.face.conftest",
    }
    assert _foreign_test_imports(src, fake_root) == [
        "tests.controller.conftest.head",
        "tests.face.conftest",
    ]


def test_tests_and_benchmarks_import_no_other_packages_tests() -> None:
    files = _test_files()
    assert len(files) > 100
    offenders = {str(p.relative_to(ROOT)): bad for p in files if (bad := _foreign_test_imports(p))}
    assert offenders == {}


def _imports_commands(path: Path) -> bool:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            if any(a.name.startswith("talkinghead.commands") for a in node.names):
                return True
        elif (
            isinstance(node, ast.ImportFrom)
            and node.level == 0
            and node.module
            and (
                node.module.startswith("talkinghead.commands")
                or (node.module == "talkinghead" and any(a.name == "commands" for a in node.names))
            )
        ):
            return True
    return False
