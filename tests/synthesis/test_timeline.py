"""The shared timeline: segments placed end to end, gaps when synthesis is late, audio."""

from __future__ import annotations

import numpy as np
import pytest

from synthesis.timeline import Timeline
from synthesis.types import PAUSE, Phone, Trajectory, Utterance


def seg(duration: float, value: float, sr: int = 1000) -> tuple[Trajectory, Utterance]:
    traj = Trajectory(np.array([0.0, duration]), np.full((2, 4), value))
    utt = Utterance(
        "x",
        "cs",
        (Phone("a", 0.0, duration),),
        audio=np.full(round(duration * sr), value, np.float32),
        sample_rate=sr,
    )
    return traj, utt


def test_segments_follow_each_other_and_gaps_are_recorded() -> None:
    tl = Timeline(sample_rate=1000)
    a = tl.append(*seg(1.0, 0.1))
    b = tl.append(*seg(0.5, 0.2))
    c = tl.append(*seg(0.5, 0.3), not_before=2.0)  # synthesis was late: starts at 2.0
    assert (a.start, b.start, c.start) == (0.0, 1.0, 2.0)
    assert tl.gaps == [(1.5, 2.0)]
    assert tl.end == 2.5
    np.testing.assert_allclose(
        tl.at(np.array([0.5, 1.2, 1.7, 2.2, 9.0]))[:, 0], [0.1, 0.2, 0.2, 0.3, 0.3]
    )
    audio = tl.audio()
    assert audio.size == 2500
    assert audio[500] == np.float32(0.1) and audio[1200] == np.float32(0.2)
    assert audio[1700] == 0.0 and audio[2200] == np.float32(0.3)
    phones = tl.phones()
    assert [(p.start, p.end) for p in phones] == [(0.0, 1.0), (1.0, 1.5), (2.0, 2.5)]


def test_sample_covers_whole_timeline() -> None:
    tl = Timeline()
    tl.append(Trajectory(np.array([0.0, 1.0]), np.array([[0, 0, 0, 0], [1, 1, 1, 1.0]])))
    traj = tl.sample(25)
    assert len(traj) == 26 and traj.times[-1] == 1.0
    np.testing.assert_allclose(traj.column("jaw_rotation")[[0, 13, 25]], [0, 0.52, 1])


def test_wait_first_returns_false_when_closed_empty() -> None:
    tl = Timeline()
    tl.close(RuntimeError("boom"))
    assert tl.wait_first(0.1) is False
    assert isinstance(tl.error, RuntimeError)
    assert PAUSE == "sil"


def _brute_at(segs: list[tuple[float, Trajectory]], t: float) -> np.ndarray:
    """The parameters at ``t`` by a linear scan: the last segment starting at or before t."""
    chosen = segs[0]
    for seg in segs:
        if seg[0] <= t:
            chosen = seg
    return chosen[1].at(t - chosen[0])


def test_at_matches_a_linear_scan_over_many_segments() -> None:
    rng = np.random.default_rng(3)
    tl = Timeline()
    placed: list[tuple[float, Trajectory]] = []
    for _ in range(300):
        duration = float(rng.uniform(0.05, 0.5))
        traj = Trajectory(np.array([0.0, duration]), rng.uniform(0, 1, (2, 4)))
        gap = float(rng.choice([0.0, 0.0, 0.2]))
        seg = tl.append(traj, not_before=tl.end + gap)
        placed.append((seg.start, traj))
    queries = rng.uniform(-0.5, tl.end + 0.5, 500)
    got = tl.at(queries)
    expected = np.array([_brute_at(placed, float(t)) for t in queries])
    np.testing.assert_allclose(got, expected)
    np.testing.assert_allclose(tl.at(float(queries[0])), expected[0])
    assert len(tl) == 300 and [s.start for s in tl.tail(2)] == [p[0] for p in placed[-2:]]


def test_audio_span_is_a_slice_of_the_whole() -> None:
    tl = Timeline(sample_rate=1000)
    tl.append(*seg(0.7, 0.1))
    tl.append(*seg(0.4, 0.2), not_before=1.0)
    tl.append(*seg(0.3, 0.3))
    whole = tl.audio()
    rng = np.random.default_rng(0)
    for start in rng.integers(0, whole.size + 200, 50):
        stop = int(start + rng.integers(0, 400))
        span = tl.audio_span(int(start), stop)
        expected = np.zeros(stop - start, np.float32)
        inside = whole[start:stop]
        expected[: inside.size] = inside
        np.testing.assert_array_equal(span, expected)


def test_audio_is_released_once_every_reader_has_passed() -> None:
    tl = Timeline(sample_rate=1000, keep_audio=False)
    fast, slow = tl.reader(), tl.reader()
    tl.append(*seg(0.5, 0.1))
    tl.append(*seg(0.5, 0.2))
    first = fast.read(600)
    assert first[:500].tolist() == [np.float32(0.1)] * 500
    assert tl.segments[0].utterance.audio is not None  # type: ignore[union-attr]
    slow.read(500)  # both past sentence 0 now
    assert tl.segments[0].utterance.audio is None  # type: ignore[union-attr]
    assert tl.segments[1].utterance.audio is not None  # type: ignore[union-attr]
    assert tl.phones()[0].end == 0.5 and tl.end == 1.0  # the timing stays
    with pytest.raises(RuntimeError, match="released"):
        tl.audio_span(0, 10)
    np.testing.assert_array_equal(slow.read_available(), np.full(500, 0.2, np.float32))
    fast.close()
    slow.close()


def test_audio_is_kept_by_default() -> None:
    tl = Timeline(sample_rate=1000)
    reader = tl.reader()
    tl.append(*seg(0.5, 0.1))
    reader.read(1000)
    assert tl.audio().size == 500


def test_audio_nobody_reads_is_not_kept() -> None:
    tl = Timeline(sample_rate=1000, keep_audio=False)
    tl.append(*seg(0.5, 0.1))
    assert tl.segments[0].utterance.audio is None  # type: ignore[union-attr]
    assert tl.end == 0.5 and len(tl.phones()) == 1


def test_phones_between_are_those_of_the_overlapping_sentences() -> None:
    tl = Timeline(sample_rate=1000)
    for i in range(50):
        tl.append(*seg(0.5, 0.1), not_before=tl.end + (0.1 if i % 7 == 0 else 0.0))
    every = tl.phones()
    for lo, hi in ((0.0, 0.2), (3.3, 4.9), (10.0, 30.0), (-5.0, 0.0), (100.0, 200.0)):
        got = tl.phones_between(lo, hi)
        expected = [p for p in every if p.end >= lo and p.start <= hi]
        assert [(p.start, p.end) for p in got if p.end >= lo and p.start <= hi] == [
            (p.start, p.end) for p in expected
        ]
        assert len(got) <= len(expected) + 2  # no more than the sentences at the two ends
