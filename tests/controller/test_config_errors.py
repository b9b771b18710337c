"""Golden error texts of the head file: a grid of (table, key, bad value) and the one-line
error each gives, stored in ``data/config_errors.json`` from the hand-written validators
(before the declarative config), so the validator that replaced them words every error the
same. Regenerate only on purpose: ``python -m tests.controller.test_config_errors --write``.
"""

from __future__ import annotations

import copy
import json
import sys
import tomllib
from pathlib import Path
from typing import Any

import pytest

from controller.config import ConfigError, default_head_path, head_from_dict

GOLDEN = Path(__file__).with_name("data") / "config_errors.json"

_BAD = ("x", True, -1, 0, 1e12, float("nan"), 0.5, [1], None)
"""Values tried on every key: a string, a bool, below, zero, far above, NaN, a fraction,
a list, and None (TOML has no null; it stands for a caller building the dict by hand)."""

_EXTRA: dict[str, tuple[Any, ...]] = {
    "bus.baudrate": (1234, 57600.0),
    "bus.protocol": (1, 3.0, "2.0"),
    "bus.on_exit": ("explode",),
    "bus.on_hardware_error": ("explode",),
    "bus.update_rate_hz": (1001, 0.9),
    "bus.latency_timer_ms": (256,),
    "bus.bus_watchdog_ms": (30, 2560, 60),
    "bus.port": ("",),
    "servos.name": ("2jaw", "jaw lip"),
    "servos.id": (253,),
    # The three below were refused before the one model registry (#21); now an alias or
    # another case names its model (the only entries edited by hand).
    "servos.model": ("XM999", "xm430-w350-t", "XL430", "AX12"),
    "servos.neutral": (5000, 1000),
    "servos.min": (2600, 4096),
    "servos.max": (1000, 4096),
    "servos.direction": (2, -1.0),
    "servos.velocity_limit": (20001,),
    "servos.lead_time": (0.6,),
    "servos.time_constant": (0.6,),
    "servos.delay": (0.6,),
    "servos.map": ({}, {"jaw_rotatoin": 1.0}, {"jaw_rotation": 11.0}, {"blink": "x"}),
    "servos.curve": ([[0, 0]], [[0, 0], [0, 1]], [[0, 0], [1]], [[0, 0], [1, "a"]]),
    "idle.breathing_hz": (3.0,),
    "idle.jaw": (1.5,),
    "idle.blink_s": (0.9, 2.0),
    "idle.blink_rate_hz": (0.9,),
    "idle.gaze_interval_s": (0.1,),
    "idle.fade_s": (61,),
    "head.name": (3,),
    "head.calibration": (3,),
}


def _base() -> dict[str, Any]:
    with default_head_path().open("rb") as f:
        return tomllib.load(f)


def _cases() -> list[tuple[str, Any]]:
    base = _base()
    keys = [f"bus.{k}" for k in base["bus"]] + ["bus.bus_watchdog_ms", "bus.fast_read"]
    keys += [f"servos.{k}" for k in base["servos"][0]] + ["servos.curve", "servos.delay"]
    keys += [f"idle.{k}" for k in base["idle"]] + ["head.name", "head.calibration"]
    keys += ["bus.speed", "servos.speed", "idle.speed", "head.speed", "buss.port"]
    seen = dict.fromkeys(keys)
    return [(k, v) for k in seen for v in (*_BAD, *_EXTRA.get(k, ()))]


def _message(key: str, value: Any) -> str:
    data = copy.deepcopy(_base())
    table, name = key.split(".")
    target = data["servos"][0] if table == "servos" else data.setdefault(table, {})
    if value is None:
        target.pop(name, None)
    else:
        target[name] = value
    try:
        head_from_dict(data, "head.toml")
    except ConfigError as exc:
        return str(exc)
    except Exception as exc:  # the old validators let a few of these through
        return f"crash: {type(exc).__name__}"
    return "ok"


def _case_id(key: str, value: Any) -> str:
    return f"{key}={value!r}"


def messages() -> dict[str, str]:
    """Every case's error text (or "ok"), keyed ``key=repr(value)``."""
    return {_case_id(k, v): _message(k, v) for k, v in _cases()}


def test_every_error_reads_as_it_did() -> None:
    golden = json.loads(GOLDEN.read_text(encoding="utf-8"))
    now = messages()
    assert now.keys() == golden.keys()
    # A value the hand-written validators crashed on (a TypeError) may now be refused
    # with a ConfigError; every other text must be the same, byte for byte.
    changed = {
        k: (golden[k], now[k])
        for k in golden
        if golden[k] != now[k] and not (golden[k].startswith("crash:") and "fix:" in now[k])
    }
    assert not changed, changed


@pytest.mark.parametrize("key", ["bus.retries", "servos.min", "idle.jaw"])
def test_the_grid_has_errors_and_accepted_values(key: str) -> None:
    # Each table's grid holds both refused values and values it takes: the golden file
    # does not just record "ok" or one message everywhere.
    golden = json.loads(GOLDEN.read_text(encoding="utf-8"))
    texts = {v for k, v in golden.items() if k.startswith(key + "=")}
    assert len(texts - {"ok"}) >= 2


if __name__ == "__main__" and "--write" in sys.argv:
    GOLDEN.write_text(json.dumps(messages(), indent=1, sort_keys=True) + "\n", encoding="utf-8")
