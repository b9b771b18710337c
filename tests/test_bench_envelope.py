"""The benchmarks' one JSON envelope (``benchmarks/envelope.py``): its keys, the commit it
names, and that every ``benchmarks/bench_*.py`` ends with it."""

from __future__ import annotations

import ast
import json
import os
import platform
import subprocess
from pathlib import Path

import pytest

from benchmarks.envelope import commit, emit, envelope

ROOT = Path(__file__).resolve().parents[1]


def test_emit_prints_one_json_line_in_the_envelope(capsys: pytest.CaptureFixture[str]) -> None:
    figures = {"rate_hz": 412.5, "nested": {"p50_ms": 2.0}, "ok": True}
    emit("planner", figures)
    out = capsys.readouterr().out
    assert out.endswith("\n") and out.count("\n") == 1  # one line, the final one
    line = json.loads(out)
    assert list(line) == ["name", "commit", "machine", "figures"]
    assert line["name"] == "planner"
    assert line["figures"] == figures  # each figure's key kept as the benchmark wrote it
    assert set(line["machine"]) == {"cpu", "cores", "python", "platform"}
    assert line["machine"]["cores"] == os.cpu_count()
    assert line["machine"]["python"] == platform.python_version()
    assert isinstance(line["machine"]["cpu"], str) and line["machine"]["cpu"]


def test_the_commit_is_the_checkouts_head() -> None:
    proc = subprocess.run(
        ["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=False
    )
    if proc.returncode != 0:
        pytest.skip("not a git checkout (an unpacked source tree)")
    head = proc.stdout.strip()
    assert len(head) == 40
    assert envelope("x", {})["commit"] == head


def test_outside_git_the_commit_is_unknown(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # GIT_CEILING_DIRECTORIES keeps git from finding a repository above tmp_path.
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path.parent))
    assert commit(tmp_path) == "unknown"


def test_bad_envelopes_are_refused() -> None:
    with pytest.raises(ValueError, match="name"):
        envelope("", {})
    with pytest.raises(ValueError, match="dict"):
        envelope("x", [1, 2])  # type: ignore[arg-type]


BENCHES = sorted((ROOT / "benchmarks").glob("bench_*.py"))


def test_there_are_benchmarks() -> None:
    assert len(BENCHES) >= 11
    assert (ROOT / "benchmarks" / "envelope.py") not in BENCHES  # make bench's glob skips it


@pytest.mark.parametrize("path", BENCHES, ids=lambda p: p.stem)
def test_every_benchmark_ends_with_the_envelope(path: Path) -> None:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    calls = [
        node
        for node in ast.walk(tree)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
    ]
    emits = [c for c in calls if c.func.id == "emit"]  # type: ignore[attr-defined]
    assert len(emits) == 1, f"{path.name} calls emit {len(emits)} times"
    name = emits[0].args[0]
    assert isinstance(name, ast.Constant) and name.value == path.stem.removeprefix("bench_")
    imports = [n for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    assert any(n.module == "envelope" and n.names[0].name == "emit" for n in imports)
    # No other JSON line of figures is printed after it: json.dumps only inside emit.
    dumps = [
        c
        for c in ast.walk(tree)
        if isinstance(c, ast.Call)
        and isinstance(c.func, ast.Attribute)
        and c.func.attr == "dumps"
        and c.lineno > emits[0].lineno
    ]
    assert dumps == []
