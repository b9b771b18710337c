"""Fault specs from the command line and the head file's [sim] table; head loading."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim.faults import BusFaults, FaultConfig, ServoFaults, parse_fault_specs
from sim.head import default_head_path, load_setup, parse_servo_list, setup_from_dict


def test_cli_fault_specs() -> None:
    specs = ["drop=0.1", "jitter=2ms", "unplug=30s", "3:stop-after=200", "2:stall=1.5"]
    config = parse_fault_specs([*specs, "2:obstacle=2300"])
    assert config.bus == BusFaults(drop=0.1, jitter_ms=2.0, unplug_at=30.0)
    assert config.servos[3] == ServoFaults(stop_after=200)
    assert config.servos[2] == ServoFaults(stall_at=1.5, obstacle=2300.0)
    assert parse_fault_specs(["jitter=0.5s"]).bus.jitter_ms == 500.0
    assert parse_fault_specs(["unplug=1500ms"]).bus.unplug_at == 1.5


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("drop", "KIND=VALUE"),
        ("explode=1", "KIND one of"),
        ("drop=1.5", "between 0 and 1"),
        ("drop=lots", "not a number"),
        ("x:drop=0.1", "not a servo ID"),
        ("3:unplug=1", "whole bus only"),
        ("stall=1", "needs a servo"),
        ("2:stall=-1", ">= 0"),
    ],
)
def test_bad_fault_specs_name_the_problem(spec: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_fault_specs([spec])


def test_merge_lays_cli_over_the_head() -> None:
    head = FaultConfig(BusFaults(drop=0.2, jitter_ms=1.0), {1: ServoFaults(obstacle=2100.0)})
    cli = parse_fault_specs(["drop=0.05", "1:stall=2"])
    merged = head.merged(cli)
    assert merged.bus == BusFaults(drop=0.05, jitter_ms=1.0)
    assert merged.servos[1] == ServoFaults(obstacle=2100.0, stall_at=2.0)
    assert merged.active and not FaultConfig().active
    # an explicit default value on the command line overrides the head file
    assert head.merged(parse_fault_specs(["drop=0"])).bus.drop == 0.0
    # a config built in code lays only its non-default settings over
    assert head.merged(FaultConfig(BusFaults(jitter_ms=0.0))).bus.jitter_ms == 1.0


def test_default_head_is_the_six_servo_mouth() -> None:
    setup = load_setup(None)
    assert Path(setup.source) == default_head_path()
    assert [(s.id, s.model, s.name) for s in setup.servos] == [
        (1, "XM430-W350-T", "jaw"),
        (2, "XL430-W250-T", "lower_lip"),
        (3, "XL330-M288-T", "upper_lip"),
        (4, "XL330-M288-T", "corner_left"),
        (5, "XL330-M288-T", "corner_right"),
        (6, "XL330-M288-T", "lip_pucker"),
    ]
    assert setup.baudrate == 1_000_000
    servos = setup.build_servos()
    assert [s.model.model_number for s in servos] == [1020, 1060, 1200, 1200, 1200, 1200]
    assert all(s.table.get("baud_rate") == 3 for s in servos)  # 1 Mbps, the head's bus


HEAD = {
    "bus": {"baudrate": 57600},
    "servos": [
        {"name": "jaw", "id": 1, "model": "XM430-W350-T", "neutral": 2100},
        {"name": "lip", "id": 2, "model": "XL330"},
    ],
    "sim": {
        "seed": 5,
        "wire_timing": True,
        "return_delay_time": 0,
        "faults": {"drop": 0.05, "unplug_at": 12.0},
        "servos": {
            "jaw": {"obstacle": 2300, "stall_at": 3.0, "initial_position": 2000},
            "2": {"stop_after": 40, "return_delay_time": 10},
        },
    },
}


def test_sim_table_schema() -> None:
    setup = setup_from_dict(HEAD, "head.toml")
    assert (setup.seed, setup.wire_timing, setup.baudrate) == (5, True, 57600)
    assert setup.faults.bus == BusFaults(drop=0.05, unplug_at=12.0)
    assert setup.faults.servos[1] == ServoFaults(obstacle=2300.0, stall_at=3.0)
    assert setup.faults.servos[2] == ServoFaults(stop_after=40)
    jaw, lip = setup.build_servos()
    assert jaw.position == 2000 and jaw.motor.obstacle == 2300
    assert jaw.table.get("return_delay_time") == 0
    assert lip.table.get("return_delay_time") == 10
    assert lip.table.get("baud_rate") == 1  # 57600


def test_neutral_is_the_starting_position() -> None:
    data = {"servos": [{"name": "jaw", "id": 1, "model": "XM430", "neutral": 2100}]}
    assert setup_from_dict(data).build_servos()[0].position == 2100


@pytest.mark.parametrize(
    ("patch", "message"),
    [
        ({"sim": {"colour": 1}}, "unknown keys"),
        ({"sim": {"servos": {"nose": {"drop": 0.1}}}}, "names no servo"),
        ({"sim": {"servos": {"jaw": {"explode": 1}}}}, "unknown key 'explode'"),
        ({"sim": {"servos": {"jaw": {"drop": "lots"}}}}, "must be a number"),
        ({"sim": {"faults": {"stall_at": 1}}}, "unknown key 'stall_at'"),
        ({"sim": {"wire_timing": "yes"}}, "true or false"),
        ({"bus": {"baudrate": "fast"}}, "baudrate"),
        ({"servos": []}, "at least one"),
        ({"servos": [{"id": 1, "model": "XQ999"}]}, "unknown servo model 'XQ999'"),
        ({"servos": [{"id": 1, "model": "XL430"}, {"id": 1, "model": "XL330"}]}, "more than once"),
    ],
)
def test_bad_head_tables_name_the_key(patch: dict, message: str) -> None:
    data = {**HEAD, **patch}
    if "servos" in patch:
        del data["sim"]  # its [sim.servos] would name servos the patch removed
    with pytest.raises(ValueError, match=message):
        setup_from_dict(data, "head.toml")


def test_head_file_errors(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="not found"):
        load_setup(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[bus\n")
    with pytest.raises(ValueError, match="not valid TOML"):
        load_setup(bad)


def test_servo_list() -> None:
    specs = parse_servo_list("1:XL430, 2:xm430,7:1200")
    assert [(s.id, s.model) for s in specs] == [(1, "XL430"), (2, "xm430"), (7, "1200")]
    for bad in ("1-XL430", "x:XL430", "", "1:"):
        with pytest.raises(ValueError, match="servos"):
            parse_servo_list(bad)
    with pytest.raises(ValueError, match="0..252"):
        parse_servo_list("300:XL430")
