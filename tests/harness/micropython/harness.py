"""Run the firmware and its portable tests inside MicroPython's WebAssembly build, from pytest.

The WebAssembly build (npm ``@micropython/micropython-webassembly-pyscript``, run with Node.js)
has no host filesystem, so one generated script carries everything: it writes the firmware
packages (every ``firmware_proto/*.py`` and ``dynamixel/*.py`` except the CPython-only ones),
a small pytest and hypothesis stand-in, the runner and the test module into MicroPython's
virtual filesystem, then imports and runs the tests there. Results come back as ``@@RESULT``
JSON lines.

A test module is *portable* when it imports only ``firmware_proto``, ``dynamixel``,
``pytest`` (``raises``,
``approx``, ``skip``, ``mark.parametrize``, fixtures defined in the module) and optionally
hypothesis or ``dynamixel_sdk``. Under MicroPython its hypothesis tests, tests that use the
SDK, and tests that need fixtures from elsewhere (``tmp_path``, conftest) are reported as
skipped with the reason; everything else must pass there as it does under CPython.
"""

from __future__ import annotations

import importlib
import inspect
import json
import shutil
import subprocess
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]
FIRMWARE_PACKAGES = ("dynamixel", "firmware_proto")
"""The packages a board carries: the device-side Dynamixel package and the node."""
HERE = Path(__file__).resolve().parent
SHIMS = HERE / "mp_shims"
MICROPYTHON_MJS = (
    REPO / "node_modules" / "@micropython" / "micropython-webassembly-pyscript" / "micropython.mjs"
)
CPYTHON_ONLY = frozenset({"firmware_proto/pc.py", "dynamixel/pty.py"})
"""Files that need CPython (the pty runner, the pty transport); the rest must run on a board."""

VFS_ROOT = "/fwtest"
HEAP = "16M"


def unavailable_reason() -> str | None:
    """Why MicroPython cannot run here, or None when it can."""
    if shutil.which("node") is None:
        return "Node.js not found; install Node.js >= 16 to run the firmware under MicroPython"
    if not MICROPYTHON_MJS.exists():
        return (
            f"MicroPython WebAssembly build missing at {MICROPYTHON_MJS}; "
            "install it with `sh tools/npm_deps.sh` (`make install` does)"
        )
    return None


def firmware_files() -> dict[str, str]:
    """VFS path -> source of every firmware module that must run under MicroPython."""
    files = {}
    for package in FIRMWARE_PACKAGES:
        for path in sorted((REPO / package).glob("*.py")):
            name = f"{package}/{path.name}"
            if name not in CPYTHON_ONLY:
                files[name] = path.read_text(encoding="utf-8")
    return files


def shim_files() -> dict[str, str]:
    """The pytest / hypothesis stand-ins and the runner, under the names MicroPython imports."""
    names = {
        "pytest.py": "shim_pytest.py",
        "hypothesis/__init__.py": "shim_hypothesis.py",
        "hypothesis/strategies.py": "shim_hypothesis_strategies.py",
        "__future__.py": "shim_future.py",
        "dynamixel_sdk.py": "shim_cpython_only.py",
    }
    files = {vfs: (SHIMS / src).read_text(encoding="utf-8") for vfs, src in names.items()}
    files["mp_runner.py"] = (HERE / "mp_runner.py").read_text(encoding="utf-8")
    return files


def build_script(files: dict[str, str], main: str) -> str:
    """One MicroPython script: write ``files`` into the VFS, put it on sys.path, run ``main``."""
    lines = ["import os", "import sys", f"_ROOT = {VFS_ROOT!r}", "_FILES = {"]
    for name, source in files.items():
        lines.append(f"    {name!r}: {source!r},")
    lines += [
        "}",
        "def _makedirs(path):",
        "    part = ''",
        "    for piece in path.split('/')[1:]:",
        "        part += '/' + piece",
        "        try:",
        "            os.mkdir(part)",
        "        except OSError:",
        "            pass",
        "for _name, _source in _FILES.items():",
        "    _dir = (_ROOT + '/' + _name).rsplit('/', 1)[0]",
        "    _makedirs(_dir)",
        "    with open(_ROOT + '/' + _name, 'w') as _fh:",
        "        _fh.write(_source)",
        f"for _pkg in {FIRMWARE_PACKAGES!r}:",
        "    try:",
        "        os.stat(_ROOT + '/' + _pkg + '/__init__.py')",
        "    except OSError:",
        "        with open(_ROOT + '/' + _pkg + '/__init__.py', 'w') as _fh:",
        "            _fh.write('')",
        "sys.path.insert(0, _ROOT)",
        "del _FILES",
        main,
        "",
    ]
    return "\n".join(lines)


def run_script(script: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    """Run a MicroPython script under Node.js; returns the finished process (text output)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bundle.py"
        path.write_text(script, encoding="utf-8")
        return subprocess.run(
            ["node", str(MICROPYTHON_MJS), "-X", f"heapsize={HEAP}", str(path)],
            capture_output=True,
            text=True,
            timeout=timeout,
            stdin=subprocess.DEVNULL,
            check=False,
        )


@dataclass
class CaseResult:
    """One test case's outcome inside MicroPython."""

    test: str
    case: int
    outcome: str
    detail: str


@dataclass
class ModuleRun:
    """Everything one MicroPython run of a test module reported."""

    module: str
    results: list[CaseResult] = field(default_factory=list)
    finished: bool = False
    stdout: str = ""
    stderr: str = ""

    def outcomes(self, outcome: str) -> list[CaseResult]:
        """The cases with that outcome."""
        return [r for r in self.results if r.outcome == outcome]

    def tests_reported(self) -> set[str]:
        """Names of the test functions that reported at least one case."""
        return {r.test for r in self.results}


def _fixture_function(obj: object) -> Callable[..., object] | None:
    """The function behind a module-level pytest fixture, or None if ``obj`` is not one."""
    if type(obj).__name__ == "FixtureFunctionDefinition":
        return obj._get_wrapped_function()  # type: ignore[attr-defined]
    if hasattr(obj, "_pytestfixturefunction"):  # pytest < 8.4
        return obj  # type: ignore[return-value]
    return None


def _fixture_order(
    module: object, names: list[str], order: list[tuple[str, list[str]]], seen: set[str]
) -> str | None:
    """Append ``(fixture, its args)`` for what ``names`` need, dependencies first.

    Returns a skip reason instead when a fixture is not defined in the module.
    """
    for name in names:
        if name in seen:
            continue
        fn = _fixture_function(getattr(module, name, None))
        if fn is None:
            return f"needs pytest fixture {name!r} (not defined in the module); runs under CPython"
        args = list(inspect.signature(fn).parameters)
        reason = _fixture_order(module, args, order, seen)
        if reason:
            return reason
        seen.add(name)
        order.append((name, args))
    return None


def cpython_plan(
    module_name: str, package: str = "firmware_proto"
) -> tuple[set[str], dict[str, dict[str, object]]]:
    """Import the test module under CPython: its test names, and how MicroPython runs each.

    The plan maps a test name to ``{"fixtures": [(name, args), ...], "args": [...]}`` (the
    module-level fixtures to build, in order, and the test's own arguments) or
    ``{"skip": reason}``: hypothesis tests are skipped by the shim's ``@given``;
    a test needing a fixture the module does not define (``tmp_path``, conftest) is skipped.
    """
    module = importlib.import_module(f"tests.{package}.{module_name}")
    names: set[str] = set()
    plan: dict[str, dict[str, object]] = {}
    for name, fn in vars(module).items():
        if not name.startswith("test") or not inspect.isfunction(fn):
            continue
        names.add(name)
        if getattr(fn, "hypothesis", None) is not None:
            continue  # the shim's @given skips it, with its own reason
        supplied: set[str] = set()
        for mark in getattr(fn, "pytestmark", []):
            if mark.name == "parametrize":
                argnames = mark.args[0]
                if isinstance(argnames, str):
                    argnames = [a.strip() for a in argnames.split(",")]
                supplied.update(argnames)
        needed = [p for p in inspect.signature(fn).parameters if p not in supplied]
        order: list[tuple[str, list[str]]] = []
        reason = _fixture_order(module, needed, order, set())
        plan[name] = {"skip": reason} if reason else {"fixtures": order, "args": needed}
    return names, plan


def run_test_module(
    module_name: str, package: str = "firmware_proto", timeout: float = 120.0
) -> ModuleRun:
    """Run ``tests/<package>/<module_name>.py`` inside MicroPython and parse its results."""
    _, plan = cpython_plan(module_name, package)
    source = (REPO / "tests" / package / f"{module_name}.py").read_text(encoding="utf-8")
    files = {**firmware_files(), **shim_files(), f"{module_name}.py": source}
    main = f"import mp_runner\nmp_runner.run_module({module_name!r}, {plan!r})"
    proc = run_script(build_script(files, main), timeout=timeout)
    return parse_run(module_name, proc)


def parse_run(module_name: str, proc: subprocess.CompletedProcess[str]) -> ModuleRun:
    """The ``@@RESULT`` lines and the ``@@DONE`` marker of a finished MicroPython run."""
    run = ModuleRun(module=module_name, stdout=proc.stdout, stderr=proc.stderr)
    for line in proc.stdout.splitlines():
        if line.startswith("@@RESULT "):
            data = json.loads(line[len("@@RESULT ") :])
            run.results.append(
                CaseResult(data["test"], data["case"], data["outcome"], data["detail"])
            )
        elif line.strip() == "@@DONE":
            run.finished = True
    return run


def run_code(main: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    """Run ``main`` inside MicroPython with the firmware package importable."""
    return run_script(build_script(firmware_files(), main), timeout=timeout)
