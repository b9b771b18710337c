"""The one blink generator (synthesis.idle): the head's blinks to the bit as before, the face's
with its own timing (rate, gap, phases) as properties."""

from __future__ import annotations

import types

import numpy as np
import pytest

from face import expressions
from synthesis.idle import BlinkTiming, IdleMotion, blink_shape, blink_values


def _settings(rate: float, blink_s: float, seed: int) -> types.SimpleNamespace:
    return types.SimpleNamespace(
        breathing_hz=0.25, jaw=0.1, lips=0.05, blink_rate_hz=rate, blink_s=blink_s,
        gaze=0.3, gaze_interval_s=2.0, fade_s=1.0, seed=seed,
    )  # fmt: skip


def _head_blink_before(ts: np.ndarray, rate: float, blink_s: float, seed: int) -> np.ndarray:
    """IdleMotion.blink as it was written before the face shared it (commit 69390f3)."""
    from synthesis.idle import _unit_hash

    slot_len = 1.0 / rate
    slot = np.floor(ts / slot_len).astype(np.int64)
    start = (slot + _unit_hash(seed, 1, slot) * (1.0 - blink_s / slot_len)) * slot_len
    x = (ts - start) / blink_s
    inside = (x >= 0.0) & (x <= 1.0)
    return np.where(inside, 0.5 * (1.0 - np.cos(2.0 * np.pi * x)), 0.0)


@pytest.mark.parametrize(
    ("rate", "blink_s", "seed"), [(0.3, 0.2, 0), (0.25, 0.15, 7), (1 / 3, 0.3, 123456)]
)
def test_the_heads_blinks_are_unchanged_to_the_last_bit(
    rate: float, blink_s: float, seed: int
) -> None:
    ts = np.concatenate(
        [np.arange(-5.0, 200.0, 0.001), np.random.default_rng(seed).uniform(0, 1e6, 50_000)]
    )
    got = IdleMotion(_settings(rate, blink_s, seed), ("blink",)).blink(ts)
    want = _head_blink_before(ts, rate, blink_s, seed)
    assert np.array_equal(got, want)
    assert got.max() > 0.999  # the comparison sees blinks, not only zeros


def test_the_faces_blinks_keep_their_rate_gap_and_quiet_start() -> None:
    b = expressions.BLINKS
    starts = expressions.blink_starts(3600.0, seed=11)
    assert starts.min() >= expressions.QUIET_S
    # One per slot of the mean interval: 1029 slots begin within the hour; the first may lose
    # its blink to the quiet start, the last its blink to the end.
    slots = int(3600 // b.interval_s) + 1
    assert slots - 2 <= len(starts) <= slots
    assert np.diff(starts).mean() == pytest.approx(expressions.MEAN_INTERVAL_S, rel=0.01)
    ends = starts + b.duration_s
    assert (starts[1:] - ends[:-1]).min() >= expressions.MIN_INTERVAL_S
    # The track closes the lids exactly at those starts: closure is 0 just before each one.
    t = np.arange(0.0, 3600.0, 0.005)
    track = expressions.blink_track(t, seed=11)
    rising = t[1:][(track[1:] > 0) & (track[:-1] == 0)]
    np.testing.assert_allclose(rising, starts, atol=0.0051)


def test_the_faces_blink_shape_is_close_hold_open_each_eased() -> None:
    c, h, o = expressions.CLOSE_S, expressions.HOLD_S, expressions.OPEN_S
    s = np.array(
        [-0.01, 0.0, c / 2, c, c + h / 2, c + h, c + h + o / 2, c + h + o, c + h + o + 0.01]
    )
    np.testing.assert_allclose(
        expressions.blink_shape(s), [0, 0, 0.5, 1, 1, 1, 0.5, 0, 0], atol=1e-12
    )
    # The same closed form as the face's own shape before: min(closing, opening), cosine-eased.
    since = np.linspace(-0.1, 0.5, 6001)
    closing = np.clip(since / c, 0.0, 1.0)
    opening = np.clip(1.0 - (since - c - h) / o, 0.0, 1.0)
    before = 0.5 - 0.5 * np.cos(np.pi * np.minimum(closing, opening))
    before = np.where((since >= 0) & (since <= c + h + o), before, 0.0)
    np.testing.assert_allclose(expressions.blink_shape(since), before, atol=1e-12)


def test_the_symmetric_timing_is_a_raised_cosine() -> None:
    timing = BlinkTiming.symmetric(0.5, 0.2)
    x = np.linspace(0.0, 1.0, 101)
    np.testing.assert_allclose(blink_shape(x * 0.2, timing), 0.5 * (1 - np.cos(2 * np.pi * x)))
    values = blink_values(np.arange(0.0, 100.0, 0.01), timing, seed=1)
    assert values.max() == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"interval_s": 0.3, "close_s": 0.1, "open_s": 0.2, "gap_s": 0.1}, "fit in its interval"),
        ({"interval_s": 3.0, "close_s": 0.0, "open_s": 0.2}, "close_s must be"),
        ({"interval_s": 3.0, "close_s": 0.1, "open_s": 0.2, "gap_s": -1}, "gap_s must be"),
        ({"interval_s": float("nan"), "close_s": 0.1, "open_s": 0.2}, "interval_s must be"),
    ],
)
def test_a_timing_that_cannot_work_is_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        BlinkTiming(**kwargs)
