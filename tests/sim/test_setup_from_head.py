"""A head file for the simulator: HeadConfig and its [sim] table -> SimSetup (the app side,
talkinghead/stages/simulator.py); every error a ConfigError naming file, key and fix."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest

from controller.config import ConfigError, default_head_path, head_from_dict, load_head
from sim.faults import BusFaults, ServoFaults
from tests.harness.sim import server_for_head, sim_setup


def _servo(name: str, dxl_id: int, model: str, neutral: int = 2048) -> dict[str, Any]:
    return {
        "name": name,
        "id": dxl_id,
        "model": model,
        "neutral": neutral,
        "min": 1500,
        "max": 2600,
        "map": {"jaw_rotation": 1.0},
    }


HEAD: dict[str, Any] = {
    "head": {"name": "t"},
    "bus": {"baudrate": 57600},
    "servos": [_servo("jaw", 1, "XM430-W350-T", 2100), _servo("lip", 2, "XL330-M288-T")],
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


def test_default_head_is_the_six_servo_mouth() -> None:
    setup = sim_setup(load_head(None))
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


def test_sim_table_schema() -> None:
    setup = sim_setup(head_from_dict(HEAD, "head.toml"))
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
    data = {"servos": [_servo("jaw", 1, "XM430-W350-T", 2100)]}
    assert sim_setup(head_from_dict(data)).build_servos()[0].position == 2100


def _patched(patch: dict[str, Any]) -> dict[str, Any]:
    data = copy.deepcopy(HEAD)
    data["sim"].update(patch)
    return data


@pytest.mark.parametrize(
    ("patch", "key", "problem"),
    [
        ({"colour": 1}, "sim.colour", "unknown key"),
        ({"servos": {"nose": {"drop": 0.1}}}, "sim.servos.nose", "names no servo"),
        ({"servos": {"jaw": {"explode": 1}}}, "sim.servos.jaw.explode", "unknown key"),
        ({"servos": {"jaw": {"drop": "lots"}}}, "sim.servos.jaw.drop", "finite number"),
        ({"servos": {"jaw": {"drop": 1.5}}}, "sim.servos.jaw.drop", "not a fraction"),
        ({"servos": {"jaw": {"jitter_ms": float("inf")}}}, "sim.servos.jaw.jitter_ms", "finite"),
        ({"servos": {"jaw": {"stop_after": 2.5}}}, "sim.servos.jaw.stop_after", "whole number"),
        ({"faults": {"stall_at": 1}}, "sim.faults.stall_at", "unknown key"),
        ({"faults": {"unplug_at": -1}}, "sim.faults.unplug_at", "negative"),
        ({"wire_timing": "yes"}, "sim.wire_timing", "true or false"),
        ({"return_delay_time": 300}, "sim.servos.jaw.return_delay_time", "0..254"),
        ({"faults": 3}, "sim.faults", "must be a table"),
    ],
)
def test_bad_sim_tables_name_the_file_and_key(patch: dict, key: str, problem: str) -> None:
    with pytest.raises(ConfigError) as caught:
        sim_setup(head_from_dict(_patched(patch), "head.toml"))
    error = caught.value
    assert (error.source, error.key) == ("head.toml", key)
    assert problem in error.problem and error.fix
    assert str(error).startswith("head.toml: key '")


def test_a_model_the_simulator_lacks_is_named_with_its_servo() -> None:
    data = {"servos": [_servo("corner", 4, "TH-PWM-NODE")]}
    with pytest.raises(ConfigError) as caught:
        sim_setup(head_from_dict(data, "mixed.toml"))
    assert caught.value.key == "servos[0](corner).model"
    assert "TH-PWM-NODE" in caught.value.problem


def test_a_rate_a_servo_cannot_run_is_the_bus_key() -> None:
    data = {"bus": {"baudrate": 4_000_000}, "servos": [_servo("jaw", 1, "XL330-M288-T")]}
    assert sim_setup(head_from_dict(data)).baudrate == 4_000_000
    data["bus"]["baudrate"] = 2_500_000  # an SDK rate no X-series Baud Rate value gives
    with pytest.raises(ConfigError) as caught:
        sim_setup(head_from_dict(data, "fast.toml"))
    assert caught.value.key == "bus.baudrate"


def test_server_for_head_takes_a_head_and_overrides(tmp_path: Path) -> None:
    head = head_from_dict(copy.deepcopy(HEAD), "head.toml")
    server = server_for_head(head, seed=9, wire_timing=False)
    assert server.bus.seed == 9 and server.bus.wire_timing is False
    assert server.bus.faults.bus.drop == 0.05  # the head's [sim] faults kept
    assert {i: s.name for i, s in server.servos.items()} == {1: "jaw", 2: "lip"}
    missing = tmp_path / "missing.toml"
    with pytest.raises(ConfigError, match="cannot read the head file"):
        server_for_head(missing)
