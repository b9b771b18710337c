"""Planned goals end to end, with the plan on and off: ``say`` on the simulator's own clock
(``tests/harness/sim_time.py``) for the fidelity figures, which must not depend on how fast the
machine runs; ``talkinghead sim --pty --wire-timing`` in its own process and ``say --bus
PTY`` through the real dynamixel-sdk for what holds at any speed; ``calibrate --lag`` as a
user runs it. Faked: only the audio device (none here; the WAV sink stands in)."""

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
from talkinghead.stages.say import SayOptions, say
from tests.harness.sim_time import say_on_sim_time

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


def on_sim_time(plan: bool, **options: object) -> dict:
    """``say TEXT`` on the simulator's own clock: no frame is late or skipped, however busy
    the machine, so the fidelity figures are the plan's, not the machine's."""
    opts = SayOptions(text=TEXT, plan=plan, sink="wav", **options)  # type: ignore[arg-type]
    result, _ = say_on_sim_time(opts)
    assert result.error is None, result.error
    assert result.report["frames"]["skipped"] == 0
    return result.report


def test_planned_goals_need_no_clamping_and_reach_the_closures() -> None:
    on, off = on_sim_time(True), on_sim_time(False)
    # Unplanned, the limiter clamps this text's fast jaw; planned, it has nothing to do.
    assert off["goals_clamped"]["rate"] > 0
    assert on["goals_clamped"]["total"] == 0
    assert on["plan"]["mode"] == "on" and on["plan"]["converged"]
    assert off["plan"] == {"mode": "off"}
    closures_on = on["fidelity"]["targets_reached"]["bilabial_closure"]
    closures_off = off["fidelity"]["targets_reached"]["bilabial_closure"]
    assert closures_on["phones"] == closures_off["phones"] == 14
    # At least as many: the servos' own profile (velocity and acceleration limits, written
    # at setup) makes their lag about the unplanned lead time, so that run reaches most too.
    assert closures_on["reached"] >= closures_off["reached"]
    assert closures_on["fraction"] >= 0.9  # 14/14 here
    jaw = on["fidelity"]["parameters"]["jaw_rotation"]
    assert abs(jaw["lag_s"]) < 0.02
    assert jaw["r"] >= 0.95  # 0.997 here
    assert (
        on["fidelity"]["parameters"]["lip_opening"]["r"]
        > off["fidelity"]["parameters"]["lip_opening"]["r"]
    )


def test_planned_say_on_a_wire_timed_sim_in_its_own_process(wire_sim: str) -> None:
    """The same run as a user makes it, on real time: what holds however busy the machine
    is (the figures themselves are the test above's, on the simulator's clock)."""
    on, off = run(wire_sim, True), run(wire_sim, False)
    # Skipped frames, when the machine stalls the player, are the one case the limiter
    # clamps a plan: it then sees two frames' motion at once.
    if on["frames"]["skipped"] == 0:
        assert on["goals_clamped"]["total"] == 0
    assert on["plan"]["mode"] == "on" and on["plan"]["converged"]
    assert off["plan"] == {"mode": "off"}
    for report in (on, off):
        closures = report["fidelity"]["targets_reached"]["bilabial_closure"]
        assert closures["phones"] == 14 and 0 <= closures["reached"] <= 14
        assert set(report["fidelity"]["parameters"]["jaw_rotation"]) == {"r", "rmse", "lag_s"}
    # The lead-in moves the servos before the audio: first motion is not later for it.
    assert on["time_to_first_motion_s"] > 0


def test_the_plan_cancels_the_lag_without_lead_times(head_file: Callable[..., Path]) -> None:
    # The plan models each servo's lag (time_constant, delay); lead_time plays no part.
    text = head_file().read_text(encoding="utf-8")
    no_lead = head_file(
        replace={m: "lead_time = 0.0" for m in re.findall(r"lead_time = [\d.]+", text)},
        name="no-lead",
    )
    report = on_sim_time(True, head=no_lead)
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
    # How close the fit comes is measured on the simulator's clock (test_lag.py: within 20 %
    # of the simulator's constants); measured here, on real time, it depends on how busy
    # the machine is, so only a physical fit is asked for.
    for name in ("jaw", "lip_pucker"):
        c = cal.servos[name]
        assert c.time_constant is not None and 0.0 < c.time_constant < 0.5
        assert c.lead_time is not None and c.delay is not None
        assert c.lead_time == pytest.approx(
            c.delay + 0.02 / (1 - np.exp(-0.02 / c.time_constant)), abs=1e-5
        )
    assert set(cal.servos) == {"jaw", "lip_pucker"}
