"""One model registry (``dynamixel.models``): every name, alias and Model Number, in any
case, names one model in the device package, the controller and the simulator, and a head
file may write any of them (``model = "XL430"`` loads and plays on the simulator)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller import control_table as ct
from controller.config import ConfigError, default_head_path, load_head
from controller.mapping import ServoMap
from controller.player import Player
from dynamixel import models
from sim.models import MODELS as SIM_MODELS
from sim.models import get_model
from synthesis.timeline import Timeline
from synthesis.types import Trajectory
from tests.harness.sim_time import bring_up, sim_time_bus

SIMULATED = {m.name for m in SIM_MODELS}

# Every spelling the registry holds, with the model it must give: the names, the aliases
# and the numbers, each as written, in lower case, and padded with spaces.
SPELLINGS = [
    (spelling, name)
    for name, number, _protocol, _family in models.MODELS
    for key in (name, *models.ALIASES[name], str(number))
    for spelling in (key, key.lower(), f" {key} ")
]


@pytest.mark.parametrize(("spelling", "name"), SPELLINGS)
def test_each_spelling_names_one_model_everywhere(spelling: str, name: str) -> None:
    assert models.canonical(spelling) == name
    assert models.find(spelling)[0] == name  # type: ignore[index]
    info = ct.model_info(spelling)
    assert (info.name, info.model_number) == (name, models.find(name)[1])  # type: ignore[index]
    if name in SIMULATED:
        assert get_model(spelling).name == name
    else:  # the simulator refuses it by the same rule, naming the models it has
        with pytest.raises(ValueError, match="the simulator knows"):
            get_model(spelling)


def test_the_aliases_the_simulator_took_are_the_registrys() -> None:
    # The short names `sim --servos 1:XL430` took before the one registry (sim/models had
    # its own alias column) all still resolve, to the same models.
    before = {
        "XL430": "XL430-W250-T",
        "XM430": "XM430-W350-T",
        "XM430-W350-R": "XM430-W350-T",
        "XL330": "XL330-M288-T",
        "AX12": "AX-12A",
        "AX-12+": "AX-12A",
        "AX18": "AX-18A",
        "AX-18F": "AX-18A",
        "MX28": "MX-28",
        "MX-28AT": "MX-28",
        "1020": "XM430-W350-T",
        "29": "MX-28",
    }
    for alias, name in before.items():
        assert models.canonical(alias) == ct.model_info(alias).name == get_model(alias).name
        assert models.canonical(alias) == name
    for model in SIM_MODELS:
        assert model.aliases == models.ALIASES[model.name]


def test_numbers_and_refusals() -> None:
    assert models.canonical(1060) == "XL430-W250-T"
    assert models.find(29, protocol=2) is None and models.canonical(29, 1) == "MX-28"
    assert models.find(True) is None  # a bool is no Model Number 1
    assert models.find("XL430", protocol=1) is None
    with pytest.raises(ValueError, match="unknown Dynamixel model 'XQ999'.*XL430-W250-T"):
        models.canonical("XQ999")
    with pytest.raises(ValueError, match="unknown model 'XQ999'; use one of XL430-W250-T"):
        ct.model_info("XQ999")
    # Every alias belongs to one model: no spelling names two.
    keys = [k for name, *_ in models.MODELS for k in (name, *models.ALIASES[name])]
    assert len(keys) == len(set(keys))


def _head_with(tmp_path: Path, models_by_servo: dict[str, str]) -> Path:
    text = default_head_path().read_text(encoding="utf-8")
    for old, new in models_by_servo.items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "aliases.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_head_file_may_name_a_model_by_alias(tmp_path: Path) -> None:
    head = load_head(
        _head_with(tmp_path, {'"XM430-W350-T"': '"XL430"', '"XL330-M288-T"': '"xl330"'})
    )
    # Stored as the canonical name: the driver's and the profile's tables hold for it.
    assert {s.model for s in head.servos} == {"XL430-W250-T", "XL330-M288-T"}
    assert ct.MODELS[head.servo("jaw").model].effort_register == "load"  # XL430: Present Load
    with pytest.raises(ConfigError, match=r"servos\[0\]\(jaw\)\.model': unknown model 'XL4300'"):
        load_head(_head_with(tmp_path, {'"XM430-W350-T"': '"XL4300"'}))


def test_a_head_of_aliases_plays_on_the_simulator(tmp_path: Path) -> None:
    # The jaw (an XM430-W350-T in the default head) as "XL430": the simulator builds an
    # XL430-W250-T, and a ramp of the jaw plays on it, read back where it was sent.
    head = load_head(_head_with(tmp_path, {'"XM430-W350-T"': '"XL430"'}), apply_calibration=False)
    jaw = head.servo("jaw")
    assert jaw.model == "XL430-W250-T"
    t = np.linspace(0.0, 0.5, 6)
    values = np.zeros((6, 4))
    values[:, 3] = t  # jaw_rotation 0 -> 0.5
    timeline = Timeline()
    timeline.append(Trajectory(t, values))
    timeline.close()
    with sim_time_bus(head) as (bus, sim, time):
        limiter = bring_up(bus, head)
        player = Player(head, bus, ServoMap(head.servos), limiter, clock=time.now, sleep=time.sleep)
        rec = player.play(timeline, time.now(), hold_after=0.3)
        stats = sim.stats()
    assert stats["servos"][str(jaw.id)]["model"] == "XL430-W250-T"  # type: ignore[index]
    goals, measured = rec.array("goals")[:, 0], rec.array("measured")[:, 0]
    expected = ServoMap(head.servos).ticks(np.array([0.0, 0.0, 0.0, 0.5]))[0]
    assert goals[-1] == np.rint(expected) and goals[-1] > jaw.neutral + 50
    # The horn got there: the last readings are within a few ticks of the last goal.
    assert abs(measured[-1] - goals[-1]) <= 5
