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


# --- issue 14 items 3, 7 and 9: everything in the head file is checked before a bus opens ---


def test_misspelled_top_level_table_is_refused(tmp_path: Path) -> None:
    # [buss] holding on_exit = "torque_off" was ignored, leaving the default (powered) exit.
    path = _write(tmp_path, DEFAULT + '\n[buss]\non_exit = "torque_off"\n')
    with pytest.raises(ConfigError) as info:
        load_head(path)
    message = str(info.value)
    assert str(path) in message and "key 'buss'" in message and "unknown table" in message
    assert "did you mean 'bus'" in message


def test_sim_table_is_still_the_simulators(tmp_path: Path) -> None:
    head = load_head(_write(tmp_path, DEFAULT + "\n[sim.faults]\ndrop = 0.1\n"))
    assert head.sim == {"faults": {"drop": 0.1}}


@pytest.mark.parametrize("depth", [17, 5000])
def test_deep_nesting_is_one_clear_error(tmp_path: Path, depth: int) -> None:
    path = _write(tmp_path, DEFAULT + "\nx = " + "[" * depth + "]" * depth + "\n")
    with pytest.raises(ConfigError) as info:  # not RecursionError
        load_head(path)
    assert str(path) in str(info.value) and "nested deeper than 16" in str(info.value)


def test_brackets_inside_strings_and_comments_are_not_nesting(tmp_path: Path) -> None:
    deep = "[" * 40
    text = DEFAULT.replace('name = "default-mouth"', f'name = "{deep}" # {deep}')
    assert load_head(_write(tmp_path, text)).name == deep


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("latency_timer_ms = 16.0", "latency_timer_ms = 1e9", "bus.latency_timer_ms"),
        ("latency_timer_ms = 16.0", "latency_timer_ms = 256", "bus.latency_timer_ms"),
        ("update_rate_hz = 50", "update_rate_hz = 0.001", "bus.update_rate_hz"),
        ("update_rate_hz = 50", "update_rate_hz = 5000", "bus.update_rate_hz"),
        ("retries = 1", "retries = 1000000", "bus.retries"),
        ("retries = 1", "retries = -1", "bus.retries"),
        ("lost_after = 3", "lost_after = 0", "bus.lost_after"),
        ("lost_after = 3", "lost_after = 10000000", "bus.lost_after"),
        ("exit_deadline_s = 2.0", "exit_deadline_s = 0", "bus.exit_deadline_s"),
        ("exit_deadline_s = 2.0", "exit_deadline_s = 1e9", "bus.exit_deadline_s"),
        ("allow_degraded = false", 'allow_degraded = "yes"', "bus.allow_degraded"),
        ("velocity_limit = 3000.0", "velocity_limit = 1e12", "servos[0](jaw).velocity_limit"),
        (
            "acceleration_limit = 100000.0",
            "acceleration_limit = 1e300",
            "servos[0](jaw).acceleration_limit",
        ),
        ("lead_time = 0.045", "lead_time = 2.0", "servos[0](jaw).lead_time"),
        ("id = 1", "id = 300", "servos[0](jaw).id"),
        (
            "map = { jaw_rotation = 1.0 }",
            "map = { jaw_rotation = 1e6 }",
            "servos[0](jaw).map.jaw_rotation",
        ),
    ],
)
def test_numbers_out_of_range_name_key_and_range(
    tmp_path: Path, old: str, new: str, key: str
) -> None:
    assert old in DEFAULT
    path = _write(tmp_path, DEFAULT.replace(old, new, 1))
    with pytest.raises(ConfigError) as info:
        load_head(path)
    message = str(info.value)
    assert str(path) in message and f"key '{key}'" in message and "fix:" in message


def test_range_limits_themselves_are_accepted(tmp_path: Path) -> None:
    text = DEFAULT.replace("latency_timer_ms = 16.0", "latency_timer_ms = 255")
    text = text.replace("retries = 1 ", "retries = 10 ").replace("lost_after = 3", "lost_after = 1")
    head = load_head(_write(tmp_path, text + ""))
    assert (head.bus.latency_timer_ms, head.bus.retries, head.bus.lost_after) == (255, 10, 1)
    assert head.bus.exit_deadline_s == 2.0 and head.bus.allow_degraded is False


def test_non_utf8_head_file_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "latin1.toml"
    path.write_bytes(DEFAULT.replace("default-mouth", "hlava-č").encode("latin-1", "replace"))
    path.write_bytes(path.read_bytes().replace(b"hlava-?", b"hlava-\xe8"))
    with pytest.raises(ConfigError) as info:
        load_head(path)
    message = str(info.value)
    assert str(path) in message and "not UTF-8" in message and "0xe8" in message


def test_huge_file_is_refused_without_parsing(tmp_path: Path) -> None:
    path = tmp_path / "big.toml"
    path.write_bytes(b"#" * 2_000_000)
    with pytest.raises(ConfigError, match="larger than"):
        load_head(path)


def test_config_does_not_import_the_bus_or_the_procedure() -> None:
    # The old circle calibration <-> config <-> dynamixel is gone: config needs neither.
    code = (
        "import sys, controller.config as c; c.load_head(); "
        "bad = [m for m in ('controller.calibration', 'controller.dxl', "
        "'dynamixel_sdk') if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
