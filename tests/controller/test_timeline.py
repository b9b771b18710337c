"""The shared timeline: segments placed end to end, gaps when synthesis is late, audio."""

from __future__ import annotations

import numpy as np

from controller.timeline import Timeline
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
