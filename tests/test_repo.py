"""Rules about the repository's shape that no single package's tests see: every module stays
under 500 lines, every package has a README that names each of its modules (so a newcomer
finds a concept from the README without reading the tree), and the complexity exemptions in
pyproject.toml are exactly the functions still being split."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from tests.harness.layers import PROJECT

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = (*PROJECT, "tools")
"""Folders of Python modules a README describes (tests/ and benchmarks/ are described by the
top README's Tests section and each file's docstring)."""

MAX_LINES = 500

TOO_LONG_FOR_NOW: dict[str, str] = {
    # A module being split goes here with who splits it; the test below fails on a line
    # that is no longer needed. None since #21 landed.
}
"""Modules over MAX_LINES today, each with the work package that owns shortening it."""


def _modules() -> list[Path]:
    folders = (*PACKAGES, "tests", "benchmarks")
    return sorted(p for folder in folders for p in (ROOT / folder).rglob("*.py"))


def _lines(path: Path) -> int:
    return len(path.read_text(encoding="utf-8").splitlines())


def test_no_module_is_over_500_lines() -> None:
    modules = _modules()
    assert len(modules) > 300  # the walk sees the whole project
    too_long = {
        rel: n
        for p in modules
        if (n := _lines(p)) > MAX_LINES
        and (rel := p.relative_to(ROOT).as_posix()) not in TOO_LONG_FOR_NOW
    }
    assert too_long == {}, "split these modules (or, while a WP splits one, list it here)"


def test_each_allowance_is_still_needed() -> None:
    stale = [
        f"{rel} ({owner})"
        for rel, owner in TOO_LONG_FOR_NOW.items()
        if not ((ROOT / rel).exists() and _lines(ROOT / rel) > MAX_LINES)
    ]
    assert stale == [], "split or short now: drop these from TOO_LONG_FOR_NOW"


def readme_misses(package: Path) -> list[str]:
    """Modules of ``package`` (paths relative to it) its README.md does not name.

    A module is named by its path relative to the package (``models/cart.py``), alone or as
    the end of a longer path (``synthesis/models/cart.py``), not inside another name
    (``audio.py`` does not name ``io.py``). ``__init__.py`` and ``__main__.py`` need no row:
    the package and ``python -m`` are described by the README itself."""
    text = (package / "README.md").read_text(encoding="utf-8")
    missing = []
    for path in sorted(package.rglob("*.py")):
        if path.name in ("__init__.py", "__main__.py"):
            continue
        rel = path.relative_to(package).as_posix()
        if not re.search(rf"(?<![\w.-]){re.escape(rel)}(?![\w])", text):
            missing.append(rel)
    return missing


def test_the_readme_rule_reads_paths_not_substrings(tmp_path: Path) -> None:
    (tmp_path / "models").mkdir()
    for rel in ("io.py", "audio.py", "models/cart.py", "models/base.py", "__init__.py"):
        (tmp_path / rel).write_text("", encoding="utf-8")
    (tmp_path / "README.md").write_text(
        "`audio.py` reads sound; `pkg/models/cart.py` the trees; `base.py` nothing.\n",
        encoding="utf-8",
    )
    assert readme_misses(tmp_path) == ["io.py", "models/base.py"]


@pytest.mark.parametrize("package", PACKAGES)
def test_every_package_readme_names_each_module(package: str) -> None:
    folder = ROOT / package
    assert (folder / "README.md").is_file(), f"{package}/ has no README.md"
    assert readme_misses(folder) == [], f"name these modules in {package}/README.md"


COMPLEXITY = ("C901", "PLR0912", "PLR0915")


def test_each_complexity_exemption_is_still_needed() -> None:
    # pyproject's per-file-ignores may exempt a file whose functions are being split (none
    # is, since #21 landed). Each (file, rule) exempted must still be broken there, and
    # nothing else may be: so a line left behind after its split lands fails here, by name.
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    ignores = config["tool"]["ruff"]["lint"]["per-file-ignores"]
    exempted = {(f, code) for f, codes in ignores.items() for code in codes if code in COMPLEXITY}
    command = [sys.executable, "-m", "ruff", "check", "--no-cache", "--exit-zero"]
    command += ["--select", ",".join(COMPLEXITY), "--config", "lint.per-file-ignores={}"]
    proc = subprocess.run(
        [*command, "--output-format", "json", "."],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
        check=True,
    )
    broken = {
        (Path(v["filename"]).resolve().relative_to(ROOT).as_posix(), v["code"])
        for v in json.loads(proc.stdout)
        if v["code"] in COMPLEXITY
    }
    assert sorted(exempted - broken) == [], "these files meet the rule now: drop their ignores"
    assert sorted(broken - exempted) == [], "split these functions (PLAN_21.md §2)"


def _layout_block() -> str:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("\n## Architecture\n", 1)[1].split("\n## ", 1)[0]
    return section.split("**Layout.**", 1)[1].split("```", 2)[1]


def test_the_readme_layout_shows_every_folder_and_module() -> None:
    # The top README's layout tree is the newcomer's map: every package folder, every
    # subfolder with code, and every module of a package is in it (tests/ and benchmarks/
    # by folder only).
    words = set(re.findall(r"[\w.-]+/?", _layout_block()))
    missing = []
    for top in (*PACKAGES, "tests", "benchmarks"):
        folder = ROOT / top
        if f"{top}/" not in words:
            missing.append(f"{top}/")
        for sub in sorted({p.parent for p in folder.rglob("*.py")} - {folder}):
            if "__pycache__" not in sub.parts and f"{sub.name}/" not in words:
                missing.append(f"{sub.relative_to(ROOT).as_posix()}/")
        if top in PACKAGES:
            missing += [
                p.relative_to(ROOT).as_posix()
                for p in sorted(folder.rglob("*.py"))
                if not p.name.startswith("__") and p.stem not in words
            ]
    assert missing == [], "add these to the layout tree in README.md's Architecture section"


PROTOCOL_OBJECTS = frozenset(
    {
        "dynamixel/protocols.py",  # the device side's (dispatcher, simulator, firmware)
        "controller/dxl/protocol.py",  # the controller's, over dynamixel-sdk
        "controller/dxl/protocol1.py",
        "controller/dxl/protocol2.py",
    }
)
"""The modules where what a protocol does is decided; #21: no branch on its number elsewhere."""


def protocol_branches(source: str) -> list[int]:
    """Lines of ``source`` whose ``if`` (statement or expression) compares something named
    ``protocol`` or ``protocol_number`` with the number 1 or 2."""
    import ast

    def named_protocol(node: ast.expr) -> bool:
        name = node.attr if isinstance(node, ast.Attribute) else getattr(node, "id", "")
        return name in ("protocol", "protocol_number")

    def number(node: ast.expr) -> bool:
        return (
            isinstance(node, ast.Constant)
            and node.value in (1, 2)
            and not isinstance(node.value, bool)
        )

    lines = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, (ast.If, ast.IfExp, ast.While)):
            continue
        for part in ast.walk(node.test):
            if isinstance(part, ast.Compare) and len(part.comparators) == 1:
                left, right = part.left, part.comparators[0]
                if (named_protocol(left) and number(right)) or (
                    named_protocol(right) and number(left)
                ):
                    lines.append(part.lineno)
    return lines


def test_the_protocol_branch_rule_sees_branches_and_not_filters() -> None:
    source = (
        "if bus.protocol == 1:\n    pass\n"  # 1: a branch
        "x = a if 2 != self.protocol_number else b\n"  # 3: a branch
        "ok = [m for m in models if m.protocol == 2]\n"  # a registry filter: no branch
        "if args.protocol == 'both':\n    pass\n"  # a CLI word, not a number
        "if protocol == other:\n    pass\n"  # a comparison of two protocols
    )
    assert protocol_branches(source) == [1, 3]


def test_no_protocol_number_branch_outside_the_protocol_objects() -> None:
    found = {
        rel: lines
        for folder in PACKAGES
        for p in sorted((ROOT / folder).rglob("*.py"))
        if (rel := p.relative_to(ROOT).as_posix()) not in PROTOCOL_OBJECTS
        and (lines := protocol_branches(p.read_text(encoding="utf-8")))
    }
    assert found == {}, "move these into a protocol object (see PROTOCOL_OBJECTS)"
