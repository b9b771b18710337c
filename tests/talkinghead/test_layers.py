"""The dependency direction of DESIGN.md, checked on the source: every ``import`` statement
(module level or inside a function) of every package is parsed, and a fresh interpreter that
imports all of ``controller`` must not have loaded ``face``, ``sim`` or the app layer."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from tests.harness.layers import imported_packages

ROOT = Path(__file__).resolve().parents[2]
PROJECT = ("synthesis", "face", "controller", "sim", "firmware_proto", "talkinghead", "capture")
FORBIDDEN: dict[str, set[str]] = {
    "synthesis": {"face", "controller", "sim", "firmware_proto", "talkinghead", "capture"},
    "face": {"controller", "sim", "firmware_proto", "talkinghead", "capture"},
    "controller": {"face", "sim", "firmware_proto", "talkinghead", "capture"},
    "sim": {"synthesis", "face", "controller", "talkinghead", "capture"},
    "firmware_proto": {"synthesis", "face", "controller", "sim", "talkinghead", "capture"},
    "capture": {"face", "controller", "sim", "firmware_proto", "talkinghead"},
}
"""Packages each package must not import; the app layer (talkinghead) may import them all."""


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


def test_only_the_driver_imports_the_sdk() -> None:
    importers = [
        path.relative_to(ROOT).as_posix()
        for package in PROJECT
        for path in sorted((ROOT / package).rglob("*.py"))
        if "dynamixel_sdk" in imported_packages(path)
    ]
    assert importers, "the driver imports dynamixel_sdk somewhere in controller/dxl/"
    assert [p for p in importers if not p.startswith("controller/dxl/")] == []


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
    assert len(stages) >= 6  # session, simulator, producer, audio, outputs, mimic
    offenders = [
        f"{path.relative_to(ROOT)} imports talkinghead.commands"
        for path in stages
        if _imports_commands(path)
    ]
    assert offenders == []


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
