"""Planned goals end to end: ``talkinghead sim --pty --wire-timing`` in its own process and
``say --bus PTY`` through the real dynamixel-sdk, with the plan on and off; ``calibrate
--lag`` as a user runs it. Faked: only the audio device (none here; the WAV sink stands in)."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from controller.calibration import Calibration, ServoCalibration
from controller.config import load_head
from talkinghead.session import SayOptions, say

pytestmark = pytest.mark.slow

TEXT = "Pepa má rád bábovku, maminka mu ji peče každou neděli po obědě v malém bytě."
"""15 Czech words, 14 bilabials."""
CLI = [sys.executable, "-m", "talkinghead"]


@pytest.fixture
def wire_sim() -> Iterator[str]:
    """The default head's servos served with wire timing by a separate process: its pty."""
    proc = subprocess.Popen(
        [*CLI, "sim", "--pty", "--wire-timing"], stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None
    port = proc.stdout.readline().strip()
    try:
        assert port.startswith("/dev/"), port
        yield port
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=30)


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=180)


def run(port: str, plan: bool, **options: object) -> dict:
    result = say(SayOptions(text=TEXT, plan=plan, bus=port, **options))  # type: ignore[arg-type]
    assert result.error is None, result.error
    return result.report


def test_planned_goals_need_no_clamping_and_reach_the_closures(wire_sim: str) -> None:
    on, off = run(wire_sim, True), run(wire_sim, False)
    # Unplanned, the limiter clamps this text's fast jaw; planned, it has nothing to do
    # (skipped frames, when the machine stalls the player, are the one exception: the
    # limiter then sees two frames' motion at once).
    assert off["goals_clamped"]["rate"] > 0
    if on["frames"]["skipped"] == 0:
        assert on["goals_clamped"]["total"] == 0
    assert on["plan"]["mode"] == "on" and on["plan"]["converged"]
    assert off["plan"] == {"mode": "off"}
    closures_on = on["fidelity"]["targets_reached"]["bilabial_closure"]
    closures_off = off["fidelity"]["targets_reached"]["bilabial_closure"]
    assert closures_on["phones"] == closures_off["phones"] == 14
    # At least as many: the servos' own profile (velocity and acceleration limits, written
    # at setup) makes their lag about the unplanned lead time, so that run reaches most too.
    assert closures_on["reached"] >= closures_off["reached"]
    jaw = on["fidelity"]["parameters"]["jaw_rotation"]
    assert abs(jaw["lag_s"]) < 0.02
    # 14/14 and jaw r 0.98-0.99 are what runs with sound timing show here; a stalled
    # player (frames skipped on a loaded machine) misses some, so only then is it looser.
    healthy = on["frames"]["skipped"] <= 2
    assert closures_on["fraction"] >= (0.9 if healthy else 0.7)
    assert jaw["r"] >= (0.95 if healthy else 0.9)
    assert (
        on["fidelity"]["parameters"]["lip_opening"]["r"]
        > off["fidelity"]["parameters"]["lip_opening"]["r"]
    )
    # The lead-in moves the servos before the audio: first motion is not later for it.
    assert on["time_to_first_motion_s"] > 0


def test_the_plan_cancels_the_lag_without_lead_times(
    head_file: Callable[..., Path], wire_sim: str
) -> None:
    # The plan models each servo's lag (time_constant, delay); lead_time plays no part.
    text = head_file().read_text(encoding="utf-8")
    no_lead = head_file(
        replace={m: "lead_time = 0.0" for m in re.findall(r"lead_time = [\d.]+", text)},
        name="no-lead",
    )
    report = run(wire_sim, True, head=no_lead)
    frame = load_head().bus.period
    assert abs(report["fidelity"]["parameters"]["jaw_rotation"]["lag_s"]) < frame / 2


def test_plan_off_on_the_command_line_and_a_bad_value(tmp_path: Path) -> None:
    out = tmp_path / "r.json"
    proc = cli("say", "Ahoj.", "--plan", "off", "--report", str(out))
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text(encoding="utf-8"))
    assert report["plan"] == {"mode": "off"}
    assert report["timelines"]["servo_s"] is not None
    assert set(report["fidelity"]["parameters"]["jaw_rotation"]) == {"r", "rmse", "lag_s"}
    assert set(report["fidelity"]["targets_reached"]) == {
        "bilabial_closure",
        "labiodental",
        "open_vowel",
        "rounding",
    }
    bad = cli("say", "Ahoj.", "--plan", "maybe")
    assert bad.returncode == 2 and "--plan" in bad.stderr and "Traceback" not in bad.stderr


def test_calibrate_lag_writes_and_keeps_the_file(tmp_path: Path) -> None:
    out = tmp_path / "cal.toml"
    Calibration("default-mouth", {"jaw": ServoCalibration(2048, 2500, 2060)}).save(out)
    proc = cli(
        "calibrate", "--lag", "--port", "sim", "--servo", "jaw", "--servo", "lip_pucker",
        "--out", str(out),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "jaw: delay" in proc.stdout and "lip_pucker: delay" in proc.stdout
    cal = Calibration.load(out)
    jaw = cal.servos["jaw"]
    assert (jaw.min, jaw.max, jaw.neutral) == (2048, 2500, 2060)  # kept
    for name in ("jaw", "lip_pucker"):
        c = cal.servos[name]
        assert c.time_constant is not None and abs(c.time_constant - 0.02) < 0.004
        assert c.lead_time is not None and c.delay is not None
        assert c.lead_time == pytest.approx(
            c.delay + 0.02 / (1 - np.exp(-0.02 / c.time_constant)), abs=1e-5
        )
    assert set(cal.servos) == {"jaw", "lip_pucker"}
