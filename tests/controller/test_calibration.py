"""Calibration files (round trip, applied to a head, errors) and the automatic stall stop
against the simulator with an obstacle (real pty, real dynamixel-sdk)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from controller.calibration import calibrate
from controller.calibration_data import Calibration, ServoCalibration
from controller.config import ConfigError, load_head
from tests.harness.fakes import FakeClock, RecordingBus
from tests.harness.sim import connected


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


def test_auto_calibration_of_an_ax_servo_stays_in_its_1024_ticks() -> None:
    # AX-12A: 0..1023 (300 degrees). A window of +-600 around 512 is cut at 0 and 1023; a
    # limit beyond 1023 would be the servo's Range Error.
    ax = Path(__file__).resolve().parents[2] / "controller" / "heads" / "ax12-mouth.toml"
    head = load_head(ax)
    lines: list[str] = []
    with connected(head, "sim", setup=False) as bus:
        cal = calibrate(
            bus, head, input, lines.append, names=["upper_lip"], step=64, span=600, auto=True
        )
    lip = cal.servos["upper_lip"]
    assert lip.max == 1023 and lip.min == 0  # 512 +- 600, cut at both ends of the range
    assert any("searching 0..1023" in line for line in lines), lines


def test_calibration_of_another_head_names_the_calibration_file(
    head_file: Callable[..., Path], tmp_path: Path
) -> None:
    Calibration("x", {"nose": ServoCalibration(2040, 2400, 2050)}).save(tmp_path / "c.toml")
    path = head_file(
        replace={'name = "default-mouth"': 'name = "default-mouth"\ncalibration = "c.toml"'}
    )
    with pytest.raises(ConfigError) as info:
        load_head(path)
    assert str(tmp_path / "c.toml") in str(info.value) and "servos.nose" in str(info.value)


def test_non_utf8_calibration_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_bytes(b"[calibration]\nhead = '\xff'\n")
    with pytest.raises(ConfigError, match=r"c\.toml: .*not UTF-8"):
        Calibration.load(path)


def test_save_replaces_the_file_whole(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text("old", encoding="utf-8")
    Calibration("h", {"jaw": ServoCalibration(2000, 2500, 2010)}).save(path)
    assert Calibration.load(path).servos["jaw"].max == 2500
    assert [p.name for p in tmp_path.iterdir()] == ["c.toml"]  # no temporary left behind


def test_calibrate_runs_on_any_bus() -> None:
    # The procedure is typed on the Bus interface: here the recording fake stands in for
    # the serial bus (a perfect servo that never stalls), so each side ends at the edge of
    # its search window, neutral -/+ span, and torque is left off.
    head = load_head()
    clock = FakeClock()
    bus = RecordingBus(head.names, clock)
    cal = calibrate(
        bus,
        head,
        lambda prompt: "",
        lambda line: None,
        names=["lower_lip"],
        step=50,
        span=200,
        auto=True,
        sleep=clock.sleep,
        clock=clock,
    )
    low = head.servo("lower_lip")
    assert cal.servos["lower_lip"] == ServoCalibration(
        low.neutral - 200, low.neutral + 200, low.neutral
    )
    limits = bus.registers["lower_lip"]
    assert (limits["min_position_limit"], limits["max_position_limit"]) == (
        low.neutral - 200,
        low.neutral + 200,
    )
    assert bus.torque["lower_lip"] is False
