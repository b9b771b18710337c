"""FollowTimeline: the newest live sample per servo frame, held and eased to rest without a
face, blended back in when one returns. Pure: times are given, no clock; the expected values
are the smoothstep's closed form and its largest slope (1.5 / duration)."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from controller.follow import EASE_S, HOLD_S, RETURN_S, STALL_S, FollowTimeline

NAMES = ("lip_opening", "jaw_rotation", "blink")
V = np.array([0.8, 0.6, 1.0])
DT = 0.02  # a servo frame


def _frame(tl: FollowTimeline, t: float) -> np.ndarray:
    """One servo frame as the player makes it: the servos' rows, the commanded row, sent."""
    tl.at(np.array([t + 0.04, t + 0.045]))
    row = tl.at(t)
    tl.frame_sent()
    return row


def _smoothstep(x: float) -> float:
    s = min(max(x, 0.0), 1.0)
    return s * s * (3 - 2 * s)


def test_before_any_face_it_is_rest_and_the_newest_sample_wins() -> None:
    tl = FollowTimeline(NAMES)
    assert np.array_equal(_frame(tl, 0.0), np.zeros(3))
    tl.push(0.00, V * 0.5, tag=0)
    tl.push(0.01, V, tag=1)  # replaces the first before any frame took it
    out = _frame(tl, 0.02)
    # The first face blends in from rest over RETURN_S: 0.01 s of it has passed.
    assert out == pytest.approx(V * _smoothstep(0.01 / RETURN_S))
    assert tl.pushed == 2 and tl.adopted == 1


def test_one_sample_per_frame_and_its_tag_once() -> None:
    tl = FollowTimeline(NAMES, return_s=0.0)
    tl.push(0.0, V, tag=7)
    servos = tl.at(np.array([0.04, 0.045]))
    tl.push(0.001, V * 0.25, tag=8)  # arrives between the frame's queries
    assert np.array_equal(tl.at(0.0), servos[0])  # the frame keeps the sample it took
    assert tl.frame_sent() == 7
    assert np.array_equal(tl.at(0.02), V * 0.25)  # the next frame takes the new one
    assert tl.frame_sent() == 8
    tl.at(0.04)
    assert tl.frame_sent() is None  # nothing new went out


def test_no_face_holds_then_eases_to_rest_without_a_jump() -> None:
    tl = FollowTimeline(NAMES, return_s=0.0)
    tl.push(0.0, V, tag=0)
    _frame(tl, 0.0)
    tl.push(0.04, None, tag=1)  # the face is lost at 0.04
    times = np.arange(0.06, 0.04 + HOLD_S + EASE_S + 0.2, DT)
    rows = np.array([_frame(tl, t) for t in times])
    hold = times <= 0.04 + HOLD_S
    assert np.allclose(rows[hold], V)
    expected = np.array([[1 - _smoothstep((t - 0.04 - HOLD_S) / EASE_S)] for t in times]) * V
    assert np.allclose(rows, expected)
    assert np.allclose(rows[-1], 0.0)
    steps = np.abs(np.diff(rows, axis=0))
    assert np.all(steps <= 1.5 * DT / EASE_S * V + 1e-12)  # the smoothstep's steepest step
    assert tl.frame_sent() is None  # a sample without a face is no goal to time


def test_a_face_back_within_the_hold_is_followed_at_once() -> None:
    tl = FollowTimeline(NAMES)
    tl.push(0.0, V, tag=0)
    _frame(tl, 0.3)  # long past the first blend
    tl.push(0.34, None, tag=1)
    _frame(tl, 0.36)
    tl.push(0.38, V * 0.5, tag=2)  # back before the hold ran out: no blend
    assert np.allclose(_frame(tl, 0.40), V * 0.5)


def test_a_face_back_after_rest_blends_in_from_rest() -> None:
    tl = FollowTimeline(NAMES)
    tl.push(0.0, V, tag=0)
    _frame(tl, 0.5)
    tl.push(0.5, None, tag=1)
    for t in np.arange(0.52, 2.0, DT):
        _frame(tl, t)
    assert np.allclose(tl.at(2.0), 0.0)
    tl.push(2.0, V, tag=2)
    times = np.arange(2.0, 2.0 + RETURN_S + 0.1, DT)
    rows = np.array([_frame(tl, t) for t in times])
    expected = np.array([[_smoothstep((t - 2.0) / RETURN_S)] for t in times]) * V
    assert np.allclose(rows, expected)
    assert np.all(np.abs(np.diff(rows, axis=0)) <= 1.5 * DT / RETURN_S * V + 1e-12)


def test_a_stalled_source_eases_to_rest_too() -> None:
    tl = FollowTimeline(NAMES, return_s=0.0)
    tl.push(1.0, V, tag=0)
    assert np.allclose(_frame(tl, 1.0 + STALL_S), V)  # no sample since: held a stall long
    mid = 1.0 + STALL_S + EASE_S / 2
    assert np.allclose(_frame(tl, mid), V * 0.5)  # the smoothstep's middle
    assert np.allclose(_frame(tl, 1.0 + STALL_S + EASE_S), 0.0)


def test_leads_see_the_scheduled_ease_ahead() -> None:
    tl = FollowTimeline(NAMES, return_s=0.0)
    tl.push(0.0, V, tag=0)
    _frame(tl, 0.0)
    tl.push(0.0, None, tag=1)
    t = HOLD_S + EASE_S / 2
    servos = tl.at(np.array([t, t + 0.05]))
    assert servos[0] == pytest.approx(V * 0.5)
    assert servos[1] == pytest.approx(V * (1 - _smoothstep(0.5 + 0.05 / EASE_S)))


def test_bad_values_are_rest_and_bad_shapes_and_segments_are_refused() -> None:
    tl = FollowTimeline(NAMES, return_s=0.0)
    tl.push(0.0, [np.nan, 0.5, np.inf], tag=0)
    assert np.array_equal(_frame(tl, 0.0), [0.0, 0.5, 0.0])
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        tl.push(0.0, [0.1, 0.2], tag=1)
    with pytest.raises(TypeError, match="push"):
        tl.append(None)
    with pytest.raises(ValueError, match="hold_s"):
        FollowTimeline(NAMES, hold_s=-1.0)
    with pytest.raises(ValueError, match="rest"):
        FollowTimeline(NAMES, rest=[0.0])


def test_close_sets_the_end_and_wakes_nobody_twice() -> None:
    tl = FollowTimeline(NAMES)
    tl.push(1.25, V, tag=0)
    assert not tl.closed and tl.end == 1.25
    tl.close(end=2.5)
    assert tl.closed and tl.end == 2.5
    err = RuntimeError("camera gone")
    other = FollowTimeline(NAMES)
    other.close(err)
    assert other.closed and other.error is err and other.end == 0.0


def test_pushes_from_another_thread_are_each_seen_whole() -> None:
    tl = FollowTimeline(NAMES, return_s=0.0)
    done = threading.Event()

    def push() -> None:
        for i in range(2000):
            tl.push(i * 1e-4, np.full(3, i / 2000), tag=i)
        done.set()

    thread = threading.Thread(target=push)
    thread.start()
    seen = []
    while not done.is_set():
        row = tl.at(0.0)
        assert np.all(row == row[0])  # never a row mixed from two samples
        seen.append(row[0])
        tl.frame_sent()
    thread.join()
    assert seen == sorted(seen)  # newer samples only
