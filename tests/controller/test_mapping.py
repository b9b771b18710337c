"""The servo map, against hand-computed ticks, and its inverse (mirroring)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.config import load_head
from controller.mapping import ServoMap
from synthesis.types import PARAMETERS

HEAD = load_head()


def params(**kw: float) -> np.ndarray:
    return np.array([kw.get(p, 0.0) for p in PARAMETERS])


def test_hand_computed_goals() -> None:
    m = ServoMap(HEAD.servos)
    ticks = m.ticks(
        params(jaw_rotation=0.5, lip_opening=0.2, upper_lip_raise=1.0, lip_protrusion=-0.5)
    )
    # jaw: 2048 + 0.5 * (2560 - 2048)
    assert ticks[0] == 2304
    # lower lip: u = 0.2 - 0.6 * 0.5 = -0.1, below neutral: 2048 - 0.1 * (2048 - 1850)
    assert np.isclose(ticks[1], 2048 - 0.1 * 198)
    # upper lip, direction -1: full raise goes to min
    assert ticks[2] == 1900
    # corner_left: u = +0.5 -> 2048 + 0.5 * 252
    # corner_right, direction -1: 2048 - 0.5 * (2048 - 1796)
    assert np.isclose(ticks[3], 2048 + 0.5 * 252)
    assert np.isclose(ticks[4], 2048 - 0.5 * 252)
    # pucker: u = -0.5 -> 2048 - 0.5 * 148
    assert np.isclose(ticks[5], 2048 - 0.5 * 148)


def test_saturates_into_range() -> None:
    m = ServoMap(HEAD.servos)
    ticks = m.ticks(np.full((3, 4), 50.0) * np.array([[1], [-1], [0.5]]))
    assert np.all(ticks >= m.low) and np.all(ticks <= m.high)
    assert ticks[0, 0] == 2560 and ticks[1, 0] == 2048


def test_curve_is_applied_and_inverted() -> None:
    jaw = replace(HEAD.servos[0], curve=((0.0, 0.0), (0.5, 0.25), (1.0, 1.0)))
    m = ServoMap([jaw])
    assert np.isclose(m.ticks(params(jaw_rotation=0.5))[0], 2048 + 0.25 * 512)
    assert np.isclose(m.ticks(params(jaw_rotation=0.75))[0], 2048 + 0.625 * 512)
    assert np.isclose(m.drive_from_ticks(np.array([2048 + 0.625 * 512]))[0], 0.75)


@settings(max_examples=200, deadline=None)
@given(
    st.floats(0, 1),
    st.floats(-1, 1),
    st.floats(0, 1),
    st.floats(0, 1),
)
def test_inverse_recovers_parameters(lo: float, pr: float, ur: float, jr: float) -> None:
    m = ServoMap(HEAD.servos)
    p = np.array([[lo, pr, ur, jr]])
    ticks = m.ticks(p)
    unsaturated = np.all((ticks > m.low) & (ticks < m.high)) or np.allclose(
        m.drive(p), m.drive_from_ticks(ticks)
    )
    back = m.inverse(ticks, fallback=np.zeros_like(p))
    if unsaturated:
        np.testing.assert_allclose(back, p, atol=1e-9)


def test_inverse_without_a_servo_falls_back_when_unobservable() -> None:
    m = ServoMap(HEAD.servos)
    p = np.array([[0.3, 0.2, 0.4, 0.5]])
    ticks = m.ticks(p)
    valid = np.array([True, True, False, True, True, True])  # upper lip lost
    fb = np.array([[9.0, 9.0, 7.0, 9.0]])
    back = m.inverse(ticks, fb, valid)
    assert back[0, 2] == 7.0  # unobservable: commanded value
    np.testing.assert_allclose(back[0, [0, 1, 3]], p[0, [0, 1, 3]], atol=1e-9)


def test_per_servo_rows_match_full_map() -> None:
    m = ServoMap(HEAD.servos)
    p = params(jaw_rotation=0.4, lip_opening=0.6)
    np.testing.assert_allclose(m.ticks_per_servo(np.tile(p, (6, 1))), m.ticks(p))
