"""Shared fixtures: a template set rendered from the default head and a video rendered from a
known trajectory, both by the real CLI (each in its own process: pyrender allows one
offscreen renderer per process), made once per test session."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

LEVELS = "4,4,1,3"
"""A small grid (48 templates) so the tests render quickly; the default is 150."""
TEXT = "Dobrý den, jak se máte? Řeřicha roste na zahradě."


def cli(*args: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    """Run ``python -m controller ARGS`` and return the finished process."""
    return subprocess.run(
        [sys.executable, "-m", "talkinghead", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "PYOPENGL_PLATFORM": "egl"},
    )


def _checked(*args: str) -> None:
    out = cli(*args)
    if out.returncode != 0:
        raise RuntimeError(f"talkinghead {' '.join(args)} failed: {out.stderr}")


@pytest.fixture(scope="session")
def rendered(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """templates/ (640x480 renders, LEVELS grid), traj.csv (the known trajectory) and
    video.mp4 rendered from it."""
    pytest.importorskip("cv2")
    pytest.importorskip("pyrender")
    root = tmp_path_factory.mktemp("capture")
    _checked("templates", "--out", str(root / "templates"), "--levels", LEVELS)
    # The thresholds were set on the hand table's trajectory, whose jaw moves over a wider
    # range than the fitted default's; capture is tested against a known trajectory, so the
    # fixture names the model it was set on.
    _checked("trajectory", TEXT, "--model", "cohen-massaro-table", "--out", str(root / "traj.csv"))
    _checked("render", "--trajectory", str(root / "traj.csv"), "--out", str(root / "video.mp4"))
    return {
        "templates": root / "templates",
        "trajectory": root / "traj.csv",
        "video": root / "video.mp4",
        "root": root,
    }
