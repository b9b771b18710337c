"""The twin (controller.mirror.twin): the one inverse-map call for a recording and for one
frame, checked against the servo map's inverse with the fills each caller used to write out
(a single frame's missing reading as 0 or as neutral; a recording forward-filled)."""

from __future__ import annotations

import numpy as np

from controller.config import load_head
from controller.mapping import ServoMap
from controller.mirror import twin
from synthesis.types import PARAMETERS

HEAD = load_head()
MAP = ServoMap(HEAD.servos)
UPPER_LIP = HEAD.names.index("upper_lip")
RAISE = PARAMETERS.index("upper_lip_raise")


def _params(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    p = rng.uniform(0.0, 1.0, (n, len(PARAMETERS)))
    p[:, PARAMETERS.index("lip_protrusion")] = rng.uniform(-1.0, 1.0, n)
    return p


def test_one_frame_with_a_missing_servo_equals_either_old_fill() -> None:
    commanded = _params(1, 1)
    measured = MAP.ticks(_params(1, 2))  # (1, m): what the servos read back
    measured[0, UPPER_LIP] = np.nan  # it did not answer this frame
    valid = np.isfinite(measured[0])
    zero_filled = MAP.inverse(np.where(valid, measured, 0.0), commanded, valid)
    neutral_filled = MAP.inverse(np.where(valid, measured, MAP.neutral), commanded, valid)
    got = twin(MAP, measured, commanded)
    np.testing.assert_array_equal(got, zero_filled)
    np.testing.assert_array_equal(got, neutral_filled)
    # upper_lip alone shows the raise: unobservable this frame, so it is the commanded one
    assert got[0, RAISE] == commanded[0, RAISE]
    assert np.all(np.isfinite(got))


def test_a_recording_takes_a_servos_last_reading_over_a_gap() -> None:
    commanded = _params(4, 3)
    measured = MAP.ticks(_params(4, 4))
    by_hand = measured.copy()
    measured[2, 0] = np.nan  # the jaw missed frame 2: frame 1's reading stands in
    by_hand[2, 0] = by_hand[1, 0]
    measured[0, 3] = np.nan  # corner_left missed the first frame: its first reading
    by_hand[0, 3] = by_hand[1, 3]
    np.testing.assert_array_equal(twin(MAP, measured, commanded), MAP.inverse(by_hand, commanded))


def test_a_servo_that_never_answered_is_left_out() -> None:
    commanded = _params(3, 5)
    measured = MAP.ticks(_params(3, 6))
    measured[:, UPPER_LIP] = np.nan
    got = twin(MAP, measured, commanded)
    np.testing.assert_array_equal(got[:, RAISE], commanded[:, RAISE])
    valid = np.ones(len(HEAD.names), dtype=bool)
    valid[UPPER_LIP] = False
    ticks = np.where(valid, measured, 0.0)
    np.testing.assert_array_equal(got, MAP.inverse(ticks, commanded, valid))


def test_an_empty_recording_is_the_commanded_one() -> None:
    commanded = np.zeros((0, len(PARAMETERS)))
    assert twin(MAP, np.zeros((0, len(HEAD.names))), commanded) is commanded
