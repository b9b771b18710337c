"""Head-file and trajectory writers, as pytest fixtures (``conftest`` files import them)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from controller.config import default_head_path
from synthesis.types import Trajectory


@pytest.fixture
def head_file(tmp_path: Path) -> Callable[..., Path]:
    """Write a copy of the default head with some text replaced and extra TOML appended."""

    def make(extra: str = "", replace: dict[str, str] | None = None, name: str = "head") -> Path:
        text = default_head_path().read_text(encoding="utf-8")
        for old, new in (replace or {}).items():
            assert old in text, old
            text = text.replace(old, new)
        path = tmp_path / f"{name}.toml"
        path.write_text(text + "\n" + extra, encoding="utf-8")
        return path

    return make


@pytest.fixture
def jaw_csv(tmp_path: Path) -> Callable[[float], Path]:
    """A trajectory CSV of ``duration`` s: the jaw opens and closes at 1.5 Hz."""

    def make(duration: float) -> Path:
        t = np.arange(0.0, duration + 1e-9, 0.01)
        values = np.zeros((t.size, 4))
        values[:, 3] = 0.5 - 0.5 * np.cos(2 * np.pi * 1.5 * t)
        values[:, 0] = 0.6 * values[:, 3]
        path = tmp_path / f"jaw_{duration:g}.csv"
        Trajectory(t, values).to_csv(path)
        return path

    return make
