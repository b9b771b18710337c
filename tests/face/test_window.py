"""The live window, on a real X server: Xvfb (a display in memory, with Mesa's GLX).

Nothing is faked: pyrender's viewer opens a pyglet window on the Xvfb display and the test
reads the screen back through the X server. Skips where Xvfb is not installed
(``make install`` installs it as root on Debian/Ubuntu).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

SCRIPT = r"""
import json, sys, time
import numpy as np
from PIL import ImageGrab
from face import load_default_face
from face.window import LiveWindow

display = sys.argv[1]


def grab():
    return np.asarray(ImageGrab.grab(xdisplay=display).crop((0, 0, 320, 240))).astype(int)


def settle(until, timeout=60.0):
    # The screen shows a draw some time after the viewer made it; poll until it does.
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        shot = grab()
        if until(shot):
            return shot
        time.sleep(0.1)
    return shot


with LiveWindow(load_default_face(), size=(320, 240), blink=False) as window:
    window.show([0, 0, 0, 0])
    background = settle(lambda s: s[:10, :10].mean() > 20)  # the first draw reached the screen
    time.sleep(1.0)
    closed = grab()
    window.show([1, 0, 0, 1])
    opened = settle(lambda s: np.abs(s - closed).mean() > 0.5)
    window.show([0, 0, 0, 0])
    again = settle(lambda s: np.abs(s - closed).mean() < 0.05)
    draws, open_flag = window.draws, window.is_open
white = {k: int((v.min(axis=2) > 200).sum()) for k, v in
         (("closed", closed), ("open", opened), ("again", again))}  # teeth (and eyes)
print(json.dumps({
    "white": white,
    "open_vs_closed": float(np.abs(opened - closed).mean()),
    "again_vs_closed": float(np.abs(again - closed).mean()),
    "corner": closed[:10, :10].reshape(-1, 3).mean(axis=0).tolist(),
    "draws": draws,
    "open_before_close": open_flag,
}))
"""


@pytest.fixture(scope="module")
def xvfb() -> Iterator[str]:
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed, so there is no display to open a window on")
    read, write = os.pipe()
    proc = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", "640x480x24", "-nolisten", "tcp"],
        pass_fds=(write,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    with os.fdopen(read) as f:
        number = f.readline().strip()
    try:
        yield f":{number}"
    finally:
        proc.terminate()
        proc.wait(timeout=10)


@pytest.mark.slow
def test_window_shows_the_mouth_opening(xvfb: str) -> None:
    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    env["DISPLAY"] = xvfb
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, xvfb], env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    # Opening the mouth changes the picture and bares the teeth; closing it again restores
    # the first picture.
    assert result["open_vs_closed"] > 0.5
    assert result["again_vs_closed"] < 0.1 * result["open_vs_closed"]
    assert result["white"]["open"] > result["white"]["closed"] + 5
    assert result["draws"] >= 3
    # The window really drew the scene: the corner is the render background, not black.
    from face.render import BACKGROUND

    assert result["corner"] == pytest.approx([255 * c for c in BACKGROUND], abs=12)
    assert result["open_before_close"]


@pytest.mark.slow
def test_say_mirrors_the_servos_in_a_window(xvfb: str, tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    env["DISPLAY"] = xvfb
    report = tmp_path / "report.json"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "talkinghead",
            "say",
            "Dobrý den",
            "--window",
            "--report",
            str(report),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads(report.read_text())
    assert data["window"]["mode"] == "measured"
    assert data["window"]["draws"] >= 3  # the window drew while the servos moved
    assert data["frames"]["sent"] > 10 and data["exit"]["ended"] == "finished"


def test_window_without_a_display_is_refused_before_anything_moves(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    report = tmp_path / "report.json"
    proc = subprocess.run(
        [sys.executable, "-m", "talkinghead", "say", "ahoj", "--window", "--report", str(report)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2
    assert "--window" in proc.stderr and "display" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not report.exists()  # refused before the bus was opened
