"""Idle motion (synthesis/idle.py): pure, seeded, lips closed, bounded, smooth.

Expectations come from the closed forms in the module docstring: breathing is
``jaw * (1 - cos)/2`` and ``lips * sin``; a raised-cosine blink of length d is above one half
for d/2; each motion's steepest slope bounds its change per millisecond.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from controller.config import ConfigError, IdleConfig, head_from_dict, load_head
from controller.mapping import ServoMap
from synthesis.idle import IDLE_EXPRESSIONS, SACCADE_S, IdleMotion
from synthesis.types import PARAMETERS

NAMES = PARAMETERS + IDLE_EXPRESSIONS
T = np.arange(0.0, 120.0, 0.001)


@pytest.fixture(scope="module")
def values() -> np.ndarray:
    return IdleMotion(IdleConfig(), NAMES).values(T)


def col(name: str) -> int:
    return NAMES.index(name)


def test_lips_stay_closed_and_breathing_stays_in_its_bounds(values: np.ndarray) -> None:
    c = IdleConfig()
    assert np.all(values[:, col("lip_opening")] == 0.0)
    assert np.all(values[:, col("upper_lip_raise")] == 0.0)
    jaw = values[:, col("jaw_rotation")]
    assert jaw.min() >= 0.0 and jaw.max() == pytest.approx(c.jaw, abs=1e-6)
    assert np.abs(values[:, col("lip_protrusion")]).max() == pytest.approx(c.lips, abs=1e-6)
    # one breath: the jaw tops at t = 1 / (2 f)
    assert jaw[round(0.5 / c.breathing_hz / 0.001)] == pytest.approx(c.jaw)


def test_blinks_have_the_configured_rate_and_shape(values: np.ndarray) -> None:
    c = IdleConfig()
    blink = values[:, col("blink")]
    assert blink.min() == 0.0 and blink.max() == pytest.approx(1.0, abs=1e-4)
    # closed more than half for blink_s / 2 per blink, blink_rate_hz blinks a second
    assert (blink > 0.5).mean() == pytest.approx(c.blink_rate_hz * c.blink_s / 2, rel=0.05)
    starts = np.flatnonzero((blink[1:] > 0) & (blink[:-1] == 0))
    assert len(starts) == pytest.approx(c.blink_rate_hz * 120, abs=1)
    assert np.min(np.diff(starts)) * 0.001 > c.blink_s  # never two at once


def test_gaze_fixates_within_its_range(values: np.ndarray) -> None:
    c = IdleConfig()
    gx, gy = values[:, col("gaze_x")], values[:, col("gaze_y")]
    assert np.abs(gx).max() <= c.gaze and np.abs(gy).max() <= c.gaze / 2
    moving = np.abs(np.diff(gx)) + np.abs(np.diff(gy)) > 0
    assert moving.mean() < 2.5 * SACCADE_S / c.gaze_interval_s  # mostly still: fixations
    assert np.std(gx) > 0.1 * c.gaze  # but it does look around


def test_motion_is_continuous(values: np.ndarray) -> None:
    c = IdleConfig()
    steps = np.abs(np.diff(values, axis=0)) / 0.001  # per second
    assert steps[:, col("jaw_rotation")].max() <= c.jaw * math.pi * c.breathing_hz * 1.01
    assert steps[:, col("lip_protrusion")].max() <= c.lips * 2 * math.pi * c.breathing_hz * 1.01
    assert steps[:, col("blink")].max() <= math.pi / c.blink_s * 1.01
    assert steps[:, col("gaze_x")].max() <= 1.5 * 2 * c.gaze / SACCADE_S * 1.01


def test_same_seed_same_motion_any_chunks() -> None:
    a = IdleMotion(IdleConfig(seed=3), NAMES)
    whole = a.values(T[:20000])
    parts = np.concatenate([a.values(T[i : min(i + 3333, 20000)]) for i in range(0, 20000, 3333)])
    assert np.array_equal(whole, parts)
    other = IdleMotion(IdleConfig(seed=4), NAMES).values(T[:20000])
    assert not np.array_equal(whole[:, col("blink")], other[:, col("blink")])


def test_breathing_fades_in_from_since() -> None:
    m = IdleMotion(IdleConfig(fade_s=1.0), NAMES)
    t = np.array([4.0, 4.5, 5.0, 6.0])
    b = m.breathing(t, since=4.0)
    full = m.breathing(t)
    assert np.all(b[0] == 0.0)  # starts at rest
    assert np.allclose(b[2:], full[2:])  # full amplitude after fade_s
    assert np.allclose(b[1], 0.5 * full[1])  # smoothstep(1/2) = 1/2


def test_idle_table_is_read_and_checked(tmp_path: Path) -> None:
    head = load_head()
    data = tomllib.loads(Path(head.source).read_text())
    data["idle"] = {"jaw": 0.1, "enabled": False}
    parsed = head_from_dict(data, "x.toml")
    assert parsed.idle.jaw == 0.1 and parsed.idle.enabled is False
    for bad, key in (
        ({"jaw": 2.0}, "idle.jaw"),
        ({"wobble": 1}, "idle.wobble"),
        ({"blink_s": 3.0}, "idle.blink_s"),
        ({"enabled": "yes"}, "idle.enabled"),
    ):
        data["idle"] = bad
        with pytest.raises(ConfigError) as err:
            head_from_dict(data, "x.toml")
        assert key in str(err.value) and "fix" in str(err.value)


def test_servos_may_map_expressions(tmp_path: Path) -> None:
    data = tomllib.loads(Path(load_head().source).read_text())
    data["servos"].append(
        {
            "name": "lids",
            "id": 7,
            "model": "XL330-M288-T",
            "neutral": 2048,
            "min": 1900,
            "max": 2400,
            "map": {"blink": 1.0},
        }
    )
    head = head_from_dict(data, "x.toml")
    # a map without the blink column holds the lids at neutral; with it, they close
    assert ServoMap(head.servos).ticks(np.zeros(4))[-1] == 2048
    wide = ServoMap(head.servos, names=NAMES)
    p = np.zeros(len(NAMES))
    p[col("blink")] = 1.0
    assert wide.ticks(p)[-1] == 2400
    data["servos"][-1]["map"] = {"wink": 1.0}
    with pytest.raises(ConfigError, match="map.wink"):
        head_from_dict(data, "x.toml")
