"""The one envelope of every benchmark's final JSON line: which benchmark, on which commit, on
which machine, and its figures.

```
{"name": "planner", "commit": "<git rev-parse HEAD>", "machine": {"cpu": ..., "cores": ...,
 "python": ..., "platform": ...}, "figures": {...}}
```

Figures measured on two commits or two machines are only comparable when the envelope says
they were taken on the same machine; the figures' own keys are each benchmark's (its
docstring says what each means). Run ``make bench``, or one ``benchmarks/bench_*.py``.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def commit(root: Path = ROOT) -> str:
    """``git rev-parse HEAD`` of ``root``, or ``"unknown"`` outside a git checkout."""
    try:
        proc = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):  # no git at all
        return "unknown"
    head = proc.stdout.strip()
    return head if proc.returncode == 0 and head else "unknown"


def _cpu_model() -> str:
    # platform.processor() is empty or just "x86_64" on Linux; /proc/cpuinfo has the name.
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.lower().startswith(("model name", "hardware")):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def machine() -> dict[str, Any]:
    """What the figures were measured on: CPU model, cores, Python, OS platform."""
    return {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


def envelope(name: str, figures: dict[str, Any]) -> dict[str, Any]:
    """The final line's object for benchmark ``name`` with its ``figures``."""
    if not name:
        raise ValueError(f"a benchmark needs a name, got {name!r}")
    if not isinstance(figures, dict):
        raise ValueError(f"figures must be a dict of named figures, got {type(figures).__name__}")
    return {"name": name, "commit": commit(), "machine": machine(), "figures": figures}


def emit(name: str, figures: dict[str, Any]) -> None:
    """Print the benchmark's final line: its figures in the envelope, as one JSON line."""
    print(json.dumps(envelope(name, figures)), flush=True)
