"""Head file validation: the default head loads; every bad file names its key and a fix."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from controller.config import ConfigError, default_head_path, load_head

DEFAULT = default_head_path().read_text(encoding="utf-8")


def test_default_head_has_six_named_servos() -> None:
    head = load_head()
    assert head.names == (
        "jaw",
        "lower_lip",
        "upper_lip",
        "corner_left",
        "corner_right",
        "lip_pucker",
    )
    assert [s.id for s in head.servos] == [1, 2, 3, 4, 5, 6]
    assert head.bus.update_rate_hz == 50
    assert head.servo("jaw").map == {"jaw_rotation": 1.0}


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "head.toml"
    p.write_text(text, encoding="utf-8")
    return p


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("min = 2048\nmax = 2560", "min = 2600\nmax = 2560", "servos[0](jaw).neutral"),
        ('model = "XM430-W350-T"', 'model = "XM999"', "servos[0](jaw).model"),
        ("update_rate_hz = 50", "update_rate_hz = -5", "bus.update_rate_hz"),
        ('on_exit = "neutral"', 'on_exit = "explode"', "bus.on_exit"),
        ("baudrate = 1000000", "baudrate = 1234", "bus.baudrate"),
        (
            "direction = 1\nvelocity_limit = 3000.0",
            "direction = 2\nvelocity_limit = 2400.0",
            "servos[0](jaw).direction",
        ),
        (
            "map = { jaw_rotation = 1.0 }",
            "map = { jaw_rotatoin = 1.0 }",
            "servos[0](jaw).map.jaw_rotatoin",
        ),
        ("id = 2", "id = 1", "servos[1].id"),
        ("lead_time = 0.045", "lead_time = 0.045\nspeed = 3", "servos[0](jaw).speed"),
        ("velocity_limit = 3000.0", 'velocity_limit = "fast"', "servos[0](jaw).velocity_limit"),
    ],
)
def test_bad_head_names_the_key(tmp_path: Path, old: str, new: str, key: str) -> None:
    assert old in DEFAULT
    path = _write(tmp_path, DEFAULT.replace(old, new, 1))
    with pytest.raises(ConfigError) as info:
        load_head(path)
    message = str(info.value)
    assert str(path) in message
    assert f"key '{key}'" in message
    assert "fix:" in message


def test_missing_key_and_bad_toml(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"servos\[0\]\(jaw\)\.neutral'.*missing"):
        load_head(_write(tmp_path, DEFAULT.replace("neutral = 2048\nmin = 2048", "min = 2048")))
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_head(_write(tmp_path, "[head\nname='x'"))
    with pytest.raises(ConfigError, match="cannot read"):
        load_head(tmp_path / "nope.toml")


def test_curve_must_increase(tmp_path: Path) -> None:
    text = DEFAULT.replace(
        "map = { jaw_rotation = 1.0 }",
        "map = { jaw_rotation = 1.0 }\ncurve = [[0, 0], [0.5, 0.6], [0.4, 1]]",
    )
    with pytest.raises(ConfigError, match=r"servos\[0\]\(jaw\)\.curve\[2\]"):
        load_head(_write(tmp_path, text))


def test_cli_reports_bad_head_in_one_line(tmp_path: Path) -> None:
    path = _write(tmp_path, DEFAULT.replace("min = 2048\nmax = 2560", "min = 2048\nmax = 9000"))
    proc = subprocess.run(
        [sys.executable, "-m", "talkinghead", "say", "Ahoj.", "--head", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "servos[0](jaw).max" in lines[0] and "Traceback" not in proc.stderr
