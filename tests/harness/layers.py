"""The import statements of a source file, parsed (the layer tests of the app and of the
device-side package share it)."""

from __future__ import annotations

import ast
from pathlib import Path

PROJECT: tuple[str, ...] = (
    "synthesis",
    "face",
    "controller",
    "sim",
    "firmware_proto",
    "talkinghead",
    "capture",
    "dynamixel",
)
"""The project's packages, the folders at the repository root that hold them."""


def imported_packages(path: Path) -> set[str]:
    """Top-level names of every module ``path`` imports (absolute imports only)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            names.add(node.args[0].value.split(".")[0])
    return names


def imported_modules(path: Path, root: Path) -> set[str]:
    """Dotted names ``path`` imports, relative imports resolved against ``root``.

    ``from a.b import c`` gives ``a.b.c`` (``c`` may be a name rather than a module; the
    prefix is what the layer rules read), ``import a.b`` gives ``a.b``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    parts = list(path.relative_to(root).with_suffix("").parts)
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                # ``from . import x`` in a/b/m.py is a.b.x; each further dot climbs a package.
                base = parts[: len(parts) - node.level]
                module = ".".join([*base, *([node.module] if node.module else [])])
            else:
                module = node.module or ""
            names.update(f"{module}.{alias.name}" for alias in node.names)
    return names
