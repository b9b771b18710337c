"""Calibration files (round trip, applied to a head, errors) and the automatic stall stop
against the simulator with an obstacle (real pty, real dynamixel-sdk)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from controller.calibration import Calibration, ServoCalibration, calibrate
from controller.config import ConfigError, load_head
from talkinghead.session import connected


def test_round_trip_and_apply(tmp_path: Path) -> None:
    cal = Calibration("default-mouth", {"jaw": ServoCalibration(2000, 2500, 2010)})
    path = tmp_path / "cal.toml"
    cal.save(path)
    back = Calibration.load(path)
    assert back == cal
    head = back.apply(load_head())
    jaw = head.servo("jaw")
    assert (jaw.min, jaw.max, jaw.neutral) == (2000, 2500, 2010)
    assert head.servo("lower_lip") == load_head().servo("lower_lip")


def test_head_file_names_its_calibration(head_file: Callable[..., Path], tmp_path: Path) -> None:
    Calibration("x", {"jaw": ServoCalibration(2040, 2400, 2050)}).save(tmp_path / "c.toml")
    head = load_head(
        head_file(
            replace={'name = "default-mouth"': 'name = "default-mouth"\ncalibration = "c.toml"'}
        )
    )
    assert (head.servo("jaw").min, head.servo("jaw").max) == (2040, 2400)


def test_bad_calibration_names_key(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text("[servos.jaw]\nmin = 10\nmax = 5\nneutral = 7\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"c\.toml: key 'servos\.jaw\.neutral'"):
        Calibration.load(path)
    path.write_text("[servos.nose]\nmin = 10\nmax = 50\nneutral = 20\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="servos.nose"):
        Calibration.load(path).apply(load_head())


@pytest.mark.slow
def test_auto_calibration_stops_at_an_obstacle(head_file: Callable[..., Path]) -> None:
    head = load_head(head_file("[sim.servos.jaw]\nobstacle = 2200\n"))
    lines: list[str] = []

    def no_questions(prompt: str) -> str:
        raise AssertionError(f"--auto asked {prompt!r}")

    with connected(head, "sim", setup=False) as bus:
        cal = calibrate(
            bus, head, no_questions, lines.append, names=["jaw"], step=16, span=300, auto=True
        )
    jaw = cal.servos["jaw"]
    assert jaw.min == 2048 - 300  # no stop below: the search window's edge
    assert 2200 - 16 - 2 <= jaw.max <= 2200 - 16 + 2  # one step inside the obstacle
    assert any("stall" in line for line in lines), lines
    assert jaw.neutral == 2048
