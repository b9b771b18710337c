"""The fidelity block: the measured twin against the ideal, and key targets reached."""

from __future__ import annotations

import numpy as np
import pytest

from controller.config import load_head
from controller.fidelity import best_lag, fidelity_report
from controller.key_targets import KEY_TARGETS, TOLERANCE, key_phones
from controller.mapping import ServoMap
from controller.player import Recording
from synthesis.timeline import Timeline
from synthesis.types import Phone, Trajectory, Utterance

HEAD = load_head()
MAP = ServoMap(HEAD.servos)
T = HEAD.bus.period


@pytest.mark.parametrize("shift", [0.0, 0.013, 0.04, -0.02])
def test_best_lag_recovers_a_known_shift(shift: float) -> None:
    # A band-limited signal delayed by `shift` s, sampled every 20 ms: the correlation peak
    # (refined between frames) is at the shift, to well under a frame.
    t = np.arange(0, 4, T)

    def signal(x: np.ndarray) -> np.ndarray:
        return np.sin(2 * np.pi * 1.3 * x) + 0.5 * np.sin(2 * np.pi * 2.9 * x + 1.0)

    lag = best_lag(signal(t), signal(t - shift), T)
    assert lag is not None
    assert lag == pytest.approx(shift, abs=0.004)


def test_a_flat_series_has_no_lag() -> None:
    assert best_lag(np.ones(100), np.linspace(0, 1, 100), T) is None


def make(measured_params: np.ndarray, times: np.ndarray) -> Recording:
    """A recording whose present positions are the map of ``measured_params`` (n, 4)."""
    rec = Recording(HEAD.names, T)
    for t, p in zip(times, measured_params, strict=True):
        rec.times.append(float(t))
        rec.sent_at.append(float(t))
        rec.measured.append(MAP.ticks(p))
        rec.commanded.append(p)
    return rec


def timeline_with(phones: list[Phone], values: np.ndarray, t: np.ndarray) -> Timeline:
    tl = Timeline()
    tl.append(Trajectory(t, values), Utterance("x", "cs", phones, None, 22050, None))
    return tl


def scene() -> tuple[np.ndarray, np.ndarray, list[Phone]]:
    t = np.arange(0, 2.0 + 1e-9, T)
    v = np.zeros((t.size, 4))
    v[:, 3] = 0.3 + 0.25 * np.sin(2 * np.pi * 1.5 * t)  # jaw
    v[:, 0] = 0.3 + 0.3 * np.sin(2 * np.pi * 1.5 * t)  # lips open and close
    v[:, 1] = 0.2 * np.sin(2 * np.pi * 0.7 * t)
    phones = [
        Phone("m", 0.10, 0.20),
        Phone("a", 0.20, 0.40),
        Phone("v", 0.40, 0.50),
        Phone("u", 0.50, 0.70),
        Phone("b", 0.70, 0.80),
        Phone("o", 0.80, 1.00),
        Phone("p", 1.00, 1.10),
    ]
    return t, v, phones


def test_a_perfect_twin_reaches_everything() -> None:
    t, v, phones = scene()
    tl = timeline_with(phones, v, t)
    report = fidelity_report(MAP, make(v, t), tl)
    for name in ("lip_opening", "jaw_rotation", "lip_protrusion"):
        entry = report["parameters"][name]
        assert entry["r"] == pytest.approx(1.0, abs=1e-3)
        assert entry["rmse"] < 5e-3  # whole-tick-free map and back
        assert entry["lag_s"] == pytest.approx(0.0, abs=0.002)
    reached = report["targets_reached"]
    assert reached["bilabial_closure"] == {
        "parameter": "lip_opening",
        "phones": 3,
        "reached": 3,
        "fraction": 1.0,
    }
    assert reached["labiodental"]["phones"] == 1 and reached["open_vowel"]["phones"] == 1
    assert reached["rounding"]["phones"] == 2 and reached["rounding"]["fraction"] == 1.0
    assert report["tolerance"] == TOLERANCE


def test_a_late_twin_shows_its_lag_and_misses_targets() -> None:
    t, v, phones = scene()
    tl = timeline_with(phones, v, t)
    late = np.array([tl.at(max(x - 0.06, 0.0)) for x in t])  # 60 ms behind
    report = fidelity_report(MAP, make(late, t), tl)
    assert report["parameters"]["jaw_rotation"]["lag_s"] == pytest.approx(0.06, abs=0.005)
    assert report["parameters"]["jaw_rotation"]["r"] < 0.95
    # lip_opening moves 0.3 * 2 pi * 1.5 * 0.06 = 0.17 > 0.1 in 60 ms at its fastest: the
    # closures fall where the lips move fastest only at mid-swing, so count them exactly.
    want = [p for target, p in key_phones(phones) if target.name == "bilabial_closure"]
    centres = np.array([(p.start + p.end) / 2 for p in want])
    miss = np.abs(np.interp(centres, t, late[:, 0]) - tl.at(centres)[:, 0]) > TOLERANCE
    entry = report["targets_reached"]["bilabial_closure"]
    assert entry["reached"] == int((~miss).sum()) and entry["reached"] < entry["phones"]


def test_a_lead_in_before_the_audio_is_left_out() -> None:
    t, v, phones = scene()
    tl = timeline_with(phones, v, t)
    lead = np.arange(-10, 0) * T
    twin = np.concatenate([np.zeros((10, 4)), v])  # far off during the lead-in only
    report = fidelity_report(MAP, make(twin, np.concatenate([lead, t])), tl)
    assert report["frames"] == t.size
    assert report["parameters"]["jaw_rotation"]["r"] == pytest.approx(1.0, abs=1e-3)


def test_a_lost_servo_makes_what_it_determined_unobservable() -> None:
    # Without the jaw, the lower lip alone reads lip_opening - 0.6 jaw_rotation: neither
    # is determined any more, so neither is scored (the lips' protrusion still is).
    t, v, phones = scene()
    rec = make(v, t)
    jaw = HEAD.names.index("jaw")
    for row in rec.measured:
        row[jaw] = np.nan
    report = fidelity_report(MAP, rec, timeline_with(phones, v, t))
    assert "jaw_rotation" not in report["parameters"]
    assert "lip_opening" not in report["parameters"]
    assert report["parameters"]["lip_protrusion"]["r"] == pytest.approx(1.0, abs=1e-3)
    assert report["targets_reached"]["open_vowel"]["fraction"] is None
    assert report["targets_reached"]["bilabial_closure"]["fraction"] is None
    assert report["targets_reached"]["open_vowel"]["note"] == "parameter not observable"


def test_every_key_target_reads_an_articulatory_parameter() -> None:
    assert {k.parameter for k in KEY_TARGETS} <= set(MAP.names)
    names = [target.name for target, _ in key_phones([Phone("f", 0, 0.1), Phone("oː", 0.1, 0.2)])]
    assert names == ["labiodental", "rounding"]
